"""Expert datasets as Minari datasets: recording (CLI and API), the storage format, reading them
back for BC, the converter of the earlier .npz format, RL's start-state pool, and the committed
datasets under data/minari.

Fast: the scripted PD expert (``morph_gym_baselines.dataset.ScriptedExpert``) stands in for the
NMPC, a few episodes each.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import minari
import numpy as np
import pytest
from minari.data_collector.episode_buffer import EpisodeBuffer

import morph_gym  # noqa: F401
from morph_gym.core import Simulator
from morph_gym.env import MorphEntranceEnv
from morph_gym.layout import INFO, OBS_DIM
from morph_gym_baselines import dataset as ds
from morph_gym_baselines import imitation as il
from morph_gym_baselines.rl import load_start_states

ROOT = Path(__file__).resolve().parents[1]
EASY = {"overrides": {"randomization": {"difficulty": 0.3}}}


@pytest.fixture
def datasets_path(tmp_path, monkeypatch):
    """MINARI_DATASETS_PATH points at a fresh folder."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    return tmp_path


# --- recording ----------------------------------------------------------------------------------
def test_cli_writes_a_minari_dataset_that_round_trips(datasets_path, capsys):
    assert ds.main(["--policy", "scripted", "--episodes", "2", "--seed", "5",
                    "--dataset-id", "morph/demo-v0"]) == 0
    assert "transitions/s" in capsys.readouterr().out
    assert (datasets_path / "morph" / "demo-v0" / "data" / "metadata.json").is_file()
    data = minari.load_dataset("morph/demo-v0")
    assert data.total_episodes == 2 and ds.episode_seeds(data) == [5, 6]
    assert data.storage.metadata["data_format"] == ds.FORMAT == "hdf5"
    # Minari's own format: a process that never imports this project opens it
    check = ("import minari; d = minari.load_dataset('morph/demo-v0'); "
             "print(d.total_episodes, d.recover_environment().spec.id)")
    out = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "MINARI_DATASETS_PATH": str(datasets_path)})
    assert out.returncode == 0, out.stderr[-1500:]
    assert out.stdout.split() == ["2", "MorphEntrance-v0"]
    env = data.recover_environment()
    expert = ds.ScriptedExpert(env)
    steps = 0
    for ep, seed in zip(data.iterate_episodes(), (5, 6)):
        T = len(ep)
        steps += T
        assert ep.observations.shape == (T + 1, OBS_DIM) and ep.observations.dtype == np.float32
        assert ep.actions.shape == (T, 7) and ep.actions.dtype == np.float32
        for k in ("rewards", "terminations", "truncations"):
            assert getattr(ep, k).shape == (T,), k
        assert ep.terminations[-1] or ep.truncations[-1]
        assert not (ep.terminations[:-1] | ep.truncations[:-1]).any()
        assert set(INFO) <= set(ep.infos)
        for k in INFO:                                       # reset info first, as Minari
            assert ep.infos[k].shape == (T + 1,), k
        assert ep.infos["clearance"].dtype == np.float64 and ep.infos["failed"].dtype == bool
        labels = ep.infos["expert_action"]
        assert labels.shape == (T + 1, 7) and np.isnan(labels[-1]).all()
        np.testing.assert_array_equal(labels[:-1], ep.actions)  # no noise: the expert flew
        np.testing.assert_allclose(expert.predict(ep.observations[:-1])[0], ep.actions,
                                   atol=1e-6)
        # the recovered env reproduces the episode from its seed and its actions
        obs, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(obs, ep.observations[0])
        for t, a in enumerate(ep.actions):
            obs, r, term, trunc, info = env.step(a)
            np.testing.assert_array_equal(obs, ep.observations[t + 1])
            assert r == ep.rewards[t] and info["clearance"] == ep.infos["clearance"][t + 1]
    assert data.total_steps == steps
    meta = ds.summary(data)
    assert meta["episodes"] == 2 and meta["total_steps"] == steps and meta["seed"] == 5
    assert meta["transitions_per_second"] > 0 and meta["expert"] == "ScriptedExpert"
    with pytest.raises(SystemExit):                          # the id exists: refused
        ds.main(["--policy", "scripted", "--episodes", "1", "--dataset-id", "morph/demo-v0"])
    with pytest.raises(SystemExit):
        ds.main(["--episodes", "1", "--dataset-id", "demo"])  # not a Minari id


