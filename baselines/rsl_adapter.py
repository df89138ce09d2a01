"""PPO from rsl-rl (the legged_gym / Isaac Lab library, ``rsl-rl-lib``) on the native vector env.

Optional: needs the ``rsl`` extra (``pip install morph-gym[rsl]``); nothing else in the project
imports this module unless it is asked for (``morph-gym train rsl_ppo``, ``--policy rsl_ppo``).

- :class:`MorphRslVecEnv` is rsl-rl's ``VecEnv`` over
  :class:`morph_gym.vector_env.MorphEntranceVectorEnv` (same-step autoreset): observations as a
  ``TensorDict`` with one group ``policy`` (actor and critic read it), ``extras["time_outs"]`` for
  the time limit (rsl-rl then bootstraps those rewards with ``gamma * V(s_t)``), per-episode
  ``Episode/success``, ``Episode/collision`` (the evaluation's failure: wall, ground or flight
  box) and ``Episode/return`` (raw reward) in ``extras["log"]``, an optional difficulty
  curriculum and reward normalisation (rsl-rl's own ``EmpiricalDiscountedVariationNormalization``).
- :func:`train_rsl` trains with rsl-rl's ``OnPolicyRunner`` from a config with the keys of
  ``configs/train/ppo.yaml`` that apply and an ``rsl:`` section, rsl-rl's own train-config dict;
  validation episodes, the best checkpoint and ``progress.csv`` as the SB3 runs have them.
- :func:`load` gives back a policy with ``predict(obs, deterministic=True)`` (the actor's mean,
  with its empirical observation normalisation inside the network).
"""

from __future__ import annotations

import contextlib
import copy
import csv
import math
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
import yaml
from gymnasium.vector import AutoresetMode
from rsl_rl.env import VecEnv
from rsl_rl.models import MLPModel
from rsl_rl.modules import EmpiricalDiscountedVariationNormalization
from rsl_rl.runners import OnPolicyRunner
from tensordict import TensorDict

from morph_gym.config import deep_merge
from morph_gym.files import write_json
from morph_gym.layout import ACTION_DIM, OBS_DIM
from morph_gym.system import machine_description
from morph_gym.vector_env import MorphEntranceVectorEnv
from morph_gym_baselines.rl import (check_obs_batch, curriculum_difficulty, validate,
                                    validation_env_kwargs, validation_rank)

__all__ = ["MorphRslVecEnv", "RslPolicy", "OBS_GROUP", "default_runner_cfg", "runner_cfg",
           "make_runner", "train_rsl", "load"]

OBS_GROUP = "policy"
"""The one observation group: rsl-rl's actor and critic both read it."""


