"""The depth student (morph_gym_baselines.depth): DAgger on Dict observations, the student never
reading the privileged key, checkpoints that act alike in a fresh process.

The pipeline test uses the scripted expert, two tiers (one of them with the wall-observing
privileged vector of 67 entries), a handful of episodes and one or two epochs.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import morph_gym
from morph_gym_baselines import depth as dp
from morph_gym_baselines import imitation as il
from morph_gym_baselines.dataset import ScriptedExpert
from conftest import mirror_scenario

ROOT = Path(__file__).resolve().parents[1]
DEPTH = {"observation": {"mode": "depth", "privileged": True},
         "sensors": {"depth": {"noise": {"enabled": True}}}}


def depth_config(**over):
    cfg = {"expert": "scripted", "env": {"overrides": DEPTH},
           "tiers": ["standard", "irregular"],
           "dataset": {"episodes": 2, "seed": 0, "cycle_tiers": True, "noise": 0.03},
           "network": {"type": "depth", "hidden": [32], "activation": "elu",
                       "depth": {"frame_lags": [0, 2], "channels": [4, 8, 8], "encoding": 16,
                                 "state_hidden": 16}},
           "training": {"epochs": 2, "batch_size": 128, "patience": 2, "threads": 1},
           "eval": {"episodes": 1, "seed": 9000},
           "dagger": {"iterations": 1, "episodes_per_iteration": 2, "seed": 1000,
                      "epochs_per_iteration": 1, "max_labels": 100000}}
    for k, v in over.items():
        cfg.setdefault(k, {}).update(v) if isinstance(v, dict) else cfg.__setitem__(k, v)
    return cfg


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("dagger_depth")
    return il.train("dagger", depth_config(), out, seed=0, progress=False)


def fly(policy, env, seed, strip=False):
    """One episode's actions (the policy's, executed); ``strip``: without the privileged key."""
    obs, _ = env.reset(seed=seed)
    policy.reset()
    actions, done = [], False
    while not done:
        seen = {k: v for k, v in obs.items() if k != "privileged"} if strip else obs
        a, _ = policy.predict(seen)
        actions.append(a)
        obs, _, term, trunc, _ = env.step(a)
        done = term or trunc
    return np.asarray(actions)


def test_depth_dagger_pipeline(trained):
    """Dataset over two tiers, BC, one DAgger iteration, validation, checkpoint, load."""
    meta = json.loads(trained.with_suffix(".json").read_text())
    res = meta["result"]
    assert res["completed_iterations"] == 1 and res["dataset_episodes"] == 2
    assert res["iterations"][1]["dataset_transitions"] > res["dataset_transitions"]
    assert {"standard_collision_rate", "irregular_collision_rate"} <= set(res["iterations"][1])
    ck = torch.load(trained, weights_only=True)
    assert ck["network_type"] == "depth" and ck["frame_lags"] == [0, 2]
    assert trained.stat().st_size < 5e6
    env = gym.make("MorphEntranceDepth-v0")
    policy = il.load("dagger", trained.parent, env)
    assert isinstance(policy, dp.DepthPolicy)
    a = fly(policy, env, 9100)
    assert a.shape[1] == 7 and np.all(np.abs(a) <= 1.0)


def test_student_ignores_privileged(trained):
    """Identical actions with and without the privileged key (the env keeps flying the same
    episode: the executed actions are the student's own)."""
    env = gym.make(morph_gym.TIERS["tight"], overrides=DEPTH)
    policy = il.load("dagger", trained)
    with_key = fly(policy, env, 9101)
    without = fly(policy, env, 9101, strip=True)
    np.testing.assert_array_equal(with_key, without)
    # and a privileged vector that says something else changes nothing either
    obs, _ = env.reset(seed=9102)
    policy.reset()
    a1, _ = policy.predict(obs)
    policy.reset()
    a2, _ = policy.predict({**obs, "privileged": np.full_like(obs["privileged"], 7.0)})
    np.testing.assert_array_equal(a1, a2)


FRESH = """
import json, sys
import gymnasium as gym, numpy as np, torch
import morph_gym
from morph_gym.evaluate import make_policy
torch.set_num_threads(1)
env = gym.make("MorphEntranceDepth-v0")
policy = make_policy("dagger", env, sys.argv[1])
obs, _ = env.reset(seed=9103); policy.reset(); out, done = [], False
while not done:
    a, _ = policy.predict(obs); out.append(np.asarray(a).tolist())
    obs, _, term, trunc, _ = env.step(a); done = term or trunc
print(json.dumps(out))
"""


def test_fresh_process_acts_identically(trained):
    torch.set_num_threads(1)
    env = gym.make("MorphEntranceDepth-v0")
    here = fly(il.load("dagger", trained, env), env, 9103)
    run = subprocess.run([sys.executable, "-c", FRESH, str(trained)], capture_output=True,
                         text=True, cwd=ROOT, check=True)
    there = np.asarray(json.loads(run.stdout.strip().splitlines()[-1]), np.float32)
    np.testing.assert_array_equal(here, there)


def test_frame_stack_within_episode():
    """Training stacks take older frames from the row's own episode (the first one repeated at
    its start), as predict's history does."""
    frames = np.arange(6, dtype=np.float16)[:, None, None] * np.ones((1, 24, 32), np.float16)
    data = {"frames": frames, "state": np.zeros((6, 19), np.float32)}
    policy = dp.DepthPolicy.create(data, np.zeros((6, 7), np.float32),
                                   {"hidden": [8], "depth": {"frame_lags": [0, 2]}},
                                   {"action_std_floor": 0.01})
    x = policy.training_inputs(data, np.array([0, 0, 0, 1, 1, 1]))
    f, _ = x[np.arange(6)]
    np.testing.assert_array_equal(f[:, :, 0, 0].numpy(),
                                  [[0, 0], [1, 0], [2, 0], [3, 3], [4, 3], [5, 3]])
    # predict: the history of the same frames
    inv = lambda v: np.full((1, 48, 64), dp.MIN_DEPTH / v, np.float32)   # noqa: E731
    seen = []
    for v in (1.0, 0.5, 0.25, 0.2):
        policy._push(dp.pool_frames(inv(v)), None)
        seen.append(policy._history[0, policy.lags, 0, 0].tolist())
    np.testing.assert_allclose(seen, [[1, 1], [0.5, 1], [0.25, 1], [0.2, 0.5]])
    policy.reset()
    assert policy._history is None


def test_cap_drops_oldest_episodes():
    O = [np.zeros((5, 2)), np.ones((3, 2))]
    A = [np.zeros((5, 7)), np.ones((3, 7))]
    E = [np.array([0, 0, 1, 1, 1]), np.array([2, 2, 2])]
    il._cap(O, A, E, 6)
    assert [len(a) for a in A] == [3, 3] and E[0].tolist() == [1, 1, 1]
    il._cap(O, A, E, 1)
    assert len(A) == 1 and E[0].tolist() == [2, 2, 2]


def test_depth_config_checks():
    with pytest.raises(ValueError, match="network.members"):
        il.resolve_config(depth_config(network={"members": 2}))
    with pytest.raises(ValueError, match="network.type"):
        il.resolve_config(depth_config(network={"type": "cnn"}))
    # the depth student may mix the wall tier with the others (it never reads the vector)
    assert il.resolve_config(depth_config())["tiers"] == ["standard", "irregular"]
    with pytest.raises(ValueError, match="mix observations"):
        il.resolve_config(depth_config(network={"type": "mlp", "activation": "tanh"}))


@pytest.mark.parametrize("seed", [3, 8])
def test_mirror_of_depth_data_is_a_symmetry_of_the_env(seed):
    """The mirrored scenario flown with mirrored actions shows the flipped frames and the
    mirrored state (what ``training.mirror`` adds to the depth student's data)."""
    over = {"observation": {"mode": "depth"}}
    env = gym.make("MorphEntrance-v0", overrides=over)
    obs, _ = env.reset(seed=seed)
    twin = gym.make("MorphEntrance-v0", overrides=over,
                    scenario=mirror_scenario(env.unwrapped.scenario.to_dict()))
    mobs, _ = twin.reset(seed=seed)
    rng = np.random.default_rng(seed)
    a = np.zeros(7, np.float32)
    for _ in range(30):
        m = dp.mirror_compact(dp.compact({k: v[None] for k, v in obs.items()}))
        seen = dp.compact({k: v[None] for k, v in mobs.items()})
        np.testing.assert_allclose(seen["state"], m["state"], atol=1e-5)
        assert np.mean(seen["frames"] != m["frames"]) < 0.01     # (rays grazing an edge)
        a = np.clip(0.8 * a + 0.2 * rng.uniform(-1, 1, 7), -1, 1).astype(np.float32)
        a[3:] = np.abs(a[3:])
        obs, _, term, _, _ = env.step(a)
        mobs, _, mterm, _, _ = twin.step(il.mirror(np.zeros((1, 27)), a[None])[1][0])
        if term or mterm:
            break
    twice = dp.mirror_compact(dp.mirror_compact(dp.compact({k: v[None] for k, v in obs.items()})))
    np.testing.assert_array_equal(twice["frames"], dp.compact({k: v[None] for k, v in
                                                               obs.items()})["frames"])


TOF = {"observation": {"mode": "tof", "privileged": True},
       "sensors": {"tof": {"noise": {"enabled": True}}}}


@pytest.mark.parametrize("kind", ["tof", "blind"])
def test_sensor_ablation_students(kind, tmp_path):
    """The ToF and blind students train on the same pipeline; the ToF one reads the 8 x 8 zones,
    the blind one nothing but the state (its actions do not change when the frames do)."""
    cfg = depth_config(env={"overrides": TOF},
                       network={"type": kind, "depth": {"frame_lags": [0, 2], "channels": [4, 8],
                                                        "encoding": 16, "state_hidden": 16}})
    path = il.train("dagger", cfg, tmp_path, seed=0, progress=False)
    ck = torch.load(path, weights_only=True)
    assert ck["network_type"] == kind
    env = gym.make(morph_gym.TIERS["standard"], overrides=TOF)
    policy = il.load("dagger", path, env)
    assert policy.kind == kind
    a = fly(policy, env, 9104)
    assert a.shape[1] == 7 and np.all(np.abs(a) <= 1.0)
    obs, _ = env.reset(seed=9105)
    policy.reset()
    a1, _ = policy.predict(obs)
    policy.reset()
    a2, _ = policy.predict({**obs, "tof": np.full_like(obs["tof"], 0.5)})
    if kind == "blind":
        np.testing.assert_array_equal(a1, a2)
        a3, _ = policy.predict({"state": obs["state"]})
        np.testing.assert_array_equal(a1, a3)
    else:
        assert not np.array_equal(a1, a2)
        with pytest.raises(ValueError, match="'tof'"):
            policy.predict({"state": obs["state"]})


@pytest.mark.parametrize("name", ["dagger_depth", "dagger_depth_aux", "dagger_depth_ema",
                                  "dagger_tof", "dagger_blind"])
def test_shipped_sensor_student_configs_resolve(name):
    from morph_gym_baselines import load_training_config

    cfg = il.resolve_config(load_training_config(ROOT / "configs" / "train" / f"{name}.yaml"))
    assert cfg["network"]["type"] == name.split("_")[1]
    assert cfg["tiers"] == ["standard", "sequence", "tight", "noisy", "irregular"]


def test_student_view_gif(trained, tmp_path):
    from morph_gym_baselines.student_view import student_view

    out = student_view(trained, "MorphEntranceDepth-v0", 9106, tmp_path / "view.gif",
                       overrides={"sim": {"episode_seconds": 0.5}}, every=5)
    assert out["frames"] >= 2 and (tmp_path / "view.gif").stat().st_size > 1000


def test_benchmark_flies_a_sensor_student_in_its_mode(trained, tmp_path, monkeypatch):
    """The benchmark's depth rows: a controller of CONTROLLER_OVERRIDES flies in its sensor mode
    (the saved run records the overrides), the others keep the privileged vector."""
    from morph_gym_baselines import benchmark as bm

    monkeypatch.setitem(bm.CONTROLLER_OVERRIDES, "tiny_depth", {"observation": {"mode": "depth"}})
    results, skipped, failed = bm.run_benchmark({"tiny_depth": ("dagger", str(trained.parent))},
                                                episodes=1, seed=10000, save_dir=tmp_path)
    assert not skipped and not failed and results["tiny_depth"]["episodes"] == 1
    saved = json.loads((tmp_path / "MorphEntrance-v0" / "tiny_depth.json").read_text())
    assert saved["run_key"]["overrides"] == {"observation": {"mode": "depth"}}
    assert bm.controller_env_kwargs("nmpc", {"overrides": {"sim": {"dt": 0.05}}}) == \
        {"overrides": {"sim": {"dt": 0.05}}}
    # the saved run is reusable as --results (its task is read from its run_key)
    monkeypatch.setitem(bm.DEFAULT_MODELS, "tiny_depth", ("dagger", str(trained.parent)))
    saved_file = tmp_path / "MorphEntrance-v0" / "tiny_depth.json"
    assert bm.main(["--controllers", "tiny_depth", "--episodes", "1", "--seed", "10000",
                    "--results", f"tiny_depth={saved_file}", "--out", str(tmp_path / "r")]) == 0
    report = json.loads((tmp_path / "r" / "benchmark.json").read_text())
    assert "tiny_depth" in json.dumps(report)


def test_reselect_keeps_the_best_iterate_on_more_validation(tmp_path):
    """reselect flies the run's best saved iterates on more validation episodes of every tier and
    makes the winner the run's checkpoint (digest and record included)."""
    cfg = depth_config(dagger={"iterations": 2, "episodes_per_iteration": 2, "seed": 1000,
                               "epochs_per_iteration": 1, "max_labels": 100000,
                               "save_iterates": True})
    path = il.train("dagger", cfg, tmp_path, seed=0, progress=False)
    scores = il.reselect(tmp_path, candidates=2, episodes=2, seed=9100, progress=False)
    assert sorted(scores) == [1, 2]
    meta = json.loads(path.with_suffix(".json").read_text())["result"]
    best = meta["kept_iteration"]
    assert scores[best] == max(scores.values()) and meta["candidates_validation"] == {
        str(k): v for k, v in scores.items()}
    assert path.read_bytes() == (tmp_path / "iterates" / f"dagger_{best:03d}.pt").read_bytes()
    il.load("dagger", tmp_path, gym.make("MorphEntranceDepth-v0"))     # its digest checks out
    with pytest.raises(ValueError, match="dagger.json: cannot read"):
        il.reselect(tmp_path / "iterates", progress=False)
    bare = tmp_path / "bare"
    bare.mkdir()
    (bare / "dagger.json").write_bytes(path.with_suffix(".json").read_bytes())
    with pytest.raises(ValueError, match="no saved iterates"):
        il.reselect(bare, progress=False)


def test_aux_targets_from_infos():
    infos = {"passable": [True, False, True, True, False],
             "clearance_ratio": [np.inf, 0.5, 3.0, np.nan, 0.9]}
    priv = np.zeros((4, 27), np.float32)               # the final state took no action: not kept
    priv[:, 12:15] = [[1.0, 0.2, -0.1], [0.5, 0.0, 0.0], [0, 0, 0], [2.0, -0.05, 0.3]]
    t = dp.aux_targets(infos, priv)
    np.testing.assert_allclose(t, np.array([[1, 2.0, 1.0, 0.2, -0.1], [0, 0.5, 0.5, 0, 0],
                                            [1, 2.0, 0, 0, 0], [1, 0.0, 2.0, -0.05, 0.3]]),
                               rtol=1e-6)
    m = dp.mirror_aux(t)
    np.testing.assert_array_equal(m[:, 3], -t[:, 3])
    np.testing.assert_array_equal(np.delete(m, 3, axis=1), np.delete(t, 3, axis=1))
    pred = torch.from_numpy(t.copy())
    pred[:, 0] = torch.tensor([3.0, -1.0, -2.0, 1.0])    # the third passability wrong
    pred[:, 4] += 0.1                                      # 0.1 m off vertically
    m = dp.aux_metrics(pred, torch.from_numpy(t))
    assert m["aux_passable_accuracy"] == 0.75 and m["aux_ratio_mae"] == 0.0
    assert m["aux_offset_mae_m"] == pytest.approx(0.05)
    assert dp.aux_loss(pred, torch.from_numpy(t)).shape == (4,)


def test_dagger_rollout_keeps_the_states_passability(tmp_path):
    """Every recorded state carries its own info's passability and ratio (the first one the
    reset's), mirrored data the same, and nothing of it reaches the student's inputs."""
    env = gym.make(morph_gym.TIERS["tight"], overrides=DEPTH)
    expert = ScriptedExpert(env)

    class Follower:                                 # a learner that repeats the expert
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return expert.predict(il.expert_view(obs))

    rng = np.random.default_rng(0)
    obs, act, st = il.dagger_rollout(env, Follower(), expert, 9200, 1.0, rng, {})
    _, info = env.reset(seed=9200)
    first, _ = env.reset(seed=9200)
    np.testing.assert_array_equal(obs["aux"][0], dp.aux_targets(
        {k: [info[k]] for k in ("passable", "clearance_ratio")}, first["privileged"][None])[0])
    assert obs["aux"].shape == (len(act), dp.AUX.dim) and obs["aux"][0, 1] > 1.0
    data = dp.compact(obs)
    assert set(data) == {"frames", "state", "aux"}
    np.testing.assert_array_equal(dp.mirror_compact(data)["aux"], dp.mirror_aux(data["aux"]))


def test_depth_student_with_an_auxiliary_head(tmp_path):
    """aux_weight > 0: the head trains beside the action (its metrics logged per iteration), is
    saved and loaded, and acting never reads it; the blind student refuses one."""
    small = depth_config()["network"]["depth"]
    cfg = depth_config(network={"depth": {**small, "aux_weight": 1.0}})
    path = il.train("dagger", cfg, tmp_path, seed=0, progress=False)
    ck = torch.load(path, weights_only=True)
    assert ck["net"]["aux"] == dp.AUX.dim and ck["aux_weight"] == 1.0
    assert ck["state_dict"]["aux_head.weight"].shape == (dp.AUX.dim, 16)
    assert ck["aux_std"].shape == (dp.AUX.dim - 1,) and (ck["aux_std"] > 0).all()
    rows = json.loads(path.with_suffix(".json").read_text())["result"]["iterations"]
    assert all(0.0 <= r["aux_passable_accuracy"] <= 1.0 and r["aux_offset_mae_m"] >= 0
               for r in rows)
    env = gym.make("MorphEntranceDepth-v0")
    policy = il.load("dagger", path, env)
    assert policy.model.aux_head is not None
    obs, _ = env.reset(seed=9300)
    a, _ = policy.predict(obs)
    policy.model.aux_head = None                    # acting does not go through the head
    policy.reset()
    np.testing.assert_array_equal(policy.predict(obs)[0], a)
    with pytest.raises(ValueError, match="aux_weight"):
        dp.DepthNet(0, aux=2)
    for kind, weight in (("depth", -1.0), ("depth", float("nan")), ("depth", "heavy"),
                         ("depth", None), ("blind", 1.0)):
        with pytest.raises(ValueError, match="network.depth.aux_weight"):
            il.resolve_config(depth_config(network={"type": kind,
                                                    "depth": {**small, "aux_weight": weight}}))