def test_recovered_env_keeps_the_make_kwargs(tmp_path, expert):
    env = gym.make("MorphEntrance-v0", **EASY)
    data = ds.generate_dataset(expert, 1, seed=3, dataset_id="morph/easy-v0", env=env,
                               root=tmp_path, progress=False)
    back = ds.open_dataset("morph/easy-v0", tmp_path)
    rec = back.recover_environment()
    assert rec.unwrapped.cfg.randomization.difficulty == pytest.approx(0.3)
    np.testing.assert_array_equal(rec.reset(seed=3)[0], back[0].observations[0])
    assert not np.array_equal(gym.make("MorphEntrance-v0").reset(seed=3)[0],
                              back[0].observations[0])      # the kwargs matter here
    assert data.total_episodes == 1
    with pytest.raises(ValueError, match="gym.make"):
        ds.create_dataset("morph/raw-v0", [], MorphEntranceEnv(), {}, root=tmp_path)


def test_noise_executes_noisy_actions_and_keeps_clean_labels(env, expert):
    clean, _ = ds.record_episodes(expert, 1, seed=3, env=env, progress=False)
    noisy, meta = ds.record_episodes(expert, 1, seed=3, env=env, progress=False, noise=0.2)
    ex, lab = np.asarray(noisy[0].actions), noisy[0].infos["expert_action"][:-1]
    assert ex.shape == lab.shape and np.all(np.abs(ex) <= 1)
    assert 0.05 < float(np.std(ex - lab)) < 0.25              # about the requested 0.2 (clipped)
    np.testing.assert_allclose(lab[0], clean[0].infos["expert_action"][0], atol=1e-6)
    assert not np.allclose(noisy[0].observations[5], clean[0].observations[5])
    assert meta["noise"] == 0.2
    with pytest.raises(ValueError, match="noise"):
        ds.record_episodes(expert, 1, seed=3, env=env, progress=False, noise=-0.1)
    with pytest.raises(ValueError, match="episodes"):
        ds.record_episodes(expert, 0, seed=3, env=env, progress=False)


def test_behaviour_flies_and_the_expert_labels(env, expert):
    class Hover:                       # a fixed "learner": always the same action
        def predict(self, obs, deterministic=True):
            return np.zeros(7, np.float32), None

    eps, meta = ds.record_episodes(expert, 1, seed=3, env=env, progress=False,
                                   behaviour=Hover())
    np.testing.assert_array_equal(eps[0].actions, 0.0)
    labels = eps[0].infos["expert_action"][:-1]
    np.testing.assert_allclose(labels, expert.predict(eps[0].observations[:-1])[0], atol=1e-6)
    assert not np.allclose(labels[3], 0.0)
    assert meta["behaviour"] == "Hover"


def test_cli_behaviour_and_snapshots(datasets_path, capsys):
    assert ds.main(["--episodes", "1", "--seed", "5", "--dataset-id", "morph/flown-v0",
                    "--expert", "scripted",
                    "--behaviour", f"dagger:{ROOT / 'checkpoints' / 'dagger'}",
                    "--snapshots"]) == 0
    assert "behaviour success" in capsys.readouterr().out
    ep = minari.load_dataset("morph/flown-v0")[0]
    T = len(ep)
    state = ep.infos["state"]
    assert set(state) == {*Simulator.STATE_ARRAYS, "steps"}
    assert all(len(v) == T + 1 for v in state.values())
    np.testing.assert_array_equal(state["steps"], np.arange(T + 1))
    np.testing.assert_array_equal(state["obs"], ep.observations)  # no observation noise
    assert not np.array_equal(ep.actions, ep.infos["expert_action"][:-1])
    with pytest.raises(SystemExit):
        ds.main(["--episodes", "1", "--dataset-id", "morph/x-v0", "--behaviour", "dagger"])