class MorphRslVecEnv(VecEnv):
    """rsl-rl ``VecEnv`` over the compiled batched simulator (CPU tensors sharing numpy memory).

    ``difficulty(steps)``, if given, sets ``randomization.difficulty`` from the env-steps taken so
    far (all envs counted); ``reward_gamma`` switches on reward normalisation by the running
    standard deviation of the discounted return with that discount."""

    def __init__(self, num_envs: int, seed: int | None = None,
                 difficulty: Callable[[int], float] | None = None,
                 reward_gamma: float | None = None, **env_kwargs: Any):
        self.venv = MorphEntranceVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP,
                                           **env_kwargs)
        self.num_envs = self.venv.num_envs
        self.num_actions = ACTION_DIM
        self.max_episode_length = self.venv.max_episode_steps
        self.device = "cpu"
        self.cfg = {"num_envs": self.num_envs, "env": copy.deepcopy(env_kwargs)}
        self.total_steps = 0
        self._difficulty = difficulty
        self._level: float | None = None
        self._reward_norm = (None if reward_gamma is None else
                             EmpiricalDiscountedVariationNormalization([], gamma=float(reward_gamma)))
        self._returns = np.zeros(self.num_envs)
        self._apply_difficulty()
        obs, _ = self.venv.reset(seed=seed)
        self._obs = obs

    @property
    def episode_length_buf(self) -> torch.Tensor:
        """Steps taken in each env's current episode (read-only: the env owns the counters)."""
        return torch.from_numpy(self.venv._steps)

    @property
    def difficulty(self) -> float:
        """The current ``randomization.difficulty`` of new episodes."""
        return float(self.venv.cfg.randomization.difficulty)

    def _apply_difficulty(self) -> None:
        if self._difficulty is None:
            return
        level = round(float(self._difficulty(self.total_steps)), 3)
        if level != self._level:
            self.venv.set_difficulty(level)
            self._level = level

    def _group(self, obs: np.ndarray) -> TensorDict:
        return TensorDict({OBS_GROUP: torch.from_numpy(obs)}, batch_size=[self.num_envs])

    def get_observations(self) -> TensorDict:
        return self._group(self._obs)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """One batched step; ``dones`` = terminated or truncated, ``extras["time_outs"]`` the
        truncated ones. The env clips actions to [-1, 1]; rsl-rl keeps the unclipped sample."""
        obs, rew, term, trunc, info = self.venv.step(actions.detach().cpu().numpy())
        self.total_steps += self.num_envs
        done = term | trunc
        self._returns += rew
        extras: dict[str, Any] = {"time_outs": torch.from_numpy(trunc)}
        if done.any():
            last = info["final_info"]
            extras["log"] = {
                "Episode/success": torch.from_numpy(last["is_success"][done].astype(np.float32)),
                "Episode/collision": torch.from_numpy(last["failed"][done].astype(np.float32)),
                "Episode/return": torch.from_numpy(self._returns[done].astype(np.float32))}
            self._returns[done] = 0.0
            extras["log"]["Curriculum/difficulty"] = self.difficulty
        self._apply_difficulty()
        self._obs = obs
        reward = torch.from_numpy(rew.astype(np.float32))
        if self._reward_norm is not None:
            reward = self._reward_norm(reward)
        return self._group(obs), reward, torch.from_numpy(done), extras

    def close(self) -> None:
        self.venv.close()


def default_runner_cfg() -> dict[str, Any]:
    """rsl-rl's train-config dict with the sizes of ``configs/train/ppo.yaml``: 32 steps per env,
    4 epochs of 4 minibatches (8192 transitions each at 1024 envs), 64x64 tanh actor and critic,
    empirical observation normalisation, initial std exp(-0.5), SB3's defaults for the value
    loss (coefficient 0.5, not clipped) and a fixed learning rate 3e-4."""
    mlp = {"class_name": "MLPModel", "hidden_dims": [64, 64], "activation": "tanh",
           "obs_normalization": True}
    return {
        "num_steps_per_env": 32,
        "save_interval": 100,
        "obs_groups": {"actor": [OBS_GROUP], "critic": [OBS_GROUP]},
        "actor": {**mlp, "distribution_cfg": {"class_name": "GaussianDistribution",
                                              "init_std": math.exp(-0.5), "std_type": "log"}},
        "critic": dict(mlp),
        "algorithm": {"class_name": "PPO", "num_learning_epochs": 4, "num_mini_batches": 4,
                      "learning_rate": 3e-4, "schedule": "fixed", "gamma": 0.99, "lam": 0.95,
                      "clip_param": 0.2, "entropy_coef": 0.0, "value_loss_coef": 0.5,
                      "use_clipped_value_loss": False, "max_grad_norm": 0.5},
        "logger": "tensorboard",
        "check_for_nan": True,
        "torch_compile_mode": None,
        "run_name": None,
    }


class _Runner(OnPolicyRunner):
    """``OnPolicyRunner`` whose every checkpoint (its periodic ``model_<it>.pt`` too) carries
    what :func:`load` needs to rebuild the actor."""

    def save(self, path: str, infos: dict | None = None) -> None:
        spec = {"actor": copy.deepcopy(self.cfg["actor"]),
                "obs_groups": copy.deepcopy(self.cfg["obs_groups"]),
                "obs_dim": OBS_DIM, "num_actions": ACTION_DIM}
        super().save(path, {**(infos or {}), "morph_gym": spec})


# Sections of the rsl-rl config whose keys the library's constructors check themselves.
_RSL_OPEN = frozenset({"rsl.obs_groups", "rsl.actor", "rsl.actor.distribution_cfg", "rsl.critic",
                       "rsl.algorithm"})


