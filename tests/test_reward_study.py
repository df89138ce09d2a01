"""The reward study's re-weighting and the SAC noise probe against hand-computed values."""

import gymnasium as gym
import numpy as np
import pytest
import torch

import morph_gym  # noqa: F401
from morph_gym.rollout import rollout
from morph_gym_baselines.policy_noise import GaussianProbe
from morph_gym_baselines.reward_study import TERMS, returns
from morph_gym_baselines.rl import SB3Policy


def _episode(passable, terms):
    return {"passable": passable, "success": True, "collision": False,
            "terms": np.asarray(terms, dtype=float)}


def test_returns_reweight_and_discount_by_hand():
    base = {w: 1.0 for w in TERMS.values()}
    col = list(TERMS).index("reward_collision")
    hold = list(TERMS).index("reward_hold")
    steps = np.zeros((2, len(TERMS)))
    steps[0, hold], steps[1, col] = 1.0, -2.0          # a hold, then a collision
    eps = [_episode(True, steps), _episode(False, steps)]
    same = returns(eps, base, base, gamma=0.5)
    assert same["passable"]["return"] == pytest.approx(-1.0)
    assert same["passable"]["discounted_return"] == pytest.approx(1.0 - 0.5 * 2.0)
    # the collision weight tripled and the hold's zeroed: the same steps, re-summed
    alt = returns(eps, base, {**base, "collision": 3.0, "hold": 0.0}, gamma=0.5)
    assert alt["impassable"]["return"] == pytest.approx(-6.0)
    assert alt["impassable"]["discounted_return"] == pytest.approx(-3.0)


def test_noise_probe_reads_the_actors_gaussian():
    from stable_baselines3 import PPO, SAC

    env = gym.make("MorphEntrance-v0")
    model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [16]}, seed=0, device="cpu")
    probe = GaussianProbe(SB3Policy(model))
    obs, _ = env.reset(seed=3)
    action, _ = probe.predict(obs)
    ref, _ = model.predict(obs[None], deterministic=True)
    assert np.array_equal(action, ref[0])          # the probe acts as the policy does
    with torch.no_grad():
        mean, log_std, _ = model.actor.get_action_dist_params(torch.as_tensor(obs[None]))
    s, m = log_std.exp().numpy()[0], mean.numpy()[0]
    assert np.allclose(probe.pre_tanh[-1], s)
    assert np.allclose(probe.action[-1], s * (1 - np.tanh(m) ** 2))
    res = rollout(env, probe, 4, max_steps=5)
    assert len(probe.action) == 1 + res.steps
    with pytest.raises(ValueError, match="--models: a SAC model"):
        GaussianProbe(SB3Policy(PPO("MlpPolicy", env, seed=0, device="cpu")))
