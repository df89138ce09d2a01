"""Q-networks with layer normalisation for SAC and TD3 (RLPD, Ball et al., ICML 2023).

RLPD's ablations find LayerNorm in the critic the ingredient that matters most when a replay holds
prior data: it bounds the Q-values the critic can extrapolate to actions the data never took, which
is what makes an off-policy learner's value estimates blow up and its policy oscillate.

``policy: LayerNormMlpPolicy`` in a SAC or TD3 config (``configs/train/sac_prior_ln.yaml``) uses
SB3's ``MlpPolicy`` with every hidden layer of every critic followed by ``nn.LayerNorm`` (before
the activation, as in RLPD). The actor is SB3's. Everything else (``net_arch``, ``n_critics``,
target networks) is SB3's own, so a saved model loads with ``SAC.load``/``TD3.load`` wherever this
package is importable.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, create_mlp
from stable_baselines3.sac.policies import SACPolicy
from stable_baselines3.td3.policies import TD3Policy
from torch import nn

__all__ = ["LayerNormCritic", "LayerNormSACPolicy", "LayerNormTD3Policy", "POLICIES",
           "policy_class"]


class LayerNormCritic(ContinuousCritic):
    """SB3's ``ContinuousCritic`` whose Q-networks normalise every hidden layer."""

    def __init__(self, observation_space: Any, action_space: Any, net_arch: list[int],
                 features_extractor: BaseFeaturesExtractor, features_dim: int,
                 activation_fn: type[nn.Module] = nn.ReLU, **kwargs: Any) -> None:
        super().__init__(observation_space, action_space, net_arch, features_extractor,
                         features_dim, activation_fn, **kwargs)
        in_dim = self.q_networks[0][0].in_features       # features and action, as SB3's
        for idx in range(self.n_critics):
            q_net = nn.Sequential(*create_mlp(in_dim, 1, list(net_arch), activation_fn,
                                              post_linear_modules=[nn.LayerNorm]))
            self.add_module(f"qf{idx}", q_net)        # replaces SB3's plain one of that name
            self.q_networks[idx] = q_net


def _layer_norm_critic(policy: SACPolicy | TD3Policy,
                       features_extractor: BaseFeaturesExtractor | None) -> LayerNormCritic:
    critic_kwargs = policy._update_features_extractor(policy.critic_kwargs, features_extractor)
    return LayerNormCritic(**critic_kwargs).to(policy.device)


class LayerNormSACPolicy(SACPolicy):
    """SAC's ``MlpPolicy`` with :class:`LayerNormCritic` critics."""

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None
                    ) -> LayerNormCritic:
        return _layer_norm_critic(self, features_extractor)


class LayerNormTD3Policy(TD3Policy):
    """TD3's ``MlpPolicy`` with :class:`LayerNormCritic` critics."""

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None
                    ) -> LayerNormCritic:
        return _layer_norm_critic(self, features_extractor)


# config name -> the class for each off-policy algorithm
POLICIES = {"LayerNormMlpPolicy": {"sac": LayerNormSACPolicy, "td3": LayerNormTD3Policy}}


def policy_class(name: str, algo: str) -> str | type:
    """The SB3 ``policy`` argument for the config's ``policy: name``: SB3's own names pass
    through, this module's become their class for ``algo`` (a ``ValueError`` for an algorithm
    that has none)."""
    if name not in POLICIES:
        return name
    if algo not in POLICIES[name]:
        raise ValueError(f"policy: {name} is for {sorted(POLICIES[name])}, not {algo!r}")
    return POLICIES[name][algo]
