"""rsl-rl PPO: the VecEnv adapter over the native vector env, a tiny training run that saves and
loads, the ``rsl_ppo`` evaluation policy and the bench row. Skipped without the ``rsl`` extra."""

import csv
import json
import sys
import tomllib
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rsl_rl")

import torch  # noqa: E402

from morph_gym.layout import ACTION_DIM, OBS_DIM  # noqa: E402
from morph_gym_baselines import load_policy  # noqa: E402
from morph_gym_baselines.rsl_adapter import OBS_GROUP, MorphRslVecEnv, load, train_rsl  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def test_adapter_shapes_time_outs_and_episode_log():
    env = MorphRslVecEnv(4, seed=0, scenario="spherical", max_episode_steps=5)
    obs = env.get_observations()
    assert list(obs.keys()) == [OBS_GROUP] and obs.batch_size == torch.Size([4])
    assert obs[OBS_GROUP].shape == (4, OBS_DIM) and obs[OBS_GROUP].dtype == torch.float32
    assert env.num_actions == ACTION_DIM and env.max_episode_length == 5
    before = obs[OBS_GROUP].clone()
    for t in range(5):
        obs, rew, dones, extras = env.step(torch.full((4, ACTION_DIM), 0.1))
        assert rew.shape == (4,) and rew.dtype == torch.float32 and dones.shape == (4,)
        if t < 4:
            assert not dones.any() and not extras["time_outs"].any() and "log" not in extras
            assert env.episode_length_buf.tolist() == [t + 1] * 4
    # the time limit: every env done and timed out (so rsl-rl bootstraps), the obs a reset one
    assert dones.all() and extras["time_outs"].all()
    assert torch.equal(obs[OBS_GROUP], before)            # same seeds, fixed scenario: same start
    log = extras["log"]
    assert log["Episode/success"].shape == (4,) and log["Episode/collision"].shape == (4,)
    assert log["Episode/return"].shape == (4,) and env.episode_length_buf.tolist() == [0] * 4
    assert env.total_steps == 20


def test_adapter_terminations_are_not_time_outs():
    env = MorphRslVecEnv(8, seed=3)
    seen = False
    for _ in range(120):
        _, _, dones, extras = env.step(torch.ones((8, ACTION_DIM)))
        early = dones & ~extras["time_outs"]
        if early.any():
            seen = True
            assert extras["log"]["Episode/collision"].sum() >= 1
    assert seen                       # full thrust hits something long before the time limit


def test_adapter_curriculum_and_reward_normalisation():
    env = MorphRslVecEnv(4, seed=0, difficulty=lambda steps: min(1.0, steps / 40),
                         reward_gamma=0.99)
    assert env.difficulty == 0.0
    for _ in range(5):
        env.step(torch.zeros((4, ACTION_DIM)))
    assert env.difficulty == 0.5
    # reward normalisation: the same rewards divided by one positive running scale
    raw = MorphRslVecEnv(4, seed=0)
    norm = MorphRslVecEnv(4, seed=0, reward_gamma=0.99)
    gen = torch.Generator().manual_seed(0)
    for _ in range(10):
        a = torch.rand((4, ACTION_DIM), generator=gen) * 2 - 1
        r_raw, r_norm = raw.step(a)[1], norm.step(a)[1]
    scale = r_raw / r_norm
    assert torch.all(r_raw != 0) and torch.allclose(scale, scale[0]) and scale[0] > 0
    assert not torch.allclose(scale[0], torch.tensor(1.0))


def _tiny(tmp_path: Path, **over) -> Path:
    cfg = {"n_envs": 8, "total_timesteps": 8 * 16 * 3,
           "curriculum": {"start": 0.0, "end": 1.0, "fraction": 0.5},
           "eval": {"freq": 256, "episodes": 6, "seed": 5000},
           "rsl": {"num_steps_per_env": 16, "algorithm": {"num_mini_batches": 2}}, **over}
    return train_rsl(cfg, tmp_path, seed=0, progress=False)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("rsl_ppo")
    _tiny(out)
    return out


def test_tiny_training_run_saves_and_loads(tiny_run):
    for name in ("model.pt", "best/model.pt", "best/validation.json", "config.yaml", "run.json",
                 "rsl_rl.log"):
        assert (tiny_run / name).is_file(), name
    assert list(tiny_run.glob("events.out.tfevents.*"))          # rsl-rl's TensorBoard log
    run = json.loads((tiny_run / "run.json").read_text())
    assert run["total_timesteps"] == 384 and run["iterations"] == 3
    rows = list(csv.DictReader(open(tiny_run / "progress.csv")))
    assert [int(r["time/total_timesteps"]) for r in rows] == [0, 128, 256, 384]
    evals = [r for r in rows if r["eval/success"]]
    assert [int(r["eval/timesteps"]) for r in evals] == [0, 256, 384]   # start, freq, end
    assert [float(r["curriculum/difficulty"]) for r in rows[1:]] == [0.667, 1.0, 1.0]
    best = json.loads((tiny_run / "best/validation.json").read_text())
    assert best["episodes"] == 6 and best["seeds"] == [5000, 5005]
    assert max(float(r["eval/success"]) for r in evals) == pytest.approx(best["success"])

    # rsl-rl's periodic snapshots load too
    assert load(tiny_run / "model_0.pt").predict(np.zeros(OBS_DIM))[0].shape == (ACTION_DIM,)
    ckpt = torch.load(tiny_run / "model.pt", weights_only=True)
    policy = load(tiny_run)
    # the loaded actor is the trained one, observation normalisation included
    for k, v in ckpt["actor_state_dict"].items():
        assert torch.equal(policy.actor.state_dict()[k], v), k
    assert policy.actor.obs_normalizer.count > 0
    obs = np.random.default_rng(0).uniform(-1, 1, (5, OBS_DIM)).astype(np.float32)
    a, _ = policy.predict(obs)
    assert a.shape == (5, ACTION_DIM) and a.dtype == np.float32 and np.abs(a).max() <= 1.0
    a1, _ = policy.predict(obs[0])
    assert a1.shape == (ACTION_DIM,) and np.allclose(a1, a[0])
    assert not np.allclose(policy.predict(obs, deterministic=False)[0], a)
    with pytest.raises(ValueError, match="NaN"):
        policy.predict(np.full(OBS_DIM, np.nan, np.float32))
    with pytest.raises(ValueError, match="shape"):
        policy.predict(np.zeros(OBS_DIM - 1, np.float32))