def test_storage_round_trip_append_and_bad_input(tmp_path, env):
    def episode(seed, n):
        obs, _ = env.reset(seed=seed)
        O, A = [obs], []
        for _ in range(n):
            a = np.full(7, 0.1, np.float32)
            O.append(env.step(a)[0])
            A.append(a)
        infos = {"k": np.arange(n + 1, dtype=np.int16), "flag": np.arange(n + 1) % 2 == 0,
                 "nested": {"m": np.ones((n + 1, 2, 3), np.float64) * seed}}
        return EpisodeBuffer(seed=seed, observations=np.asarray(O), actions=np.asarray(A),
                             rewards=list(range(n)), terminations=[False] * n,
                             truncations=[False] * (n - 1) + [True], infos=infos)

    data = ds.create_dataset("morph/raw-v0", [episode(1, 3), episode(2, 5)], env,
                             {"note": "test"}, root=tmp_path, data_format=ds.COMPACT_FORMAT)
    data.update_dataset_from_buffer([episode(3, 1)])
    back = ds.open_dataset(tmp_path / "morph" / "raw-v0")          # a local folder
    assert back.total_episodes == 3 and back.total_steps == 9
    assert ds.episode_seeds(back) == [1, 2, 3] and ds.summary(back) == {"note": "test"}
    for ep, want in zip(back, (episode(1, 3), episode(2, 5), episode(3, 1))):
        np.testing.assert_array_equal(ep.observations, want.observations)
        assert ep.infos["k"].dtype == np.int16 and ep.infos["flag"].dtype == bool
        np.testing.assert_array_equal(ep.infos["nested"]["m"], want.infos["nested"]["m"])
        np.testing.assert_array_equal(ep.rewards, want.rewards)
    with pytest.raises(ValueError, match="rows"):
        bad = episode(4, 2)
        bad.infos["k"] = np.arange(2)
        back.update_dataset_from_buffer([bad])
    with pytest.raises(ValueError, match="already exists"):
        ds.create_dataset("morph/raw-v0", [episode(1, 2)], env, {}, root=tmp_path)
    # rewritten in Minari's own (compressed) HDF5 storage: the same episodes, seeds and metadata
    copy = ds.reformat("morph/raw-v0", tmp_path, progress=False)
    assert copy.storage.metadata["data_format"] == "hdf5" and ds.summary(copy) == {"note": "test"}
    assert ds.episode_seeds(copy) == [1, 2, 3]
    for ep, want in zip(copy, (episode(1, 3), episode(2, 5), episode(3, 1))):
        np.testing.assert_array_equal(ep.observations, want.observations)
        assert ep.infos["k"].dtype == np.int16
        np.testing.assert_array_equal(ep.infos["nested"]["m"], want.infos["nested"]["m"])
    with pytest.raises(ValueError, match="already stored as hdf5"):
        ds.reformat("morph/raw-v0", tmp_path, progress=False)
    with pytest.raises(ValueError, match="not found"):
        ds.reformat("morph/none-v0", tmp_path, progress=False)


