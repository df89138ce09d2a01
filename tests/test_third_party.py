"""Third-party RL tools on the envs as they are: torchrl's GymEnv (single and batched), SB3's
check_env and VecEnv wrapper. (rl-zoo3: tests/test_rlzoo.py; Minari: tests/test_dataset.py.)"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

from morph_gym.layout import INFO, OBS_DIM


def test_torchrl_reads_the_env_and_its_infos():
    torchrl_envs = pytest.importorskip("torchrl.envs")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = torchrl_envs.GymEnv("MorphEntrance-v0")
        env.set_info_dict_reader(torchrl_envs.default_info_dict_reader(list(INFO)))
        td = env.rollout(5)
    assert td["next", "observation"].shape == (5, OBS_DIM)
    for key in INFO:                     # every info key becomes a tensor of the rollout
        assert ("next", key) in td.keys(True), key
    assert td["next", "clearance_ratio"].shape[0] == 5


@pytest.mark.slow
def test_torchrl_batched_env_in_worker_processes():
    """torchrl steps ``num_envs`` copies in worker processes; the module-prefixed id imports
    morph_gym there (gymnasium has no plugin registry)."""
    torchrl_envs = pytest.importorskip("torchrl.envs")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = torchrl_envs.GymEnv("morph_gym:MorphEntrance-v0", num_envs=2)
        td = env.rollout(4)
        env.close()
    assert td["next", "reward"].shape == (2, 4, 1)
    assert np.isfinite(td["next", "clearance"].numpy()).all()


def test_sb3_wraps_the_env_as_it_is():
    from stable_baselines3.common.env_util import make_vec_env

    vec = make_vec_env("MorphEntrance-v0", n_envs=2, seed=0)
    obs = vec.reset()
    obs, rew, done, infos = vec.step(np.zeros((2, 7), np.float32))
    assert obs.shape == (2, OBS_DIM) and set(INFO) <= set(infos[0])
    vec.close()
    assert gym.make("MorphEntrance-v0").unwrapped.max_episode_steps == 200


def test_torchrl_env_specs_check_out_with_registered_infos():
    """torchrl's own spec check passes with the infos registered from a real step
    (``auto_register_info_dict``), on the privileged and on the depth observation."""
    torchrl_envs = pytest.importorskip("torchrl.envs")
    from torchrl.envs.utils import check_env_specs

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for env_id in ("MorphEntrance-v0", "MorphEntranceDepth-v0"):
            env = torchrl_envs.GymEnv(env_id)
            env.auto_register_info_dict()
            check_env_specs(env, seed=0)
            td = env.rollout(3)
            assert ("next", "clearance") in td.keys(True)
    assert td["next", "depth"].shape == (3, 1, 48, 64)
