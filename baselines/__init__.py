"""Baseline controllers for morph-gym: RL (stable-baselines3) and imitation learning (BC, DAgger).

Installed as ``morph_gym_baselines`` (extra ``baselines``). ``load_policy(kind, path, env)``
returns an object with ``predict(obs, deterministic=True)``, the same signature as the NMPC
expert; the package registers ``ppo``, ``sac``, ``td3``, ``bc``, ``dagger`` and ``rsl_ppo``
(rsl-rl PPO, :mod:`morph_gym_baselines.rsl_adapter`, extra ``rsl``) with
``morph_gym.evaluate`` through the ``morph_gym.policies`` entry-point group, and its commands
(``train``, ``benchmark``, ``dataset``) with the ``morph-gym`` CLI through ``morph_gym.commands``.
Importing it registers the Minari storage format of its datasets
(:mod:`morph_gym_baselines.minari_storage`), so ``minari.load_dataset`` opens them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["load_policy", "RL_KINDS", "IMITATION_KINDS", "RSL_KINDS", "load_ppo", "load_sac",
           "load_td3", "load_bc", "load_dagger", "load_rsl_ppo", "load_training_config"]

try:
    from morph_gym_baselines import minari_storage as _minari_storage  # noqa: F401  (registers)
except ImportError:          # minari missing: the datasets need it, the policies do not
    pass

RL_KINDS = ("ppo", "sac", "td3")
IMITATION_KINDS = ("bc", "dagger")
RSL_KINDS = ("rsl_ppo",)


def load_policy(kind: str, path: str | Path, env: Any = None):
    """Load a trained baseline: ``kind`` in ppo, sac, td3 (SB3), bc, dagger (imitation) or
    rsl_ppo (rsl-rl; needs the ``rsl`` extra)."""
    if kind in RL_KINDS:
        from morph_gym_baselines.rl import load

        return load(kind, path, env)
    if kind in IMITATION_KINDS:
        from morph_gym_baselines.imitation import load

        return load(kind, path, env)
    if kind in RSL_KINDS:
        try:
            from morph_gym_baselines.rsl_adapter import load
        except ModuleNotFoundError as e:
            if e.name and e.name.split(".")[0] in ("rsl_rl", "tensordict"):
                raise ImportError(f"policy {kind!r} needs rsl-rl: pip install "
                                  "'morph-gym[rsl]'") from e
            raise
        return load(path, env)
    raise ValueError(f"kind: unknown baseline {kind!r} (expected one of "
                     f"{RL_KINDS + IMITATION_KINDS + RSL_KINDS})")


# Sections whose keys a base file need not list: the trainers check the top level against their
# own key sets, SB3 its hyperparameters, gym.make its kwargs, the NMPC its overrides, and the
# imitation trainer its sections against its DEFAULTS (so a child file may set a default the base
# file leaves out).
_OPEN_KEYS = frozenset({"", "hyperparams", "policy_kwargs", "env", "eval", "eval.env",
                        "expert_options", "training", "network", "network.depth", "dataset",
                        "dagger"})


def load_training_config(path: str | Path) -> dict[str, Any]:
    """A training config (``configs/train/*.yaml``) with its ``extends:`` chain applied: the one
    loading convention of :mod:`morph_gym.config` (safe, strict below the free sections)."""
    from morph_gym.config import load_layered

    return load_layered(path, what="--config", open_keys=_OPEN_KEYS)


def _entry(kind: str):
    def load(env: Any, model: str | None):
        if model is None:
            raise ValueError(f"--model: policy {kind!r} needs a trained model path")
        return load_policy(kind, model, env)
    load.__name__ = f"load_{kind}"
    load.__doc__ = f"``morph_gym.policies`` entry point: a trained {kind} policy from ``model``."
    return load


load_ppo, load_sac, load_td3, load_bc, load_dagger, load_rsl_ppo = (
    _entry(k) for k in RL_KINDS + IMITATION_KINDS + RSL_KINDS)
