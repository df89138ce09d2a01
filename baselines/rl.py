"""RL baselines with stable-baselines3 (PPO, SAC, TD3) on the native vector env.

- :class:`MorphSB3VecEnv` adapts :class:`morph_gym.vector_env.MorphEntranceVectorEnv` (same-step
  autoreset) to SB3's ``VecEnv``: ``terminal_observation``, ``TimeLimit.truncated`` and
  ``is_success`` in each env's info, so ``VecMonitor``, ``VecNormalize`` and ``EvalCallback``
  work unchanged.
- :func:`train` reads a training config (``configs/train/{ppo,sac,td3}.yaml``), trains with a
  progress bar, a difficulty curriculum and periodic evaluation (success rate logged), writes
  CSV learning curves, and saves the model, its ``VecNormalize`` statistics, the exact config and
  the seed side by side.
- :func:`load` gives back a policy with ``predict(obs, deterministic=True)`` that applies the
  saved observation normalisation.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.callbacks import (BaseCallback, CallbackList, CheckpointCallback,
                                                EvalCallback)
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

import morph_gym  # noqa: F401
from morph_gym.layout import ACTION_DIM, OBS_DIM
from morph_gym.system import machine_description
from morph_gym.vector_env import MorphEntranceVectorEnv

__all__ = ["MorphSB3VecEnv", "CurriculumCallback", "train", "load", "ALGOS", "make_train_env",
           "load_start_states"]

ALGOS = {"ppo": PPO, "sac": SAC, "td3": TD3}


class MorphSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over the compiled batched simulator (no per-env Python env objects)."""

    def __init__(self, num_envs: int, seed: int | None = None, **env_kwargs: Any):
        self.venv = MorphEntranceVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP,
                                           **env_kwargs)
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)
        self._seed = seed
        self._actions: np.ndarray | None = None

    def reset(self):
        seed = self._seeds[0] if any(s is not None for s in self._seeds) else self._seed
        obs, _ = self.venv.reset(seed=seed)
        self._seed = None
        self._reset_seeds()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)

    def step_wait(self):
        obs, rew, term, trunc, info = self.venv.step(self._actions)
        done = term | trunc
        src = info.get("final_info", info)
        success = src["is_success"]
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            d: dict[str, Any] = {"is_success": bool(success[i])}
            if done[i]:
                d["terminal_observation"] = info["final_obs"][i]
                d["TimeLimit.truncated"] = bool(trunc[i])
                d["collision"] = bool(src["collision"][i])
            infos.append(d)
        return obs, rew.astype(np.float32), done, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.venv, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name, value, indices=None):
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        out = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [out for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [self.venv.render()]


class CurriculumCallback(BaseCallback):
    """Raise ``randomization.difficulty`` linearly from ``start`` to ``end`` over the first
    ``fraction`` of training (the training env only; evaluation runs at full difficulty).
    ``total=None`` takes the length of the ``learn`` call (so rl-zoo3's ``-n`` rescales it)."""

    def __init__(self, start: float, end: float, fraction: float, total: int | None = None):
        super().__init__()
        self.start, self.end, self.fraction, self.total = start, end, fraction, total
        self._last = None

    def _on_training_start(self) -> None:
        if self.total is None:
            self.total = self.model._total_timesteps

    def _difficulty(self) -> float:
        f = min(1.0, self.num_timesteps / max(1.0, self.fraction * self.total))
        return self.start + (self.end - self.start) * f

    def _on_step(self) -> bool:
        d = round(self._difficulty(), 3)
        if d != self._last:
            self.training_env.env_method("set_difficulty", d)
            self._last = d
            self.logger.record("curriculum/difficulty", d)
        return True


def load_start_states(dataset: str | Path, root: str | Path | None = None
                      ) -> dict[str, np.ndarray]:
    """The simulator states of a Minari dataset recorded with ``morph-gym dataset --snapshots``
    (``dataset``: its id, under ``root`` or ``$MINARI_DATASETS_PATH``, or its local folder): every
    state an action was taken from (each episode's final state is not a start), stacked as
    :meth:`morph_gym.vector_env.MorphEntranceVectorEnv.set_start_states` takes them."""
    from morph_gym_baselines.dataset import open_dataset

    try:
        ds = open_dataset(dataset, root)
    except FileNotFoundError as e:
        raise FileNotFoundError(f"start_states.dataset: {e}; record it with `morph-gym dataset "
                                "--episodes 200 --seed 4000 --snapshots --dataset-id "
                                f"{dataset}`") from None
    parts: dict[str, list[np.ndarray]] = {}
    for ep in ds.iterate_episodes():
        state = (ep.infos or {}).get("state")
        if not state:
            raise ValueError(f"start_states.dataset: {dataset} has no simulator snapshots "
                             "(record it with --snapshots)")
        for k, v in state.items():
            parts.setdefault(k, []).append(v[:-1])
    return {k: np.concatenate(v) for k, v in parts.items()}


def make_train_env(n_envs: int, seed: int, env_kwargs: dict[str, Any],
                   normalize: dict[str, Any] | None,
                   start_states: dict[str, Any] | None = None) -> VecEnv:
    """The training VecEnv: native batched env, ``VecMonitor``, optional ``VecNormalize``;
    ``start_states: {dataset, root, probability}`` starts that share of the training episodes
    from the expert states of a Minari dataset (expert-state resets; see
    :func:`load_start_states`)."""
    base = MorphSB3VecEnv(n_envs, seed=seed, **env_kwargs)
    if start_states:
        unknown = sorted(set(start_states) - {"dataset", "root", "probability"})
        if unknown:
            raise ValueError(f"start_states.{unknown[0]}: unknown key (expected dataset, root, "
                             "probability)")
        if "dataset" not in start_states:
            raise ValueError("start_states.dataset: missing (a Minari dataset id or folder)")
        base.venv.set_start_states(load_start_states(start_states["dataset"],
                                                     start_states.get("root")),
                                   float(start_states.get("probability", 0.5)))
    venv: VecEnv = VecMonitor(base)
    if normalize:
        venv = VecNormalize(venv, **normalize)
    return venv


def train(algo: str, config: dict[str, Any], out_dir: Path, seed: int,
          progress: bool = True) -> Path:
    """Train ``algo`` from ``config``; returns the saved model path (``out_dir/model.zip``)."""
    if algo not in ALGOS:
        raise ValueError(f"algo: expected one of {sorted(ALGOS)}, got {algo!r}")
    cfg = dict(config)
    known = {"algo", "n_envs", "total_timesteps", "policy", "policy_kwargs", "hyperparams",
             "normalize", "curriculum", "eval", "env", "action_noise", "torch_threads",
             "start_states"}
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown key in the {algo} config (expected {sorted(known)})")
    if cfg.get("algo", algo) != algo:
        raise ValueError(f"algo: config is for {cfg['algo']!r}, not {algo!r}")
    total = int(cfg["total_timesteps"])
    # one thread: small MLPs gain little from more, and oversubscribed cores slow torch badly
    torch.set_num_threads(int(cfg.get("torch_threads", 1)))
    n_envs = int(cfg.get("n_envs", 1))
    env_kwargs = dict(cfg.get("env") or {})
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    normalize = cfg.get("normalize")
    venv = make_train_env(n_envs, seed, env_kwargs, normalize, cfg.get("start_states"))
    eval_cfg = dict(cfg.get("eval") or {})
    # evaluation always runs at the configured evaluation difficulty (full by default)
    eval_kwargs = dict(env_kwargs)
    eval_kwargs["overrides"] = {**(env_kwargs.get("overrides") or {})}
    eval_kwargs["overrides"]["randomization"] = {
        **(eval_kwargs["overrides"].get("randomization") or {}),
        "difficulty": float(eval_cfg.get("difficulty", 1.0))}
    eval_env: VecEnv = VecMonitor(MorphSB3VecEnv(1, seed=int(eval_cfg.get("seed", 5_000)),
                                                 **eval_kwargs))
    if normalize:
        # same wrapper chain as training so that EvalCallback can sync the statistics
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False,
                                norm_obs=normalize.get("norm_obs", True))

    hyper = dict(cfg.get("hyperparams") or {})
    noise = cfg.get("action_noise")
    if noise:
        hyper["action_noise"] = NormalActionNoise(np.zeros(7), float(noise) * np.ones(7))
    model = ALGOS[algo](cfg.get("policy", "MlpPolicy"), venv, seed=seed, verbose=0,
                        policy_kwargs=cfg.get("policy_kwargs"), device="cpu", **hyper)
    model.set_logger(configure(str(out_dir), ["csv"]))

    # periodic snapshots (with normalisation statistics) so an interrupted run keeps a model
    callbacks: list[BaseCallback] = [CheckpointCallback(
        save_freq=max(1, total // 10 // n_envs), save_path=str(out_dir / "snapshots"),
        name_prefix="model", save_vecnormalize=True)]
    cur = cfg.get("curriculum")
    if cur:
        callbacks.append(CurriculumCallback(float(cur["start"]), float(cur["end"]),
                                            float(cur["fraction"]), total))
    if eval_cfg.get("freq", 0):
        callbacks.append(EvalCallback(
            eval_env, callback_on_new_best=_SaveNormalization(out_dir / "best"),
            n_eval_episodes=int(eval_cfg.get("episodes", 20)),
            eval_freq=max(1, int(eval_cfg["freq"]) // n_envs), log_path=str(out_dir),
            best_model_save_path=str(out_dir / "best"), deterministic=True, verbose=0))
    (out_dir / "config.yaml").write_text(yaml.safe_dump({"algo": algo, "seed": seed, **cfg},
                                                        sort_keys=False))
    t0 = time.time()
    model.learn(total_timesteps=total, callback=CallbackList(callbacks), progress_bar=progress)
    elapsed = time.time() - t0
    path = out_dir / "model.zip"
    model.save(path)
    if isinstance(venv, VecNormalize):
        venv.save(str(out_dir / "vecnormalize.pkl"))
    (out_dir / "run.json").write_text(json.dumps({
        "algo": algo, "seed": seed, "total_timesteps": total, "n_envs": n_envs,
        "seconds": elapsed, "machine": machine_description()}, indent=2))
    venv.close()
    return path


class _SaveNormalization(BaseCallback):
    """Save the VecNormalize statistics next to each new best model (EvalCallback's best/)."""

    def __init__(self, path: Path):
        super().__init__()
        self.path = Path(path)

    def _on_step(self) -> bool:
        venv = self.model.get_vec_normalize_env()
        if venv is not None:
            self.path.mkdir(parents=True, exist_ok=True)
            venv.save(str(self.path / "vecnormalize.pkl"))
        return True


class SB3Policy:
    """A trained SB3 model behind ``predict(obs, deterministic=True)``; observations go through
    the saved ``VecNormalize`` statistics (its own ``normalize_obs``) when the run had them."""

    def __init__(self, model, vec_normalize: VecNormalize | None = None):
        self.model = model
        self.vec_normalize = vec_normalize

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        """The action for one observation ``(OBS_DIM,)`` or a batch ``(n, OBS_DIM)``;
        ``ValueError`` on another shape or a non-finite value."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim not in (1, 2) or obs.shape[-1] != OBS_DIM:
            raise ValueError(f"obs: expected shape ({OBS_DIM},) or (n, {OBS_DIM}), got "
                             f"{obs.shape}")
        if not np.isfinite(obs).all():
            raise ValueError("obs: contains NaN or inf")
        if self.vec_normalize is not None:
            obs = self.vec_normalize.normalize_obs(obs).astype(np.float32)
        action, _ = self.model.predict(obs, deterministic=deterministic)
        return np.asarray(action, dtype=np.float32), None

    def reset(self) -> None:
        pass


def load(algo: str, path: str | Path, env: gym.Env | None = None) -> SB3Policy:
    """Load ``model.zip`` (a file or its run directory) with its ``vecnormalize.pkl`` if present:
    next to the model, or in rl-zoo3's layout (``<run>/<env id>.zip`` with
    ``<run>/<env id>/vecnormalize.pkl``)."""
    path = Path(path)
    if path.is_dir():
        model_path = path / "model.zip" if (path / "model.zip").is_file() else path / "best_model.zip"
    else:
        model_path = path
    if not model_path.is_file():
        raise ValueError(f"--model: no SB3 model at {model_path}")
    if algo not in ALGOS:
        raise ValueError(f"kind: expected one of {sorted(ALGOS)}, got {algo!r}")
    try:
        import zipfile

        with zipfile.ZipFile(model_path) as zf:
            data = json.loads(zf.read("data"))
    except (zipfile.BadZipFile, KeyError, ValueError, OSError) as e:
        raise ValueError(f"--model: {model_path} is not a readable SB3 model ({e})") from None
    # SB3 stores the policy class, whose name tells the algorithm family
    policy_init = str(data.get("policy_class", {}).get("__init__", ""))
    expected = {"ppo": "ActorCriticPolicy", "sac": "SACPolicy", "td3": "TD3Policy"}[algo]
    if f"{expected}.__init__" not in policy_init:
        found = policy_init.split()[1].split(".")[0] if policy_init.count(" ") > 1 else "?"
        raise ValueError(f"--model: {model_path} is not a {algo} model (its policy is {found})")
    model = ALGOS[algo].load(model_path, device="cpu")
    if model.observation_space.shape != (OBS_DIM,) or model.action_space.shape != (ACTION_DIM,):
        raise ValueError(f"--model: {model_path} was trained on observations "
                         f"{model.observation_space.shape} and actions "
                         f"{model.action_space.shape}, not ({OBS_DIM},) / ({ACTION_DIM},)")
    norm = model_path.parent / "vecnormalize.pkl"
    if not norm.is_file():
        norm = model_path.with_suffix("") / "vecnormalize.pkl"
    vec_normalize = None
    if norm.is_file():
        import pickle

        try:
            with open(norm, "rb") as fh:
                vec_normalize = pickle.load(fh)   # statistics only; no env is attached
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError) as e:
            raise ValueError(f"--model: {norm} is not readable ({type(e).__name__}: {e})"
                             ) from None
        if not isinstance(vec_normalize, VecNormalize):
            raise ValueError(f"--model: {norm} holds a {type(vec_normalize).__name__}, "
                             "not VecNormalize statistics")
        vec_normalize.training = False
    return SB3Policy(model, vec_normalize)
