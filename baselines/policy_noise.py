"""The exploration noise a trained SAC policy carries, measured on the states it visits.

``python -m morph_gym_baselines.policy_noise --models checkpoints/sac ... --episodes 20 --seed
5000 --json docs/results/policy_noise.json`` flies each model's deterministic action on the
SAC training task (:data:`morph_gym_baselines.reward_study.TASK`) and, at every step, reads its
actor's Gaussian before the tanh squashing: the std ``s`` of each action dimension, and the std
it puts on the action itself, ``s * (1 - tanh(m)^2)`` at the mean ``m`` (the first-order
propagation through the tanh). That second figure is on the same scale as the reward study's
``--noise``: the action noise at which passing stops paying more than stopping.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from tqdm.auto import tqdm

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.files import write_json
from morph_gym.rollout import rollout
from morph_gym.system import machine_description
from morph_gym_baselines.reward_study import TASK

__all__ = ["GaussianProbe", "measure", "main"]


class GaussianProbe:
    """A loaded SAC policy (:class:`morph_gym_baselines.rl.SB3Policy`) that acts as it does and
    records, for every observation it sees, its actor's pre-tanh std and the action-space std."""

    def __init__(self, policy: Any):
        from stable_baselines3 import SAC

        if not isinstance(policy.model, SAC):
            raise ValueError(f"--models: a SAC model is needed, got {type(policy.model).__name__}")
        self.policy = policy
        self.pre_tanh: list[np.ndarray] = []
        self.action: list[np.ndarray] = []

    def reset(self) -> None:
        self.policy.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        action, _ = self.policy.predict(obs, deterministic=True)
        x = np.asarray(obs, np.float32)[None]
        if self.policy.vec_normalize is not None:
            x = self.policy.vec_normalize.normalize_obs(x).astype(np.float32)
        with torch.no_grad():
            mean, log_std, _ = self.policy.model.actor.get_action_dist_params(torch.as_tensor(x))
        s, m = log_std.exp().numpy()[0], mean.numpy()[0]
        self.pre_tanh.append(s)
        self.action.append(s * (1.0 - np.tanh(m) ** 2))
        return action, None


def measure(model: str | Path, episodes: int, seed: int) -> dict[str, Any]:
    """The mean and quartiles over visited states of one model's noise, per action dimension
    and over all of them."""
    from morph_gym_baselines.rl import load

    env = gym.make("MorphEntrance-v0", overrides=TASK)
    probe = GaussianProbe(load("sac", model, env))
    for s in tqdm(range(seed, seed + episodes), desc=str(model), leave=False):
        rollout(env, probe, s)
    env.close()
    out: dict[str, Any] = {"states": len(probe.action)}
    for key, rows in (("pre_tanh_std", probe.pre_tanh), ("action_std", probe.action)):
        a = np.asarray(rows)
        out[key] = {"mean": float(a.mean()), "per_dim_mean": a.mean(axis=0).tolist(),
                    "quartiles": np.quantile(a, [0.25, 0.5, 0.75]).tolist()}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.policy_noise",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", required=True, help="SAC model files or run folders")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--json", type=Path)
    argv = sys.argv[1:] if argv is None else list(argv)
    a = ap.parse_args(argv)
    if a.episodes < 1:
        raise SystemExit("--episodes: must be at least 1")
    results = {str(m): measure(m, a.episodes, a.seed) for m in a.models}
    print(json.dumps({m: {k: r[k]["mean"] for k in ("pre_tanh_std", "action_std")}
                      for m, r in results.items()}, indent=1))
    if a.json:
        write_json(a.json, {"env_id": "MorphEntrance-v0", "overrides": TASK, "seed": a.seed,
                            "episodes": a.episodes, "results": results,
                            "machine": machine_description(),
                            "command": "python -m morph_gym_baselines.policy_noise "
                            + " ".join(argv)}, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