# --- reading: BC, errors ------------------------------------------------------------------------
def test_bc_trains_from_a_minari_dataset(tmp_path, expert):
    ds.generate_dataset(expert, 3, seed=0, dataset_id="morph/tiny-v0", root=tmp_path,
                        progress=False)
    cfg = {"expert": "scripted", "network": {"hidden": [32, 32]},
           "training": {"epochs": 1, "batch_size": 64, "patience": 1},
           "eval": {"episodes": 1, "seed": 9000},
           "dataset": {"id": "morph/tiny-v0", "root": str(tmp_path), "episodes": 3}}
    il.train("bc", cfg, tmp_path / "a", seed=0, expert=expert, progress=False)
    result = json.loads((tmp_path / "a" / "bc.json").read_text())["result"]
    data = ds.open_dataset("morph/tiny-v0", tmp_path)
    assert result["dataset_episodes"] == 3 and result["dataset_transitions"] == data.total_steps
    assert result["expert_dataset_success_rate"] == ds.outcomes(data)[0].mean()
    # the same dataset by its local folder, and its first two episodes only
    cfg["dataset"] = {"id": str(tmp_path / "morph" / "tiny-v0"), "episodes": 2}
    il.train("bc", cfg, tmp_path / "b", seed=0, expert=expert, progress=False)
    result = json.loads((tmp_path / "b" / "bc.json").read_text())["result"]
    assert result["dataset_transitions"] == len(data[0]) + len(data[1])
    cfg["dataset"] = {"id": "morph/tiny-v0", "root": str(tmp_path), "episodes": 4}
    with pytest.raises(ValueError, match="4"):
        il.train("bc", cfg, tmp_path / "c", seed=0, expert=expert, progress=False)
    cfg["dataset"] = {"id": "morph/missing-v0", "root": str(tmp_path), "episodes": 1}
    with pytest.raises(FileNotFoundError, match="morph-gym dataset"):
        il.train("bc", cfg, tmp_path / "c", seed=0, expert=expert, progress=False)
    with pytest.raises(ValueError, match="convert"):
        ds.open_dataset("data/il/rti_dart_0.npz")
    with pytest.raises(ValueError, match="dataset.path"):
        il.resolve_config({"dataset": {"path": "data/il/rti_dart_*.npz"}})


def test_dagger_writes_its_relabelled_episodes(tmp_path, expert):
    cfg = {"expert": "scripted", "network": {"hidden": [32, 32]},
           "training": {"epochs": 1, "batch_size": 64, "patience": 1},
           "eval": {"episodes": 1, "seed": 9000},
           "dataset": {"episodes": 2, "seed": 0, "root": str(tmp_path)},
           "dagger": {"iterations": 2, "episodes_per_iteration": 1, "seed": 1000,
                      "epochs_per_iteration": 1, "save_data": "morph/dagger-v0"}}
    il.train("dagger", cfg, tmp_path / "run", seed=0, expert=expert, progress=False)
    rows = json.loads((tmp_path / "run" / "dagger.json").read_text())["result"]["iterations"]
    data = ds.open_dataset("morph/dagger-v0", tmp_path)
    assert data.total_episodes == 2 and ds.episode_seeds(data) == [1000, 1001]
    metas = list(data.storage.get_episode_metadata([0, 1]))
    assert [m["dagger_iteration"] for m in metas] == [1, 2]
    assert [m["beta"] for m in metas] == [rows[1]["beta"], rows[2]["beta"]]
    assert rows[2]["dataset_transitions"] - rows[0]["dataset_transitions"] == data.total_steps
    for ep in data:
        who = ep.infos["executor"]
        assert who[-1] == -1 and set(who[:-1]) <= {0, 1, 2}
        labels = ep.infos["expert_action"][:-1]
        np.testing.assert_allclose(labels, expert.predict(ep.observations[:-1])[0], atol=1e-6)
        by_expert = who[:-1] > 0
        np.testing.assert_array_equal(ep.actions[by_expert], labels[by_expert])
    with pytest.raises(ValueError, match="exists"):         # refused before any training
        il.train("dagger", cfg, tmp_path / "again", seed=0, expert=expert, progress=False)


