"""A state student's memory (morph_gym_baselines.history): its inputs in a rollout are the ones
it was trained on, checkpoints keep it, and bad specs are refused."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from morph_gym.layout import OBS, OBS_DIM
from morph_gym.rollout import rollout
from morph_gym_baselines import imitation as il
from morph_gym_baselines.history import ObsHistory, episode_firsts
from test_imitation import tiny_config


def test_episode_firsts_index_each_rows_episode_start():
    assert episode_firsts(np.array([4, 4, 4, 7, 7, 2])).tolist() == [0, 0, 0, 3, 3, 5]
    assert episode_firsts(np.array([], np.int64)).tolist() == []


def test_rollout_inputs_are_the_training_inputs_of_the_same_rows():
    """Stepping through two episodes one observation at a time gives, row for row, what the
    training rows of those episodes give; before an episode's start its first observation
    stands in."""
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(13, OBS_DIM)).astype(np.float32)
    ep = np.array([0] * 6 + [1] * 7)
    h = ObsHistory([1, 2, 4])
    want = h.training(obs, ep)
    got = []
    for j in range(len(obs)):
        if j in (0, 6):
            h.reset()
        got.append(h.step(obs[j:j + 1])[0])
    np.testing.assert_array_equal(np.stack(got), want)
    vel = OBS["velocity"]
    k = len(h.index)
    # row 7 (the second of episode 1): lag 1 is row 6, lags 2 and 4 its episode's first row
    np.testing.assert_array_equal(want[7, :3], obs[6, vel])
    np.testing.assert_array_equal(want[7, k:k + 3], obs[6, vel])
    np.testing.assert_array_equal(want[12, 2 * k:2 * k + 3], obs[8, vel])


def test_a_batch_restarts_only_the_rows_that_start_an_episode():
    rng = np.random.default_rng(1)
    h, single = ObsHistory([1, 3]), ObsHistory([1, 3])
    seq = rng.normal(size=(5, 2, OBS_DIM)).astype(np.float32)
    for t in range(5):
        start = np.array([t == 0, t in (0, 3)])
        out = h.step(seq[t], episode_start=start)
        if t == 3:
            single.reset()
        np.testing.assert_array_equal(out[1], single.step(seq[t, 1:])[0])


@pytest.mark.parametrize("lags, fields, match", [
    ([], ("velocity",), "lags"), ([0, 1], ("velocity",), "lags"), ([2, 2], ("velocity",), "lags"),
    ([1.5], ("velocity",), "lags"), (["a"], ("velocity",), "lags"),
    ([1], ("speed",), "fields"), ([1], (), "fields"), ([1], ("velocity", "velocity"), "fields")])
def test_bad_memories_are_refused_naming_the_key(lags, fields, match):
    with pytest.raises(ValueError, match=f"network.history.{match}"):
        ObsHistory(lags, fields)


def test_the_config_refuses_a_memory_for_a_sensor_student():
    with pytest.raises(ValueError, match="network.history.lags"):
        il.resolve_config({"network": {"type": "depth", "activation": "elu",
                                       "history": {"lags": [1]}}})
    with pytest.raises(ValueError, match="network.history.fields"):
        il.resolve_config({"network": {"history": {"lags": [1], "fields": ["nope"]}}})


def test_a_student_with_memory_trains_saves_and_acts_as_it_was_trained(tmp_path, env, expert):
    """A DAgger student with history: the checkpoint rebuilds the memory, a loaded policy acts
    identically along an episode (and again after reset), and its actions depend on the past."""
    cfg = tiny_config(network={"hidden": [32, 32], "history": {"lags": [1, 2, 5]}})
    ckpt = il.train("dagger", cfg, tmp_path, seed=0, expert=expert, progress=False)
    assert torch.load(ckpt, weights_only=True)["history"]["lags"] == [1, 2, 5]
    trained, loaded = il.load("dagger", ckpt, env), il.load("dagger", ckpt, env)
    assert loaded.history.spec() == trained.history.spec()
    assert loaded.obs_dim == OBS_DIM

    obs_seen: list[np.ndarray] = []

    class Recorder:
        def reset(self):
            loaded.reset()

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            obs_seen.append(np.array(obs))
            return loaded.predict(obs)

    rollout(env, Recorder(), seed=3, max_steps=30)
    obs = np.stack(obs_seen)
    trained.reset()
    online = np.stack([trained.predict(o)[0] for o in obs])
    # the same rows as one training episode, through the numpy batch pass
    x = trained.features(obs, np.zeros(len(obs), np.int64))
    with torch.no_grad():
        batch = trained.model(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(online, np.clip(trained.act_norm.denormalize(batch), -1, 1),
                               atol=1e-5)
    trained.reset()
    np.testing.assert_array_equal(np.stack([trained.predict(o)[0] for o in obs]), online)
    # the same observation after another past: another action
    trained.reset()
    first = trained.predict(obs[10])[0]
    trained.reset()
    for o in obs[:10]:
        trained.predict(o)
    assert not np.array_equal(trained.predict(obs[10])[0], first)
    with pytest.raises(ValueError, match="ep_ids"):
        trained.features(obs)


def test_ppo_refuses_to_start_from_a_student_with_memory(tmp_path, env, expert):
    from morph_gym_baselines.rl import student_policy_kwargs

    cfg = tiny_config(network={"hidden": [32, 32], "history": {"lags": [1]}})
    ckpt = il.train("bc", cfg, tmp_path, seed=0, expert=expert, progress=False)
    with pytest.raises(ValueError, match="memory"):
        student_policy_kwargs(ckpt, -1.0)