def test_evaluate_policy_rsl_ppo(tiny_run, tmp_path, capsys):
    """``morph-gym evaluate --policy rsl_ppo --model RUN`` through the entry point that
    pyproject.toml declares (registered by hand when the installed metadata predates it)."""
    from morph_gym import evaluate as ev

    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    target = meta["project"]["entry-points"]["morph_gym.policies"]["rsl_ppo"]
    loader = EntryPoint("rsl_ppo", target, ev.ENTRY_POINT_GROUP).load()
    if "rsl_ppo" not in ev.policy_names():
        ev.register_policy("rsl_ppo", loader)
    out = tmp_path / "eval.json"
    assert ev.main(["--policy", "rsl_ppo", "--model", str(tiny_run), "--episodes", "2",
                    "--seed", "10000", "--output", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert summary["policy"] == "rsl_ppo" and summary["episodes"] == 2
    assert load_policy("rsl_ppo", tiny_run / "best").predict(np.zeros(OBS_DIM))[0].shape == (7,)
    with pytest.raises(ValueError, match="--model"):
        loader(None, None)


def test_loading_refuses_what_is_not_an_rsl_checkpoint(tmp_path):
    with pytest.raises(ValueError, match="no rsl-rl checkpoint"):
        load(tmp_path)
    (tmp_path / "model.pt").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="not a readable torch checkpoint"):
        load(tmp_path)
    torch.save({"actor_state_dict": {}}, tmp_path / "model.pt")
    with pytest.raises(ValueError, match="not a morph-gym rsl_ppo checkpoint"):
        load(tmp_path)


def test_bad_config_raises(tmp_path):
    with pytest.raises(ValueError, match="bogus"):
        train_rsl({"total_timesteps": 10, "bogus": 1}, tmp_path, seed=0, progress=False)
    with pytest.raises(ValueError, match="algo"):
        train_rsl({"total_timesteps": 10, "algo": "ppo"}, tmp_path, seed=0, progress=False)
    with pytest.raises(ValueError, match="curriculum.fraction"):
        train_rsl({"total_timesteps": 10, "curriculum": {"start": 0, "end": 1}}, tmp_path,
                  seed=0, progress=False)
    with pytest.raises(ValueError, match="eval.every"):
        train_rsl({"total_timesteps": 10, "eval": {"every": 1}}, tmp_path, seed=0,
                  progress=False)
    with pytest.raises(ValueError, match="rsl.algorithm"):
        train_rsl({"total_timesteps": 10, "rsl": {"algorithm": 3}}, tmp_path, seed=0,
                  progress=False)
    with pytest.raises(ValueError, match="rsl.num_steps"):          # a typo is not ignored
        train_rsl({"total_timesteps": 10, "rsl": {"num_steps": 8}}, tmp_path, seed=0,
                  progress=False)
    with pytest.raises(ValueError, match="rsl: .*bogus_coef"):       # rsl-rl's PPO refuses it
        train_rsl({"total_timesteps": 10, "n_envs": 2, "rsl": {"algorithm": {"bogus_coef": 1}}},
                  tmp_path, seed=0, progress=False)


def test_bench_row_and_comparison():
    from morph_gym_baselines import bench_rl

    row = bench_rl.bench_rsl_ppo(8, 256, n_steps=16, batch_size=64, n_epochs=1)
    assert row["library"] == "rsl_rl" and row["steps"] == 256 and row["steps_per_s"] > 0
    assert row["steps_per_cpu_s"] > 0
    with pytest.raises(ValueError, match="batch_size"):
        bench_rl.bench_rsl_ppo(8, 256, n_steps=16, batch_size=100)
    rows = bench_rl.compare_ppo([8], 128, 1, n_steps=16, batch_size=64, n_epochs=1)
    assert [r["library"] for r in rows] == ["sb3", "rsl_rl"]
    assert all(r["n_steps"] == 16 and r["batch_size"] == 64 and r["n_epochs"] == 1 for r in rows)


def test_baselines_import_without_rsl_rl():
    """The rest of the baselines never import rsl-rl: it stays an optional extra."""
    import subprocess

    code = ("import sys, morph_gym_baselines, morph_gym_baselines.rl, morph_gym_baselines.train,"
            " morph_gym_baselines.bench_rl, morph_gym.evaluate as e\n"
            "e.policy_names()\n"
            "print(sorted(m for m in ('rsl_rl', 'tensordict') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