# --- the converter of the earlier .npz format ---------------------------------------------------
def _old_npz(path: Path, env, expert, seeds=(3, 4), noise=0.1) -> dict[str, np.ndarray]:
    """An .npz in the earlier layout (episodes concatenated, ``actions`` the labels)."""
    eps, meta = ds.record_episodes(expert, len(seeds), seed=seeds[0], env=env, progress=False,
                                   noise=noise)
    old_keys = ("is_success", "collision", "clearance", "entrances_passed")
    data = {"observations": np.concatenate([e.observations for e in eps]),
            "actions": np.concatenate([e.infos["expert_action"][:-1] for e in eps]),
            "executed_actions": np.concatenate([e.actions for e in eps]),
            "rewards": np.concatenate([e.rewards for e in eps]),
            "terminations": np.concatenate([e.terminations for e in eps]),
            "truncations": np.concatenate([e.truncations for e in eps]),
            "episode_ids": np.concatenate([np.full(len(e), k) for k, e in enumerate(eps)]),
            "episode_lengths": np.array([len(e) for e in eps]),
            "seeds": np.array(seeds), "expert_compute_ms": np.full(sum(map(len, eps)), 0.02),
            **{f"infos/{k}": np.concatenate([e.infos[k] for e in eps]) for k in old_keys},
            "metadata": np.array(json.dumps({"env_id": "MorphEntrance-v0",
                                             "expert": "ScriptedExpert", "seed": seeds[0],
                                             "episodes": len(seeds), "noise": noise,
                                             "collision_rate": meta["failure_rate"]}))}
    np.savez_compressed(path, **data)
    return data


def test_converter_replays_and_checks_an_npz(tmp_path, env, expert):
    old = _old_npz(tmp_path / "old.npz", env, expert)
    data = ds.convert(tmp_path / "old.npz", "morph/old-v0", root=tmp_path, progress=False)
    assert data.total_episodes == 2 and ds.episode_seeds(data) == [3, 4]
    o, labels, ep_ids, seeds = ds.transitions(data)
    keep = np.concatenate([np.arange(n) + s for s, n in
                           zip(np.cumsum(np.r_[0, old["episode_lengths"][:-1] + 1]),
                               old["episode_lengths"])])
    np.testing.assert_array_equal(o, old["observations"][keep])
    np.testing.assert_array_equal(labels, old["actions"])
    np.testing.assert_array_equal(np.concatenate([e.actions for e in data]),
                                  old["executed_actions"])
    assert set(INFO) <= set(data[0].infos)                   # the full infos, from the replay
    meta = ds.summary(data)
    assert meta["converted_from"] == "old.npz" and "collision_rate" not in meta
    assert meta["expert_compute_ms_mean"] == pytest.approx(0.02)
    assert data.recover_environment().reset(seed=3)[0].tolist() == data[0].observations[0].tolist()
    # a recording the env does not reproduce is refused, naming the episode
    old["observations"][-3, 0] += 0.5
    np.savez_compressed(tmp_path / "bad.npz", **old)
    with pytest.raises(ValueError, match="episode 1 .*observations"):
        ds.convert(tmp_path / "bad.npz", "morph/bad-v0", root=tmp_path, progress=False)
    np.savez_compressed(tmp_path / "partial.npz", observations=old["observations"])
    with pytest.raises(ValueError, match="missing"):
        ds.convert(tmp_path / "partial.npz", "morph/bad-v0", root=tmp_path, progress=False)


def test_converter_cli(datasets_path, env, expert, capsys):
    _old_npz(datasets_path / "old.npz", env, expert, seeds=(7,), noise=0.0)
    assert ds.main(["convert", str(datasets_path / "old.npz"), "--dataset-id",
                    "morph/old-v0"]) == 0
    assert "1 episodes" in capsys.readouterr().out
    assert ds.episode_seeds(minari.load_dataset("morph/old-v0")) == [7]


