"""What the reward pays for passing against stopping before every wall, measured.

``python -m morph_gym_baselines.reward_study --episodes 100 --seed 5000 --json
docs/results/reward_study.json`` flies two behaviours on the SAC/PPO training task
(``MorphEntrance-v0`` with ``randomization.impassable_share: 0.5``, the configs' ``env``) on
validation seeds:

- **pass**: the NMPC expert (it passes every passable opening and holds before the others);
- **stop**: stop before every wall: :class:`~morph_gym_baselines.dataset.ScriptedExpert` told
  that no opening is passable, so it flies to the hold point 0.7 m in front of every wall;
- **go**: go for every opening: the same scripted expert told that every opening is passable,
  so it folds and flies into the impassable ones too.

A policy that cannot yet tell the openings apart chooses between stop and go; the expected
return of each at an impassable share ``s`` is ``s * G_impassable + (1 - s) * G_passable``
(the ``reward-mix`` table of docs/rl.md).

Each is also flown with Gaussian noise on its actions (``--noise``, normalised action units,
clipped to [-1, 1]): an exploring policy is a noisy one. Every step's reward terms
(``info["reward_*"]``) are kept, so the returns under other reward weights are the same episodes
re-summed (the weights change no trajectory): ``--weights`` lists the alternatives. The result
gives, per behaviour, noise and weights, the mean undiscounted and discounted (``--gamma``)
return over passable and over impassable episodes, and the outcome rates.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.files import write_json
from morph_gym.rollout import rollout
from morph_gym.system import machine_description
from morph_gym_baselines.dataset import ScriptedExpert

__all__ = ["TERMS", "StopEverywhere", "GoEverywhere", "NoisyPolicy", "fly", "returns", "study", "main"]

# reward term (info key) -> the reward config's weight it scales
TERMS = {"reward_progress": "progress", "reward_pass": "pass_bonus", "reward_goal": "goal_bonus",
         "reward_collision": "collision", "reward_hold": "hold", "reward_morph": "morph",
         "reward_effort": "effort", "reward_smooth": "smooth"}
TASK = {"randomization": {"impassable_share": 0.5}}        # configs/train/{ppo,sac,td3}.yaml env


class StopEverywhere(ScriptedExpert):
    """The scripted expert with every opening taken as impassable: it holds before each wall."""

    def _passable(self, o: np.ndarray) -> bool:
        return False


class GoEverywhere(ScriptedExpert):
    """The scripted expert with every opening taken as passable: it goes for each one."""

    def _passable(self, o: np.ndarray) -> bool:
        return True


class NoisyPolicy:
    """``policy`` with Gaussian noise of std ``sigma`` on its actions, clipped to [-1, 1]."""

    def __init__(self, policy: Any, sigma: float, seed: int):
        self.policy, self.sigma = policy, float(sigma)
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        a, _ = self.policy.predict(obs, deterministic=True)
        if self.sigma > 0:
            a = np.clip(a + self.rng.normal(0.0, self.sigma, np.shape(a)), -1.0, 1.0)
        return np.asarray(a, np.float32), None


def fly(policy: Any, env: gym.Env, seeds: list[int], desc: str) -> list[dict[str, Any]]:
    """Per episode: the outcome and every step's reward terms (``(steps, len(TERMS))``)."""
    out = []
    for s in tqdm(seeds, desc=desc, leave=False):
        terms: list[list[float]] = []
        res = rollout(env, policy, s, on_step=lambda st: terms.append(
            [float(st.info[k]) for k in TERMS]))
        out.append({"seed": s, "passable": bool(res.passable), "success": bool(res.success),
                    "collision": bool(res.collision), "terms": np.asarray(terms)})
    return out


def returns(episodes: list[dict[str, Any]], base: dict[str, float], weights: dict[str, float],
            gamma: float) -> dict[str, Any]:
    """Mean returns under ``weights`` (the reward weights; the episodes were flown with
    ``base``), over passable and impassable episodes, undiscounted and discounted."""
    scale = np.array([weights[w] / base[w] if base[w] else 0.0 for w in TERMS.values()])
    out: dict[str, Any] = {}
    for label, want in (("passable", True), ("impassable", False)):
        eps = [e for e in episodes if e["passable"] == want]
        if not eps:
            continue
        r = [e["terms"] @ scale for e in eps]
        disc = [float(np.sum(x * gamma ** np.arange(len(x)))) for x in r]
        out[label] = {"episodes": len(eps), "return": float(np.mean([x.sum() for x in r])),
                      "discounted_return": float(np.mean(disc)),
                      "success": float(np.mean([e["success"] for e in eps])),
                      "collision": float(np.mean([e["collision"] for e in eps]))}
    return out


def study(episodes: int, seed: int, noise: list[float], alternatives: dict[str, dict[str, float]],
          gamma: float) -> dict[str, Any]:
    """Both behaviours at every noise level, their returns under the task's weights and under
    each alternative (a partial dict of reward weights)."""
    from morph_gym.nmpc import NMPCPolicy

    env = gym.make("MorphEntrance-v0", overrides=TASK)
    base = env.unwrapped.cfg.reward.to_dict()
    seeds = list(range(seed, seed + episodes))
    behaviours = {"pass": NMPCPolicy(env), "stop": StopEverywhere(env), "go": GoEverywhere(env)}
    table: dict[str, Any] = {}
    for name, policy in behaviours.items():
        for sigma in noise:
            eps = fly(NoisyPolicy(policy, sigma, seed), env, seeds, f"{name} sigma={sigma}")
            row = {"task": returns(eps, base, base, gamma)}
            for alt, w in alternatives.items():
                row[alt] = returns(eps, base, {**base, **w}, gamma)
            table.setdefault(name, {})[str(sigma)] = row
    env.close()
    return {"env_id": "MorphEntrance-v0", "overrides": TASK, "seed": seed, "episodes": episodes,
            "gamma": gamma, "weights": base, "alternatives": alternatives, "results": table,
            "machine": machine_description()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.reward_study",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.1, 0.3])
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--weights", type=json.loads, default={
        "collision_50": {"collision": 50.0}, "no_hold": {"hold": 0.0},
        "collision_2": {"collision": 2.0}},
        help='JSON {name: {weight: value}}, alternatives to the task\'s reward weights')
    ap.add_argument("--json", type=Path)
    argv = sys.argv[1:] if argv is None else list(argv)
    a = ap.parse_args(argv)
    out = study(a.episodes, a.seed, a.noise, a.weights, a.gamma)
    print(json.dumps(out["results"], indent=1))
    if a.json:
        write_json(a.json, {**out, "command": "python -m morph_gym_baselines.reward_study "
                            + " ".join(argv)}, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