def runner_cfg(overrides: dict[str, Any] | None) -> dict[str, Any]:
    """:func:`default_runner_cfg` with a config's ``rsl:`` section merged over it (unknown
    top-level keys raise; the model and algorithm sections go to rsl-rl's constructors)."""
    return deep_merge(default_runner_cfg(), overrides, "rsl.", open_keys=_RSL_OPEN)


def make_runner(env: MorphRslVecEnv, cfg: dict[str, Any], log_dir: str | Path | None
                ) -> OnPolicyRunner:
    """rsl-rl's ``OnPolicyRunner`` on ``env`` (CPU) from the train-config dict ``cfg``, its
    model printout and git bookkeeping off (the run directory records the config and the
    machine instead); ``ValueError`` for a model or algorithm argument rsl-rl does not take."""
    try:
        with contextlib.redirect_stdout(None):
            runner = _Runner(env, copy.deepcopy(cfg), None if log_dir is None else str(log_dir),
                             device="cpu")
    except TypeError as e:      # an unexpected keyword for MLPModel, a distribution or PPO
        raise ValueError(f"rsl: {e}") from None
    runner.logger.git_status_repos = []
    return runner


_KNOWN = {"algo", "n_envs", "total_timesteps", "torch_threads", "normalize_reward", "curriculum",
          "eval", "env", "rsl"}
_PROGRESS = ["time/total_timesteps", "time/iterations", "time/fps", "rollout/success_rate",
             "rollout/collision_rate", "rollout/ep_rew_mean", "curriculum/difficulty",
             "train/value_loss", "train/surrogate_loss", "train/entropy", "train/learning_rate",
             "train/std", "eval/success_passable", "eval/safe_stop", "eval/collision",
             "eval/success", "eval/wall_s", "eval/timesteps"]


def _episode_mean(extras: list[dict[str, Any]], key: str) -> float:
    vals = [torch.as_tensor(e[key]).reshape(-1) for e in extras if key in e]
    return float(torch.cat(vals).float().mean()) if vals else math.nan


