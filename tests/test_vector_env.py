"""The native vector env: identical to single envs under the same seeds; autoreset semantics."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import morph_gym  # noqa: F401
from morph_gym.layout import OBS
from morph_gym.vector_env import MorphEntranceVectorEnv


def _actions(n_steps, n_envs, seed=0):
    return np.random.default_rng(seed).uniform(-1, 1, (n_steps, n_envs, 7)).astype(np.float32)


@pytest.mark.parametrize("n_envs", [3, 70])   # serial and multi-threaded kernels
def test_vector_equals_single_envs(n_envs):
    steps = 150
    acts = _actions(steps, n_envs)
    acts[:, :, 0] = 0.2 * acts[:, :, 0] + 0.05   # keep them flying a while
    vec = gym.make_vec("MorphEntrance-v0", num_envs=n_envs,
                       vectorization_mode="vector_entry_point", max_episode_steps=60)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    vobs, _ = vec.reset(seed=10)
    singles = [gym.make("MorphEntrance-v0", max_episode_steps=60) for _ in range(n_envs)]
    sobs = [env.reset(seed=10 + i)[0] for i, env in enumerate(singles)]
    assert np.array_equal(vobs, np.stack(sobs))
    pending = [False] * n_envs
    episodes = 0
    for t in range(steps):
        vobs, vrew, vterm, vtrunc, vinfo = vec.step(acts[t])
        for i, env in enumerate(singles):
            if pending[i]:                    # NEXT_STEP: this step is the reset
                o, _ = env.reset()
                r, te, tr, clear = 0.0, False, False, None
                pending[i] = False
            else:
                o, r, te, tr, info = env.step(acts[t, i])
                clear = info["clearance"]
                pending[i] = te or tr
                episodes += te or tr
            assert np.array_equal(vobs[i], o), (t, i)
            assert vrew[i] == r and vterm[i] == te and vtrunc[i] == tr, (t, i)
            if clear is not None:
                assert vinfo["clearance"][i] == clear
    assert episodes >= n_envs                  # resets were exercised


def test_next_step_autoreset_returns_first_observation():
    vec = MorphEntranceVectorEnv(2, scenario="spherical", max_episode_steps=5)
    obs0, _ = vec.reset(seed=0)
    for _ in range(5):
        obs, rew, term, trunc, _ = vec.step(np.zeros((2, 7)))
    assert trunc.all() and not term.any()
    obs, rew, term, trunc, _ = vec.step(np.ones((2, 7)))
    assert np.array_equal(obs, obs0) and (rew == 0).all() and not (term | trunc).any()


def test_same_step_autoreset_reports_final_obs():
    vec = MorphEntranceVectorEnv(2, scenario="spherical", max_episode_steps=3,
                                 autoreset_mode="SameStep")
    obs0, _ = vec.reset(seed=0)
    for _ in range(3):
        obs, rew, term, trunc, info = vec.step(np.full((2, 7), 0.1))
    assert trunc.all() and "final_obs" in info and info["_final_obs"].all()
    assert np.array_equal(obs, obs0)
    assert not np.array_equal(info["final_obs"][0], obs0[0])


def test_reset_mask_and_bad_actions():
    vec = MorphEntranceVectorEnv(4)
    obs, _ = vec.reset(seed=5)
    obs2, _ = vec.reset(options={"reset_mask": np.array([True, False, False, False])})
    assert not np.array_equal(obs[0], obs2[0]) and np.array_equal(obs[1:], obs2[1:])
    with pytest.raises(ValueError, match="action"):
        vec.step(np.zeros((3, 7)))
    with pytest.raises(ValueError, match="action"):
        vec.step(np.full((4, 7), np.nan))


def test_info_arrays_have_masks():
    vec = gym.make_vec("MorphEntrance-v0", num_envs=8, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    _, _, _, _, info = vec.step(vec.action_space.sample())
    for k in ("is_success", "collision", "passable", "clearance", "width_front"):
        assert info[k].shape == (8,) and info["_" + k].all()
    assert info["is_success"].dtype == np.bool_


def test_snapshot_restore_continues_the_same_trajectory():
    rng = np.random.default_rng(0)
    a = MorphEntranceVectorEnv(2)
    a.reset(seed=3)
    for _ in range(20):
        a.step(rng.uniform(-0.5, 0.5, (2, 7)))
    snap = a.sim.snapshot(1)
    b = MorphEntranceVectorEnv(3)
    b.reset(seed=50)
    b.sim.restore(2, snap)
    np.testing.assert_array_equal(b.sim.obs[2], a.sim.obs[1])
    assert b.sim.scenario(2).to_dict() == a.sim.scenario(1).to_dict()
    for _ in range(15):
        act = rng.uniform(-0.5, 0.5, 7)
        a.step(np.stack([act, act]))
        b.step(np.stack([act, act, act]))
        np.testing.assert_array_equal(b.sim.S[2], a.sim.S[1])
        np.testing.assert_array_equal(b.sim.info[2], a.sim.info[1])
    with pytest.raises(ValueError, match="missing"):
        b.sim.restore(0, {"S": snap["S"]})


def test_start_states_replace_a_share_of_the_resets():
    src = MorphEntranceVectorEnv(1)
    src.reset(seed=1)
    snaps, steps = [], []
    for t in range(30):
        snaps.append(src.sim.snapshot(0))
        steps.append(t)
        src.step(np.zeros((1, 7)))
    pool = {k: np.stack([s[k] for s in snaps]) for k in snaps[0]}
    pool["steps"] = np.asarray(steps)
    env = MorphEntranceVectorEnv(64)
    env.set_start_states(pool, probability=1.0)
    obs, _ = env.reset(seed=0)
    for i in range(64):                # every env starts from a pool state, at its step count
        j = np.flatnonzero((pool["S"] == env.sim.S[i]).all(axis=1))
        assert len(j) and int(env._steps[i]) in pool["steps"][j]
        assert (pool["obs"][j] == obs[i]).all(axis=1).any()
    assert len(set(env._steps.tolist())) > 10
    env.set_start_states(pool, probability=0.5)
    obs, _ = env.reset(seed=0)
    n_pool = sum(bool((pool["obs"] == o).all(axis=1).any()) for o in obs)
    assert 15 < n_pool < 49
    env.set_start_states(None)
    obs, _ = env.reset(seed=100)                           # (env 1 of seed 0 is the pool's seed)
    assert not any((pool["obs"] == o).all(axis=1).any() for o in obs)
    with pytest.raises(ValueError, match="probability"):
        env.set_start_states(pool, probability=1.5)
    with pytest.raises(ValueError, match="missing"):
        env.set_start_states({k: v for k, v in pool.items() if k != "steps"})
    with pytest.raises(ValueError, match="time limit"):
        env.set_start_states({**pool, "steps": pool["steps"] + 10_000})


def test_vector_equals_single_envs_under_the_goal_rule():
    """Two gates in a row flown by a hand-written controller under sim.goal_sequencing: goal
    (noisy observations, so every env flies its own path): the batched kernel and single envs
    agree at every step, goal switches included."""
    sc = {"start": [0, 0, 1], "goals": [[2.5, 0, 1], [4.5, 0, 1]],
          "entrances": [{"type": "cylinder", "center": [x, 0, 1], "radius": 0.3,
                         "thickness": 0.1} for x in (1.5, 3.5)]}
    over = {"sim": {"goal_sequencing": "goal", "episode_seconds": 20.0},
            "noise": {"observation_std": 0.01}}
    n = 3
    vec = MorphEntranceVectorEnv(n, scenario=sc, overrides=over)
    singles = [gym.make("MorphEntrance-v0", scenario=sc, overrides=over) for _ in range(n)]
    vobs, _ = vec.reset(seed=4)
    sobs = np.stack([env.reset(seed=4 + i)[0] for i, env in enumerate(singles)])
    assert np.array_equal(vobs, sobs)
    goal = OBS["goal_offset"].start
    vel = OBS["velocity"].start
    switched, done = np.zeros(n, bool), np.zeros(n, bool)
    for _ in range(300):
        a = np.zeros((n, 7), np.float32)
        a[:, 0] = np.clip(0.5 * vobs[:, goal + 2] - 0.5 * vobs[:, vel + 2], -1, 1)
        a[:, 2] = np.clip(0.5 * vobs[:, goal] - 1.2 * vobs[:, vel], -1, 1)
        a[:, 3:] = 1.0
        vobs, vrew, vterm, vtrunc, vinfo = vec.step(a)
        for i, env in enumerate(singles):
            if done[i]:                   # the vector env has reset it (NEXT_STEP autoreset)
                continue
            o, r, te, tr, info = env.step(a[i])
            assert np.array_equal(vobs[i], o) and vrew[i] == r and vterm[i] == te
            assert vinfo["goal_index"][i] == info["goal_index"]
            switched[i] |= info["goal_index"] == 1
        done |= vterm | vtrunc
        if done.all():
            break
    assert switched.all()
