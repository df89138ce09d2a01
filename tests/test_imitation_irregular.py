"""A smoke run of the irregular DAgger pipeline: the NMPC expert on MorphEntranceIrregular-v0
(67-entry observations with the wall's frame and polygon), one DAgger iteration, the checkpoint
loaded and evaluated through the CLI's policy loader."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import pytest

import morph_gym_baselines.imitation as il
from morph_gym.config import load_file
from morph_gym.layout import OBS_WALL_DIM

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_irregular_dagger_pipeline(tmp_path):
    shipped = load_file(ROOT / "configs" / "train" / "dagger_irregular.yaml")
    cfg = il.resolve_config({**shipped,
                             "dataset": {**shipped["dataset"], "episodes": 2},
                             "network": {**shipped["network"], "hidden": [16, 16],
                                         "members": 2},
                             "training": {**shipped["training"], "epochs": 1, "patience": 1},
                             "eval": {"episodes": 1, "seed": 9000},
                             "dagger": {**shipped["dagger"], "iterations": 1,
                                        "episodes_per_iteration": 1, "epochs_per_iteration": 1}})
    ckpt = il.train("dagger", cfg, tmp_path, seed=0, progress=False)
    saved = json.loads((tmp_path / "dagger.json").read_text())
    assert [r["iteration"] for r in saved["result"]["iterations"]] == [0, 1]
    assert saved["config"]["network"]["plan_features"] and saved["config"]["network"]["members"] == 2
    env = gym.make("MorphEntranceIrregular-v0")
    from morph_gym.evaluate import evaluate, make_policy

    pol = make_policy("dagger", env, str(ckpt))
    obs, _ = env.reset(seed=10_000)
    assert obs.shape == (OBS_WALL_DIM,) and pol.predict(obs)[0].shape == (7,)
    summary, _ = evaluate(pol, 2, 10_000, env=env, progress=False)
    assert summary["episodes"] == 2
    with pytest.raises(ValueError, match="shape"):      # a standard-task observation
        pol.predict(obs[:27])