def train_rsl(config: dict[str, Any], out_dir: str | Path, seed: int,
              progress: bool = True) -> Path:
    """Train rsl-rl PPO from ``config`` (the top-level keys of ``configs/train/ppo.yaml`` that
    apply: ``n_envs``, ``total_timesteps``, ``torch_threads``, ``curriculum``, ``eval``, ``env``;
    ``normalize_reward``, default on; ``rsl``, merged over :func:`default_runner_cfg`); returns
    the saved model (``out_dir/model.pt``). The run directory holds ``model.pt``, ``best/`` (the
    checkpoint that ranks best on validation: ``rl.validation_rank``), ``config.yaml``, ``run.json``,
    ``progress.csv``, rsl-rl's TensorBoard events and console log (``rsl_rl.log``) and its
    periodic ``model_<iteration>.pt`` snapshots."""
    cfg = dict(config)
    unknown = sorted(set(cfg) - _KNOWN)
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown key in the rsl_ppo config (expected "
                         f"{sorted(_KNOWN)})")
    if cfg.get("algo", "rsl_ppo") != "rsl_ppo":
        raise ValueError(f"algo: config is for {cfg['algo']!r}, not 'rsl_ppo'")
    if "total_timesteps" not in cfg:
        raise ValueError("total_timesteps: missing")
    total = int(cfg["total_timesteps"])
    n_envs = int(cfg.get("n_envs", 1024))
    if total < 1 or n_envs < 1:
        raise ValueError("total_timesteps, n_envs: must be positive")
    rsl_cfg = runner_cfg(cfg.get("rsl"))
    batch = n_envs * int(rsl_cfg["num_steps_per_env"])
    iterations = max(1, math.ceil(total / batch))
    torch.set_num_threads(int(cfg.get("torch_threads", 1)))
    torch.manual_seed(seed)
    np.random.seed(seed)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)

    env_kwargs = dict(cfg.get("env") or {})
    cur = cfg.get("curriculum")
    difficulty = None
    if cur:
        bad = sorted(set(cur) ^ {"start", "end", "fraction"})
        if bad:
            raise ValueError(f"curriculum.{bad[0]}: unknown or missing key (expected start, end, "
                             "fraction)")
        difficulty = lambda steps: curriculum_difficulty(  # noqa: E731
            float(cur["start"]), float(cur["end"]), float(cur["fraction"]), total, steps)
    norm = cfg.get("normalize_reward", True)
    gamma = float(rsl_cfg["algorithm"].get("gamma", 0.99)) if norm else None
    env = MorphRslVecEnv(n_envs, seed=seed, difficulty=difficulty, reward_gamma=gamma,
                         **env_kwargs)

    eval_cfg = dict(cfg.get("eval") or {})
    eval_kwargs = validation_env_kwargs(env_kwargs, eval_cfg)
    eval_venv, seeds = None, []
    if eval_cfg.get("freq", 0):
        first = int(eval_cfg.get("seed", 5_000))
        seeds = list(range(first, first + int(eval_cfg.get("episodes", 200))))
        eval_venv = MorphEntranceVectorEnv(len(seeds), autoreset_mode=AutoresetMode.SAME_STEP,
                                           **eval_kwargs)

    (out_dir / "config.yaml").write_text(yaml.safe_dump(
        {"algo": "rsl_ppo", "seed": seed, **cfg}, sort_keys=False))
    runner = make_runner(env, rsl_cfg, out_dir)
    fh = open(out_dir / "progress.csv", "w", newline="")
    writer = csv.DictWriter(fh, fieldnames=_PROGRESS)
    writer.writeheader()
    state = {"best": (-math.inf, -math.inf), "next": 0, "t0": time.time()}
    bar = None
    if progress:
        from morph_gym.system import progress as progress_bar

        bar = progress_bar(range(iterations), desc="rsl_ppo", unit="it", total=iterations)

    def evaluate(row: dict[str, Any], steps: int) -> None:
        runner.alg.eval_mode()
        s = validate(eval_venv, RslPolicy(runner.alg.get_policy()), seeds)
        runner.alg.train_mode()
        row.update({"eval/success_passable": s["success_rate_passable"],
                    "eval/safe_stop": s["success_rate_impassable"],
                    "eval/collision": s["collision_rate"], "eval/success": s["success"],
                    "eval/wall_s": time.time() - state["t0"], "eval/timesteps": steps})
        if runner.logger.writer is not None:
            for key in ("success_passable", "safe_stop", "collision", "success"):
                runner.logger.writer.add_scalar(f"Eval/{key}", row[f"eval/{key}"], steps)
        if validation_rank(s) > state["best"]:
            state["best"] = validation_rank(s)
            best = out_dir / "best"
            best.mkdir(parents=True, exist_ok=True)
            runner.save(str(best / "model.pt"))
            write_json(best / "validation.json",
                       {"timesteps": steps, "seeds": [seeds[0], seeds[-1]],
                        **{k: v for k, v in s.items() if not k.startswith("compute")}}, indent=2)
        state["next"] = steps + int(eval_cfg["freq"])

    log = runner.logger.log

    def log_and_validate(**kw: Any) -> None:
        """rsl-rl's per-iteration log, then the run's progress row (and validation when due)."""
        extras = list(runner.logger.ep_extras)
        log(**kw)
        steps = (kw["it"] + 1) * batch
        row: dict[str, Any] = {
            "time/total_timesteps": steps, "time/iterations": kw["it"] + 1,
            "time/fps": batch / max(1e-9, kw["collect_time"] + kw["learn_time"]),
            "rollout/success_rate": _episode_mean(extras, "Episode/success"),
            "rollout/collision_rate": _episode_mean(extras, "Episode/collision"),
            "rollout/ep_rew_mean": _episode_mean(extras, "Episode/return"),
            "curriculum/difficulty": env.difficulty,
            "train/value_loss": kw["loss_dict"]["value"],
            "train/surrogate_loss": kw["loss_dict"]["surrogate"],
            "train/entropy": kw["loss_dict"]["entropy"],
            "train/learning_rate": kw["learning_rate"],
            "train/std": float(kw["action_std"].detach().mean())}
        if eval_venv is not None and (steps >= state["next"] or kw["it"] + 1 == iterations):
            evaluate(row, steps)
        writer.writerow(row)
        fh.flush()
        if bar is not None:
            bar.update(1)

    runner.logger.log = log_and_validate
    t0 = time.time()
    try:
        if eval_venv is not None:
            row: dict[str, Any] = {"time/total_timesteps": 0, "time/iterations": 0}
            evaluate(row, 0)
            writer.writerow(row)
        with open(out_dir / "rsl_rl.log", "w") as console, contextlib.redirect_stdout(console):
            runner.learn(num_learning_iterations=iterations)
    finally:
        if runner.logger.writer is not None:
            runner.logger.writer.close()      # rsl-rl stops only its own writers, not TensorBoard's
        fh.close()
        if bar is not None:
            bar.close()
    elapsed = time.time() - t0
    with contextlib.suppress(OSError):
        (out_dir / "git").rmdir()        # rsl-rl's code-state folder, empty with git logging off
    path = out_dir / "model.pt"
    runner.save(str(path))
    write_json(out_dir / "run.json", {
        "algo": "rsl_ppo", "seed": seed, "total_timesteps": iterations * batch,
        "iterations": iterations, "n_envs": n_envs, "seconds": elapsed,
        "machine": machine_description()}, indent=2)
    env.close()
    if eval_venv is not None:
        eval_venv.close()
    return path


