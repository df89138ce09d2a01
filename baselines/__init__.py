"""Baseline controllers for morph-gym: RL (stable-baselines3) and imitation learning (BC, DAgger).

``load_policy(kind, path, env)`` returns an object with ``predict(obs, deterministic=True)``, the
same signature as the NMPC expert, so ``morph_gym.evaluate`` treats every controller alike.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["load_policy"]


def load_policy(kind: str, path: str | Path, env: Any = None):
    """Load a trained baseline: ``kind`` in ppo, sac, td3 (SB3) or bc, dagger (imitation)."""
    if kind in ("ppo", "sac", "td3"):
        from baselines.rl import load

        return load(kind, path, env)
    if kind in ("bc", "dagger"):
        from baselines.imitation import load

        return load(kind, path, env)
    raise ValueError(f"kind: unknown baseline {kind!r}")