# --- RL's start states --------------------------------------------------------------------------
def test_start_state_pool_from_a_minari_dataset(tmp_path, env, expert):
    from morph_gym.vector_env import MorphEntranceVectorEnv

    data = ds.generate_dataset(expert, 2, seed=7, dataset_id="morph/states-v0", env=env,
                               root=tmp_path, progress=False, snapshots=True)
    states = load_start_states("morph/states-v0", tmp_path)
    assert set(states) == {*Simulator.STATE_ARRAYS, "steps"}
    n = data.total_steps                                    # every state an action was taken at
    assert all(len(v) == n for v in states.values())
    obs, _, _, _ = ds.transitions(data)
    np.testing.assert_array_equal(states["obs"], obs)
    np.testing.assert_array_equal(states["steps"],
                                  np.concatenate([np.arange(len(ep)) for ep in data]))
    venv = MorphEntranceVectorEnv(2)
    venv.set_start_states(states, 1.0)
    o, _ = venv.reset(seed=0)
    assert any((o[i] == states["obs"]).all(axis=1).any() for i in range(2))
    ds.generate_dataset(expert, 1, seed=7, dataset_id="morph/plain-v0", env=env, root=tmp_path,
                        progress=False)
    with pytest.raises(ValueError, match="snapshots"):
        load_start_states("morph/plain-v0", tmp_path)
    with pytest.raises(FileNotFoundError, match="--snapshots"):
        load_start_states("morph/nope-v0", tmp_path)