class RslPolicy:
    """An rsl-rl actor behind ``predict(obs, deterministic=True)``: the Gaussian's mean (or a
    sample), clipped to the action space as the env does; the actor's empirical observation
    normalisation is part of the network."""

    def __init__(self, actor: MLPModel):
        self.actor = actor

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        """The action for one observation ``(OBS_DIM,)`` or a batch ``(n, OBS_DIM)``;
        ``ValueError`` on another shape or a non-finite value."""
        obs = check_obs_batch(obs)
        x = torch.from_numpy(obs.reshape(-1, OBS_DIM))
        with torch.inference_mode():
            a = self.actor(TensorDict({OBS_GROUP: x}, batch_size=[len(x)]),
                           stochastic_output=not deterministic)
        a = np.clip(a.numpy(), -1.0, 1.0).astype(np.float32, copy=False)
        return (a[0] if obs.ndim == 1 else a), None

    def reset(self) -> None:
        pass


def load(path: str | Path, env: Any = None) -> RslPolicy:
    """The actor of an rsl-rl checkpoint written by :func:`train_rsl` (``model.pt``, or a run
    directory holding one)."""
    from rsl_rl.utils import resolve_class

    path = Path(path)
    if path.is_dir():
        path = path / "model.pt"
    if not path.is_file():
        raise ValueError(f"--model: no rsl-rl checkpoint at {path}")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises several types for a file that is not a checkpoint
        raise ValueError(f"--model: {path} is not a readable torch checkpoint "
                         f"({type(e).__name__}: {e})") from None
    spec = ((ckpt.get("infos") or {}).get("morph_gym") if isinstance(ckpt, dict) else None)
    if not spec or "actor_state_dict" not in ckpt:
        raise ValueError(f"--model: {path} is not a morph-gym rsl_ppo checkpoint (no actor spec)")
    if spec["obs_dim"] != OBS_DIM or spec["num_actions"] != ACTION_DIM:
        raise ValueError(f"--model: {path} was trained on observations ({spec['obs_dim']},) "
                         f"and actions ({spec['num_actions']},), not ({OBS_DIM},) / "
                         f"({ACTION_DIM},)")
    cls, kwargs = resolve_class(spec["actor"])
    obs = TensorDict({g: torch.zeros(1, OBS_DIM) for g in spec["obs_groups"]["actor"]},
                     batch_size=[1])
    actor = cls(obs, spec["obs_groups"], "actor", ACTION_DIM, **kwargs)
    actor.load_state_dict(ckpt["actor_state_dict"])
    actor.eval()
    return RslPolicy(actor)
