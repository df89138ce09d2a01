"""RL baselines: the SB3 adapter over the native vector env and tiny training runs of each algo."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from morph_gym_baselines import load_policy, load_training_config
from morph_gym_baselines.rl import MorphSB3VecEnv, train
from morph_gym.evaluate import evaluate

ROOT = Path(__file__).resolve().parents[1]


def test_sb3_adapter_autoreset_and_infos():
    venv = MorphSB3VecEnv(4, seed=0, scenario="spherical", max_episode_steps=5)
    obs = venv.reset()
    assert obs.shape == (4, 27)
    for _ in range(5):
        obs, rew, done, infos = venv.step(np.full((4, 7), 0.1, np.float32))
    assert done.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert all("terminal_observation" in i and "is_success" in i for i in infos)
    assert not np.array_equal(infos[0]["terminal_observation"], obs[0])   # obs is the reset one
    sim = venv.venv.sim
    assert sim.cfg.randomization.difficulty == 1.0
    venv.env_method("set_difficulty", 0.5)
    assert sim.cfg.randomization.difficulty == 0.5


def test_sb3_adapter_seeding_is_reproducible():
    def roll(seed):
        v = MorphSB3VecEnv(3, seed=seed)
        out = [v.reset()]
        rng = np.random.default_rng(0)
        for _ in range(30):
            out.append(v.step(rng.uniform(-1, 1, (3, 7)))[0])
        return np.stack(out)
    assert np.array_equal(roll(1), roll(1))


@pytest.mark.parametrize("name", ["ppo", "sac", "td3", "sac_nstep"])
def test_tiny_training_run_saves_and_loads(name, tmp_path):
    algo = name.split("_")[0]
    cfg = load_training_config(ROOT / f"configs/train/{name}.yaml")
    cfg["total_timesteps"] = 400
    cfg["n_envs"] = min(cfg["n_envs"], 4)
    cfg["eval"] = {"freq": 300, "episodes": 1, "seed": 5000}
    if algo == "ppo":
        cfg["hyperparams"].update(n_steps=64, batch_size=64, n_epochs=1)
    else:
        cfg["hyperparams"].update(learning_starts=100)
    path = train(algo, cfg, tmp_path, seed=0, progress=False)
    assert path.is_file() and (tmp_path / "config.yaml").is_file()
    assert (tmp_path / "progress.csv").stat().st_size > 0
    policy = load_policy(algo, tmp_path)
    import gymnasium as gym
    env = gym.make("MorphEntrance-v0")
    summary, _ = evaluate(policy, 2, 10_000, env=env, progress=False)
    assert summary["episodes"] == 2
    a, _ = policy.predict(env.reset(seed=0)[0])
    assert a.shape == (7,) and env.action_space.contains(a)


def test_bad_config_key_raises(tmp_path):
    with pytest.raises(ValueError, match="bogus"):
        train("ppo", {"total_timesteps": 10, "bogus": 1}, tmp_path, seed=0, progress=False)


def test_expert_state_resets_from_a_snapshot_dataset(tmp_path):
    """PPO trains with a share of its episodes started from a Minari dataset's expert states
    (the pool itself: tests/test_dataset.py)."""
    import gymnasium as gym

    from morph_gym_baselines import dataset as ds

    env = gym.make("MorphEntrance-v0")
    ds.generate_dataset(ds.ScriptedExpert(env), 2, seed=7, dataset_id="morph/states-v0", env=env,
                        root=tmp_path, progress=False, snapshots=True)
    cfg = load_training_config(ROOT / "configs/train/ppo_expert_resets.yaml")
    cfg.update(total_timesteps=256, n_envs=4, eval={"freq": 0})
    cfg["start_states"].update(dataset="morph/states-v0", root=str(tmp_path))
    cfg["hyperparams"].update(n_steps=64, batch_size=64, n_epochs=1)
    assert train("ppo", cfg, tmp_path / "run", seed=0, progress=False).is_file()
    cfg["start_states"]["path"] = "x.npz"
    with pytest.raises(ValueError, match="start_states.path"):
        train("ppo", cfg, tmp_path / "bad", seed=0, progress=False)


@pytest.fixture(scope="module")
def tiny_ppo(tmp_path_factory):
    """A PPO run of a few hundred steps in a temporary folder (no committed checkpoint)."""
    out = tmp_path_factory.mktemp("ppo")
    cfg = load_training_config(ROOT / "configs/train/ppo.yaml")
    cfg.update(total_timesteps=128, n_envs=2, eval={"freq": 10_000, "episodes": 1, "seed": 5000})
    cfg["hyperparams"].update(n_steps=64, batch_size=64, n_epochs=1)
    train("ppo", cfg, out, seed=0, progress=False)
    return out


def test_loading_refuses_wrong_or_broken_checkpoints(tmp_path, tiny_ppo):
    from morph_gym_baselines.rl import load

    with pytest.raises(ValueError, match="not a sac model"):
        load("sac", tiny_ppo)
    broken = tmp_path / "model.zip"
    broken.write_bytes((tiny_ppo / "model.zip").read_bytes()[:4000])
    with pytest.raises(ValueError, match="not a readable SB3 model"):
        load("ppo", broken)
    bad_stats = tmp_path / "run"
    bad_stats.mkdir()
    (bad_stats / "model.zip").write_bytes((tiny_ppo / "model.zip").read_bytes())
    (bad_stats / "vecnormalize.pkl").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="vecnormalize.pkl is not readable"):
        load("ppo", bad_stats)


def test_rl_policies_refuse_bad_observations(tiny_ppo):
    policy = load_policy("ppo", tiny_ppo)
    with pytest.raises(ValueError, match="NaN"):
        policy.predict(np.full(27, np.nan, np.float32))
    with pytest.raises(ValueError, match="shape"):
        policy.predict(np.zeros(26, np.float32))


@pytest.mark.slow
def test_bench_rl_measures_end_to_end(tmp_path):
    from morph_gym_baselines import bench_rl

    cfg = load_training_config(ROOT / "configs/train/ppo.yaml")
    cfg.update(n_envs=2, eval={"freq": 0})
    cfg["hyperparams"].update(n_steps=64, batch_size=64, n_epochs=1)
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(cfg))
    shipped = bench_rl.bench_shipped(128, path)
    assert shipped["steps"] == 128 and shipped["wall_seconds"] > shipped["learn_seconds"] > 0
    assert shipped["command"].startswith("morph-gym train ppo --config")
    two = bench_rl.bench_shipped(128, path, torch_threads=2)     # the same config, 2 threads
    assert two["steps"] == 128 and two["command"].endswith("(torch_threads: 2)")
    row = bench_rl.bench_sb3_ppo(8, 256, batch_transitions=64)
    assert row["n_steps"] == 8 and row["steps_per_s"] > 0


def test_validation_curve_and_best_checkpoint(tmp_path):
    """The training run logs validation success, safe stops and collisions into progress.csv
    and keeps the best model (with its statistics) chosen on the validation seeds."""
    import csv
    import json

    cfg = load_training_config(ROOT / "configs/train/ppo.yaml")
    cfg.update(total_timesteps=1024, n_envs=8, eval={"freq": 512, "episodes": 6, "seed": 5000})
    cfg["hyperparams"].update(n_steps=64, batch_size=128, n_epochs=1)
    train("ppo", cfg, tmp_path, seed=0, progress=False)
    rows = [r for r in csv.DictReader(open(tmp_path / "progress.csv")) if r.get("eval/success")]
    assert len(rows) >= 3                 # start, every 512 steps, end
    for r in rows:
        for k in ("eval/success_passable", "eval/safe_stop", "eval/collision", "eval/wall_s"):
            assert k in r
    best = json.loads((tmp_path / "best/validation.json").read_text())
    assert best["episodes"] == 6 and best["seeds"] == [5000, 5005]
    assert max(float(r["eval/success"]) for r in rows) == pytest.approx(
        (best["success_rate_passable"] * best["passable_episodes"]
         + (best["success_rate_impassable"] or 0) * best["impassable_episodes"]) / 6)
    assert (tmp_path / "best/model.zip").is_file() and (tmp_path / "best/vecnormalize.pkl").is_file()
    # SB3's TensorBoard events beside progress.csv, the validation metrics among their scalars
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = list(tmp_path.glob("events.out.tfevents.*"))
    assert events
    acc = EventAccumulator(str(events[0]))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"eval/success_passable", "eval/safe_stop", "eval/collision", "eval/clearance_min",
            "train/value_loss"} <= tags
    with pytest.raises(ValueError, match="eval.every"):
        train("ppo", {**cfg, "eval": {"every": 3}}, tmp_path / "bad", seed=0, progress=False)


def test_ppo_starts_as_the_dagger_student(tmp_path):
    """init.student copies the student into the PPO actor: before any update the PPO policy
    flies the student's validation episodes with the student's outcomes."""
    import csv

    from gymnasium.vector import AutoresetMode

    from morph_gym.evaluate import summarize
    from morph_gym.rollout import rollout_batch
    from morph_gym.vector_env import MorphEntranceVectorEnv

    cfg = load_training_config(ROOT / "configs/train/ppo_from_dagger.yaml")
    cfg.update(total_timesteps=1536, n_envs=8, eval={"freq": 10_000, "episodes": 16, "seed": 9000})
    cfg["hyperparams"].update(n_steps=64, batch_size=128, n_epochs=1)
    cfg["init"].update(critic_warmup=256, bc_until=1.0)
    train("ppo", cfg, tmp_path, seed=0, progress=False)
    first = next(r for r in csv.DictReader(open(tmp_path / "progress.csv"))
                 if r.get("eval/success"))
    student = load_policy("dagger", ROOT / cfg["init"]["student"])
    venv = MorphEntranceVectorEnv(16, autoreset_mode=AutoresetMode.SAME_STEP)
    s = summarize(rollout_batch(venv, student, list(range(9000, 9016))))
    assert float(first["eval/success_passable"]) == pytest.approx(s["success_rate_passable"])
    assert float(first["eval/collision"]) == pytest.approx(s["collision_rate"])
    rows = list(csv.DictReader(open(tmp_path / "progress.csv")))
    assert any(r.get("student/bc_loss") for r in rows)
    with pytest.raises(ValueError, match="norm_obs"):
        train("ppo", {**cfg, "normalize": {"norm_obs": True}}, tmp_path / "b1", 0, progress=False)
    with pytest.raises(ValueError, match="init.teacher"):
        train("ppo", {**cfg, "init": {**cfg["init"], "teacher": 1}}, tmp_path / "b2", 0,
              progress=False)


def test_validation_measures_the_task_not_the_training_overrides():
    from morph_gym_baselines.rl import validation_env_kwargs

    cfg = load_training_config(ROOT / "configs/train/ppo.yaml")
    assert cfg["env"]["overrides"]["randomization"]["impassable_share"] == 0.5
    kw = validation_env_kwargs(cfg["env"], cfg["eval"])
    assert kw == {"overrides": {"randomization": {"difficulty": 1.0}}}
    tier = validation_env_kwargs({"config": "tight"}, {"difficulty": 0.5})
    assert tier == {"config": "tight", "overrides": {"randomization": {"difficulty": 0.5}}}


def test_validation_rank_breaks_a_success_tie_by_collisions():
    from morph_gym_baselines.rl import validation_rank

    stops_hitting = {"success": 0.2, "collision_rate": 0.106}
    stops_clean = {"success": 0.2, "collision_rate": 0.0}
    assert validation_rank(stops_clean) > validation_rank(stops_hitting)
    assert validation_rank({"success": 0.21, "collision_rate": 0.5}) > validation_rank(stops_clean)


def test_on_policy_runs_take_whole_rollouts_up_front(tmp_path):
    """PPO stops after a whole rollout: a budget that is no multiple of n_steps x n_envs is
    rounded up before learning (the progress bar's total is what runs), and run.json says both."""
    import json

    cfg = load_training_config(ROOT / "configs/train/ppo.yaml")
    cfg.update(total_timesteps=150, n_envs=2, eval={"freq": 0})
    cfg["hyperparams"].update(n_steps=64, batch_size=64, n_epochs=1)
    train("ppo", cfg, tmp_path, seed=0, progress=False)
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["total_timesteps_requested"] == 150 and run["total_timesteps"] == 256


def test_run_json_splits_the_wall_clock_into_its_phases(tiny_ppo):
    """run.json (and progress.csv, as time/*_s) say where the run's time went: collecting
    rollouts, updating and validating; the three are positive and add up to at most the run."""
    import csv
    import json

    run = json.loads((tiny_ppo / "run.json").read_text())
    phases = run["phase_seconds"]
    assert set(phases) == {"collect", "update", "validation"}
    assert all(v > 0.0 for v in phases.values())
    assert 0.5 * run["seconds"] < sum(phases.values()) <= run["seconds"] + 1e-3
    rows = list(csv.DictReader((tiny_ppo / "progress.csv").open()))
    logged = [float(r["time/collect_s"]) for r in rows if r.get("time/collect_s")]
    assert logged and logged == sorted(logged) and logged[-1] <= phases["collect"] + 1e-9


def test_an_unreadable_vecnormalize_is_an_error_naming_it(tmp_path, tiny_ppo):
    import shutil

    from morph_gym_baselines.rl import load

    run = tmp_path / "run"
    shutil.copytree(tiny_ppo, run)
    (run / "vecnormalize.pkl").write_bytes(b"\x80\x04\x95garbage that is no pickle")
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl is not readable"):
        load("ppo", run / "model.zip")


def test_checkpoints_carry_a_content_hash_and_finite_weights(tmp_path, tiny_ppo):
    """A trained run records its files' hashes; a damaged file or a NaN weight is refused on
    load, naming the file, not found later as "action contains NaN"."""
    import shutil

    import torch

    from morph_gym_baselines.rl import ALGOS, load

    assert (tiny_ppo / "model.zip.sha256").is_file()
    for name in ("ppo", "ppo_from_dagger", "sac", "td3"):        # the published ones too
        assert (ROOT / "checkpoints" / name / "model.zip.sha256").is_file()
    run = tmp_path / "damaged"
    shutil.copytree(tiny_ppo, run)
    raw = bytearray((run / "model.zip").read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    (run / "model.zip").write_bytes(bytes(raw))
    with pytest.raises(ValueError, match=r"model\.zip: its content hash .* differs"):
        load("ppo", run)
    nan = tmp_path / "nan"
    shutil.copytree(tiny_ppo, nan)
    model = ALGOS["ppo"].load(nan / "model.zip", device="cpu")
    with torch.no_grad():
        next(model.policy.parameters())[0] = float("nan")
    model.save(nan / "model.zip")
    (nan / "model.zip.sha256").unlink()
    with pytest.raises(ValueError, match="holds NaN or inf"):
        load("ppo", nan)


def test_the_sb3_adapter_takes_a_tier_or_an_id():
    from morph_gym_baselines.rl import MorphSB3VecEnv

    tight = MorphSB3VecEnv(2, seed=0, env_id="tight")
    ref = gym.make("MorphEntranceTight-v0").unwrapped.cfg
    assert tight.venv.cfg == ref
    noisy = MorphSB3VecEnv(2, seed=0, env_id="MorphEntranceNoisy-v0",
                           overrides={"noise": {"observation_std": 0.02}})
    assert noisy.venv.cfg.noise.observation_std == 0.02 and noisy.venv.cfg.noise.tau_spread == 0.3
    with pytest.raises(ValueError, match="env_id"):
        MorphSB3VecEnv(2, env_id="CartPole-v1")


def test_an_interrupted_run_keeps_its_model(tmp_path, monkeypatch, capsys):
    """SIGTERM (or Ctrl-C) during training: the model as it stands and a run.json saying where
    it stopped are saved, `morph-gym train` exits with 130, and the handler is put back."""
    import json
    import os
    import signal

    from morph_gym_baselines import rl
    from morph_gym_baselines import train as train_cli

    updates = []
    real = rl.PPO.train

    def update_then_stop(self):
        updates.append(1)
        if len(updates) == 2:           # as `kill` would: the handler turns it into a stop
            os.kill(os.getpid(), signal.SIGTERM)
        return real(self)

    monkeypatch.setattr(rl.PPO, "train", update_then_stop)
    cfg = load_training_config(ROOT / "configs/train/ppo.yaml")
    cfg.update(total_timesteps=2048, n_envs=4, eval={"freq": 0})
    cfg["hyperparams"].update(n_steps=64, batch_size=64, n_epochs=1)
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    out = tmp_path / "run"
    before = signal.getsignal(signal.SIGTERM)        # (Ray, started by other tests, sets one)
    code = train_cli.main(["ppo", "--config", str(tmp_path / "c.yaml"), "--out", str(out),
                           "--no-progress"])
    assert code == 130 and "interrupted" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) is before
    run = json.loads((out / "run.json").read_text())
    assert run["interrupted_at_timesteps"] == 2 * 64 * 4 < run["total_timesteps"]
    policy = load_policy("ppo", out)
    a, _ = policy.predict(np.zeros(27, np.float32))
    assert a.shape == (7,)