def test_minari_data_collector_records_the_env_with_its_infos(datasets_path):
    """Minari's own recorder on the env as it is, infos included (``record_infos=True`` needs
    jax: the ``record`` extra)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                 # Minari's optional-field notices
        env = minari.DataCollector(gym.make("MorphEntrance-v0"), record_infos=True)
        steps = []
        for seed in (0, 1):
            env.reset(seed=seed)
            for t in range(1, 41):
                *_, term, trunc, _ = env.step(np.zeros(7, np.float32))
                if term or trunc:
                    break
            steps.append(t)
        data = env.create_dataset("morph/collector-v0", algorithm_name="zero action")
    assert data.total_episodes == 2 and data.total_steps == sum(steps)
    ep = next(data.iterate_episodes())
    assert set(INFO) <= set(ep.infos) and ep.infos["clearance"].shape == (steps[0] + 1,)


# --- the committed datasets ---------------------------------------------------------------------
@pytest.mark.parametrize("name, episodes, first_seed", [("rti-dart-0", 200, 0),
                                                        ("rti-dart-200", 200, 200),
                                                        ("rti-ens12-2000", 400, 2000)])
def test_committed_datasets_open_and_replay(name, episodes, first_seed):
    data = ds.open_dataset(f"morph/{name}-v0", ROOT / "data" / "minari")
    seeds = ds.episode_seeds(data)
    assert data.total_episodes == episodes and seeds == list(range(first_seed,
                                                                   first_seed + episodes))
    env = data.recover_environment()
    ep = data[0]
    obs, _ = env.reset(seed=first_seed)
    np.testing.assert_array_equal(obs, ep.observations[0])
    for t in range(20):                                      # the recording replays exactly
        obs, r, *_ = env.step(ep.actions[t])
        np.testing.assert_array_equal(obs, ep.observations[t + 1])
        assert r == ep.rewards[t]
    assert ds.summary(data)["expert"] == "NMPCPolicy"


COMMITTED = sorted(p.parent.parent.name for p in
                   (ROOT / "data" / "minari" / "morph").glob("*/data/metadata.json"))


def test_committed_datasets_open_with_minari_alone():
    """Every published dataset opens with ``minari.load_dataset`` in a process that never imports
    morph-gym (Minari's own storage, not one this package registers)."""
    assert len(COMMITTED) == 6
    code = ("import json, sys, minari\n"
            "out = {}\n"
            "for name in sys.argv[1:]:\n"
            "    d = minari.load_dataset('morph/' + name)\n"
            "    ep = next(d.iterate_episodes())\n"
            "    out[name] = [d.storage.metadata['data_format'], d.total_episodes,\n"
            "                 len(ep.actions) + 1 == len(ep.observations)]\n"
            "out['imported'] = sorted(m for m in sys.modules if m.startswith('morph_gym'))\n"
            "print(json.dumps(out))\n")
    env = {**os.environ, "MINARI_DATASETS_PATH": str(ROOT / "data" / "minari")}
    res = subprocess.run([sys.executable, "-c", code, *COMMITTED], capture_output=True,
                         text=True, env=env, cwd=ROOT / "data", timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    got = json.loads(res.stdout.strip().splitlines()[-1])
    assert got.pop("imported") == []
    assert all(fmt == "hdf5" and n > 0 and ok for fmt, n, ok in got.values()), got


def test_bad_dataset_inputs_fail_before_the_first_episode(datasets_path, monkeypatch, capsys):
    """A bogus format, an unwritable root, a non-morph-gym env: refused before anything is
    recorded (the recording loop is never entered)."""
    monkeypatch.setattr(ds, "record_episodes", lambda *a, **k: pytest.fail("recorded"))
    base = ["--policy", "scripted", "--episodes", "1", "--dataset-id", "morph/never-v0"]
    for extra, why in ((["--data-format", "bogus"], "not a Minari storage format"),
                       (["--env-id", "CartPole-v1"], "not a morph-gym env")):
        with pytest.raises(SystemExit) as e:
            ds.main(base + extra)
        assert e.value.code == 2 and why in capsys.readouterr().err
    blocker = datasets_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(blocker / "below"))
    with pytest.raises(SystemExit) as e:
        ds.main(base)
    assert e.value.code == 2 and "cannot create" in capsys.readouterr().err


def test_an_interrupted_write_leaves_no_dataset_under_the_id(tmp_path, env, expert, monkeypatch):
    """The dataset is written under a staging root and moved into place when complete: a write
    that fails half-way leaves nothing (no 0-episode dataset blocking the id), and a full disk is
    an error naming the folder before anything is written."""
    import minari

    buffers, meta = ds.record_episodes(expert, 2, 0, env=env, progress=False)

    def broken(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(minari, "create_dataset_from_buffers", broken)
    with pytest.raises(KeyboardInterrupt):
        ds.create_dataset("morph/half-v0", buffers, env, meta, root=tmp_path)
    assert not ds.dataset_exists("morph/half-v0", tmp_path)
    assert [p.name for p in tmp_path.rglob("*") if "staging" in p.name] == []
    monkeypatch.undo()
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(1 << 30, 1 << 30, 1 << 10))
    with pytest.raises(OSError, match=r"MiB free, the dataset needs about"):
        ds.create_dataset("morph/full-v0", buffers, env, meta, root=tmp_path)
    assert not ds.dataset_exists("morph/full-v0", tmp_path)
    monkeypatch.undo()
    made = ds.create_dataset("morph/whole-v0", buffers, env, meta, root=tmp_path)
    assert made.total_episodes == 2 and ds.dataset_exists("morph/whole-v0", tmp_path)


def test_loading_validates_the_data_and_names_the_dataset_and_episode(tmp_path, env, expert):
    """A NaN observation is refused where the data is read (not later as a NaN loss), and a
    damaged storage file is an error naming the dataset, not a raw BadZipFile or IndexError."""
    buffers, meta = ds.record_episodes(expert, 2, 0, env=env, progress=False)
    buffers[1].observations[3, 0] = np.nan
    with pytest.raises(ValueError, match=r"episode 1: observations holds NaN or inf at step 3"):
        ds.transitions(buffers)
    buffers[1].observations[3, 0] = 0.0
    made = ds.create_dataset("morph/check-v0", buffers, env, meta, root=tmp_path,
                             data_format=ds.COMPACT_FORMAT)
    assert len(ds.transitions(made)[0]) == sum(len(b.actions) for b in buffers)
    for f in made.storage.data_path.iterdir():
        if f.suffix in (".zip", ".hdf5"):
            f.write_bytes(f.read_bytes()[:100])
    broken = ds.open_dataset("morph/check-v0", tmp_path)
    with pytest.raises(ValueError, match=r"dataset morph/check-v0 .*episode 0 is unreadable"):
        ds.transitions(broken)
