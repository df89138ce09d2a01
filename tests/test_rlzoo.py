"""rl-zoo3 accepts configs/rlzoo/*.yml for MorphEntrance-v0 and trains a loadable model."""

import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import morph_gym  # noqa: F401  (registers the ids)

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "MorphEntrance-v0"

pytest.importorskip("rl_zoo3")


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_rlzoo_files_hold_the_training_configs_values(algo):
    zoo = yaml.safe_load((ROOT / f"configs/rlzoo/{algo}.yml").read_text())[ENV_ID]
    ours = yaml.safe_load((ROOT / f"configs/train/{algo}.yaml").read_text())
    assert zoo["n_envs"] == ours["n_envs"] and zoo["n_timesteps"] == ours["total_timesteps"]
    assert zoo["policy"] == ours["policy"]
    for k, v in ours["hyperparams"].items():
        assert zoo[k] == v, k
    assert eval(zoo["policy_kwargs"]) == ours["policy_kwargs"]
    norm = {k: v for k, v in ours["normalize"].items() if k != "gamma"}   # zoo passes gamma
    assert eval(zoo["normalize"]) == norm
    (cur,) = zoo["callback"]
    assert cur == {"morph_gym_baselines.rl.CurriculumCallback": ours["curriculum"]}
    assert zoo.get("env_kwargs", {}) == ours["env"]
    if "action_noise" in ours:
        assert zoo["noise_type"] == "normal" and zoo["noise_std"] == ours["action_noise"]


@pytest.mark.slow
@pytest.mark.parametrize("algo, steps, hyper", [
    ("ppo", 4096, ["n_envs:2", "batch_size:256"]),
    ("sac", 1000, ["n_envs:2", "learning_starts:200"]),
    ("td3", 1000, ["n_envs:2", "learning_starts:200"]),
])
def test_rlzoo_train_saves_a_loadable_model(algo, steps, hyper, tmp_path):
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", ENV_ID,
           "--gym-packages", "morph_gym", "-conf", str(ROOT / f"configs/rlzoo/{algo}.yml"),
           "-n", str(steps), "--hyperparams", *hyper,
           "--log-folder", str(tmp_path), "--eval-freq", "-1", "--seed", "0",
           "--num-threads", "1", "--device", "cpu"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    if algo == "ppo":       # one log table per update: the curriculum spans the -n steps
        difficulty = [float(d) for d in re.findall(r"\|\s+difficulty\s+\|\s+([0-9.]+)", proc.stdout)]
        assert difficulty[0] < 0.2 and difficulty[-1] == 1.0, difficulty
    run = tmp_path / algo / f"{ENV_ID}_1"
    model = run / f"{ENV_ID}.zip"
    assert model.is_file()
    assert (run / ENV_ID / "vecnormalize.pkl").is_file()

    from morph_gym_baselines.rl import ALGOS, load

    assert ALGOS[algo].load(model, device="cpu").num_timesteps == steps
    policy = load(algo, model)                      # finds rl-zoo3's vecnormalize.pkl
    assert policy.vec_normalize is not None and policy.vec_normalize.obs_rms.count >= steps
    env = gym.make(ENV_ID)
    action, _ = policy.predict(env.reset(seed=0)[0])
    assert action.shape == env.action_space.shape and env.action_space.contains(action)
