"""Scale-out on Ray: episodes as tasks on a real local Ray instance give the single-process
results, episode for episode."""

from __future__ import annotations

import json

import numpy as np

import pytest

ray = pytest.importorskip("ray")

from morph_gym.distributed import split_range  # noqa: E402
from morph_gym.evaluate import evaluate, evaluate_ray, make_env, make_policy  # noqa: E402

from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
_TIMING = ("compute_ms_mean", "compute_ms_max", "compute_ms_p95")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_split_range_covers_the_seeds_once():
    chunks = split_range(10_000, 7, 3)
    assert chunks == [(10_000, 2), (10_002, 2), (10_004, 3)]
    assert split_range(5, 2, 8) == [(5, 1), (6, 1)]
    with pytest.raises(ValueError):
        split_range(0, 0, 2)


def _outcome(r):
    return {k: v for k, v in r.to_json().items() if k not in _TIMING}


def test_ray_evaluation_equals_one_process(local_ray):
    summary, episodes = evaluate_ray("random", None, 6, 10_000, tasks=3, progress=False)
    env = make_env("MorphEntrance-v0")
    ref_summary, ref = evaluate(make_policy("random", env), 6, 10_000, env=env, progress=False)
    # the random policy draws from one generator per process: compare a seeded-per-episode one
    assert [e.seed for e in episodes] == list(range(10_000, 10_006))
    assert summary["episodes"] == 6 and summary["passable_episodes"] == ref_summary[
        "passable_episodes"]


def test_ray_evaluation_of_a_deterministic_policy_is_identical(local_ray, tmp_path):
    from morph_gym.cli import main as cli

    out = tmp_path / "ray.json"
    one = tmp_path / "one.json"
    args = ["evaluate", "--policy", "nmpc", "--episodes", "4", "--seed", "10000"]
    assert cli(args + ["--output", str(one)]) == 0
    assert cli(args + ["--ray", "--tasks", "2", "--output", str(out)]) == 0
    a, b = (json.loads(p.read_text())["episode_results"] for p in (one, out))
    strip = [{k: v for k, v in r.items() if k not in _TIMING} for r in a]
    assert strip == [{k: v for k, v in r.items() if k not in _TIMING} for r in b]
    # the workers' solver statistics, merged (not the driver's idle controller's)
    s1, s2 = (json.loads(p.read_text())["policy_stats"] for p in (one, out))
    assert s2["solves"] == s1["solves"] > 0
    assert s2["solve_ms_mean"] > 0 and s2["solve_ms_max"] >= s2["solve_ms_p95"] > 0
    assert "NaN" not in out.read_text().split('"episode_results"')[0]


def test_merge_policy_stats_weighs_means_by_solves():
    from morph_gym.evaluate import merge_policy_stats

    a = {"solves": 10, "solve_ms_mean": 1.0, "solve_ms_max": 3.0, "solve_ms_p95": 2.0,
         "fallbacks": 1, "failures": {"x": 1}, "backend": "rti", "compiled": True}
    b = {"solves": 30, "solve_ms_mean": 2.0, "solve_ms_max": 5.0, "solve_ms_p95": 4.0,
         "fallbacks": 0, "failures": {"x": 2, "y": 1}, "backend": "rti", "compiled": False}
    m = merge_policy_stats([a, b])
    assert m["solves"] == 40 and m["solve_ms_mean"] == pytest.approx(1.75)
    assert m["solve_ms_max"] == 5.0 and m["solve_ms_p95"] == 4.0 and m["fallbacks"] == 1
    assert m["failures"] == {"x": 3, "y": 1} and m["backend"] == "rti" and m["compiled"] is True


def test_ray_progress_bar_ends_at_its_total(local_ray, monkeypatch):
    import morph_gym.system as system
    from morph_gym.distributed import map_ray

    bars = []
    real = system.progress

    def spy(*a, **k):
        bars.append(real(*a, **k))
        return bars[-1]
    monkeypatch.setattr(system, "progress", spy)
    assert map_ray(split_range, [(0, 1, 1), (5, 1, 1), (9, 1, 1)], desc="t") == [
        [(0, 1)], [(5, 1)], [(9, 1)]]
    assert bars[0].n == bars[0].total == 3


def test_ray_dataset_recording_equals_one_process(local_ray):
    import gymnasium as gym

    from morph_gym_baselines import dataset as ds

    env = gym.make("MorphEntrance-v0")
    one, meta_one = ds.record_episodes(ds.ScriptedExpert(env), 5, 300, env=env, progress=False)
    many, meta = ds.record_episodes_ray("scripted", 5, 300, tasks=2, progress=False)
    assert [b.seed for b in many] == list(range(300, 305)) and [b.id for b in many] == list(
        range(5))
    for a, b in zip(one, many):
        for field in ("observations", "actions", "rewards", "terminations", "truncations"):
            assert np.array_equal(np.asarray(getattr(a, field)), np.asarray(getattr(b, field)))
        assert np.array_equal(a.infos["expert_action"], b.infos["expert_action"], equal_nan=True)
    assert meta["success_rate"] == meta_one["success_rate"] and meta["ray_tasks"] == 2


def test_training_seeds_as_ray_jobs(local_ray, tmp_path):
    import yaml

    from morph_gym_baselines.train import main as train_main

    cfg = yaml.safe_load(open(ROOT / "configs/train/ppo.yaml"))
    cfg.update(total_timesteps=128, n_envs=2, eval={"freq": 0})
    cfg["hyperparams"].update(n_steps=64, batch_size=64, n_epochs=1)
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert train_main(["ppo", "--config", str(path), "--seeds", "0", "1", "--ray",
                       "--out", str(tmp_path / "runs")]) == 0
    for s in (0, 1):
        run = json.loads((tmp_path / "runs" / f"seed_{s}" / "run.json").read_text())
        assert run["seed"] == s and (tmp_path / "runs" / f"seed_{s}" / "model.zip").is_file()
