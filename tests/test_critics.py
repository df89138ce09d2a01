"""LayerNorm critics for SAC and TD3 (morph_gym_baselines.critics): every hidden layer of every
Q-network is normalised, the actor is SB3's, the model saves and loads, and a config names it."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from morph_gym_baselines import rl
from morph_gym_baselines import load_training_config
from morph_gym_baselines.critics import LayerNormSACPolicy, LayerNormTD3Policy, policy_class


def _layers(net: nn.Module) -> list[type]:
    return [type(m) for m in net]


@pytest.mark.parametrize("algo,cls", [("sac", LayerNormSACPolicy), ("td3", LayerNormTD3Policy)])
def test_every_critic_hidden_layer_is_normalised(algo, cls):
    model = rl.ALGOS[algo](cls, "Pendulum-v1", policy_kwargs={"net_arch": [16, 8],
                                                              "n_critics": 3}, device="cpu")
    for critic in (model.critic, model.critic_target):
        assert len(critic.q_networks) == 3
        for q in critic.q_networks:
            assert _layers(q) == [nn.Linear, nn.LayerNorm, nn.ReLU, nn.Linear, nn.LayerNorm,
                                  nn.ReLU, nn.Linear]
            assert q[0].in_features == 3 + 1 and q[4].normalized_shape == (8,)
    # the optimiser trains the normalised networks, not SB3's replaced ones
    optimised = {id(p) for g in model.critic.optimizer.param_groups for p in g["params"]}
    assert optimised == {id(p) for p in model.critic.parameters()}
    assert nn.LayerNorm not in {type(m) for m in model.actor.modules()}


def test_saved_model_loads_with_the_same_values(tmp_path):
    model = rl.SAC(LayerNormSACPolicy, "Pendulum-v1", policy_kwargs={"net_arch": [16]},
                   learning_starts=20, seed=0, device="cpu")
    model.learn(60)
    model.save(tmp_path / "m.zip")
    loaded = rl.SAC.load(tmp_path / "m.zip", device="cpu")
    obs, act = torch.randn(5, 3), torch.randn(5, 1)
    for a, b in zip(model.critic(obs, act), loaded.critic(obs, act)):
        torch.testing.assert_close(a, b)
    assert isinstance(loaded.policy, LayerNormSACPolicy)


def test_config_names_the_policy(tmp_path):
    assert policy_class("MlpPolicy", "sac") == "MlpPolicy"
    assert policy_class("LayerNormMlpPolicy", "td3") is LayerNormTD3Policy
    with pytest.raises(ValueError, match="policy: LayerNormMlpPolicy"):
        policy_class("LayerNormMlpPolicy", "ppo")
    cfg = load_training_config("configs/train/sac_prior_ln.yaml")
    assert cfg["policy"] == "LayerNormMlpPolicy" and cfg["prior_data"]["ratio"] == 0.5
    small = {"algo": "sac", "n_envs": 2, "total_timesteps": 100, "policy": "LayerNormMlpPolicy",
             "policy_kwargs": {"net_arch": [16]},
             "hyperparams": {"learning_starts": 40, "batch_size": 16, "gradient_steps": 1,
                             "buffer_size": 500}}
    path = rl.train("sac", small, tmp_path, seed=0, progress=False)
    assert isinstance(rl.SAC.load(path, device="cpu").policy, LayerNormSACPolicy)
    assert isinstance(rl.load("sac", path).model.policy, LayerNormSACPolicy)   # as evaluate does
    for wrong in ("td3", "ppo"):
        with pytest.raises(ValueError, match=f"not a {wrong} model .its policy is LayerNormSAC"):
            rl.load(wrong, path)
    with pytest.raises(ValueError, match="policy"):
        rl.train("ppo", {**small, "algo": "ppo"}, tmp_path, seed=0, progress=False)
