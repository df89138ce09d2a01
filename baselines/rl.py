"""RL baselines with stable-baselines3 (PPO, SAC, TD3) on the native vector env.

- :class:`MorphSB3VecEnv` adapts :class:`morph_gym.vector_env.MorphEntranceVectorEnv` (same-step
  autoreset) to SB3's ``VecEnv``: ``terminal_observation``, ``TimeLimit.truncated`` and
  ``is_success`` in each env's info, so ``VecMonitor``, ``VecNormalize`` and SB3's callbacks
  work unchanged.
- :func:`train` reads a training config (``configs/train/{ppo,sac,td3}.yaml``), trains with a
  progress bar, a difficulty curriculum and batched validation episodes that log the learning
  curves into ``progress.csv`` and keep the best model, and saves the model, its
  ``VecNormalize`` statistics, the exact config and the seed side by side.
- :func:`load` gives back a policy with ``predict(obs, deterministic=True)`` that applies the
  saved observation normalisation.
"""

from __future__ import annotations

import json
import math
import re
import signal
import threading
import time
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

import morph_gym  # noqa: F401
from morph_gym.env import real_array
from morph_gym.evaluate import summarize
from morph_gym.layout import ACTION_DIM, OBS_DIM, OBS_WALL_DIM
from morph_gym.rollout import rollout_batch
from morph_gym.system import machine_description
from morph_gym.vector_env import MorphEntranceVectorEnv
from morph_gym.files import atomic_path, verify_digest, write_digest, write_json, write_text
from morph_gym_baselines.critics import POLICIES, policy_class
from morph_gym_baselines.sb3_env import MorphSB3VecEnv, TierMixVecEnv, registered_kwargs

__all__ = ["MorphSB3VecEnv", "CurriculumCallback", "ValidationCallback", "PhaseTimes",
           "StudentFeatures", "StudentRegularizer", "student_policy_kwargs", "load_student_weights",
           "validation_env_kwargs", "train", "load", "ALGOS", "make_train_env", "load_start_states",
           "curriculum_difficulty", "validate", "check_obs_batch"]

ALGOS = {"ppo": PPO, "sac": SAC, "td3": TD3}


def curriculum_difficulty(start: float, end: float, fraction: float, total: int,
                          steps: int) -> float:
    """The curriculum's ``randomization.difficulty`` after ``steps`` of ``total`` env-steps:
    linear from ``start`` to ``end`` over the first ``fraction`` of the run, then ``end``."""
    f = min(1.0, steps / max(1.0, fraction * total))
    return start + (end - start) * f


def validate(venv: MorphEntranceVectorEnv | list[MorphEntranceVectorEnv], policy: Any,
             seeds: list[int]) -> dict[str, Any]:
    """``policy`` (deterministic) on the validation episodes ``seeds`` flown together in
    ``venv`` (:func:`morph_gym.rollout.rollout_batch`; a list of venvs: the same seeds in each,
    all episodes pooled): the evaluation's summary plus ``success``, the success rate over all
    episodes (passable and impassable)."""
    venvs = venv if isinstance(venv, list) else [venv]
    s = summarize([ep for v in venvs for ep in rollout_batch(v, policy, seeds)])
    s["success"] = (s["success_rate_passable"] * s["passable_episodes"]
                    + s["success_rate_impassable"] * s["impassable_episodes"]) / s["episodes"]
    return s


def validation_rank(summary: dict[str, Any]) -> tuple[float, float]:
    """How a :func:`validate` summary ranks when a run keeps its best model: the success over
    all episodes, a tie broken by fewer collisions (a policy that stops before every wall ties
    on success whatever it hits)."""
    return (float(summary["success"]), -float(summary["collision_rate"]))


def check_obs_batch(obs: Any, dim: int = OBS_DIM) -> np.ndarray:
    """``obs`` as float32 of shape ``(dim,)`` or ``(n, dim)`` (``OBS_DIM``, or ``OBS_WALL_DIM``
    for a policy of the wall tiers); ``ValueError`` on another shape or a non-finite value (a
    trained policy's input check)."""
    obs = real_array(obs, "obs", np.float32)
    if obs.ndim not in (1, 2) or obs.shape[-1] != dim:
        raise ValueError(f"obs: expected shape ({dim},) or (n, {dim}), got {obs.shape}")
    if not np.isfinite(obs).all():
        raise ValueError("obs: contains NaN or inf")
    return obs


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
        return curriculum_difficulty(self.start, self.end, self.fraction, self.total,
                                     self.num_timesteps)

    def _on_step(self) -> bool:
        d = round(self._difficulty(), 3)
        if d != self._last:
            self.training_env.env_method("set_difficulty", d)
            self._last = d
            self.logger.record("curriculum/difficulty", d)
        return True


class ValidationCallback(BaseCallback):
    """Every ``freq`` env-steps (and at the start and the end of training): the deterministic
    policy on the validation episodes ``seed .. seed + episodes - 1``, flown together in the
    native vector env (:func:`morph_gym.rollout.rollout_batch`, the evaluation's outcome
    definitions). Logs ``eval/success_passable``, ``eval/safe_stop``, ``eval/collision``,
    ``eval/success`` (all episodes) and ``eval/wall_s`` into ``progress.csv``, and saves the model
    with its ``VecNormalize`` statistics to ``best_dir`` whenever it ranks above every earlier
    evaluation (:func:`validation_rank`: ``eval/success``, then fewer collisions): the published
    checkpoint is chosen on these seeds only."""

    def __init__(self, freq: int, episodes: int, seed: int, env_kwargs: dict[str, Any],
                 best_dir: Path, tiers: list[str] | None = None):
        super().__init__()

        self.freq, self.seeds = int(freq), list(range(int(seed), int(seed) + int(episodes)))
        # one validation env per tier (``tiers``: each tier's registered config under
        # ``env_kwargs``), the episodes of all of them pooled into one summary
        specs = [registered_kwargs(t, env_kwargs) for t in tiers] if tiers else [env_kwargs]
        self.venvs = [MorphEntranceVectorEnv(len(self.seeds), autoreset_mode=AutoresetMode.SAME_STEP,
                                             **kw) for kw in specs]
        self.best_dir = Path(best_dir)
        self.best = (-math.inf, -math.inf)
        self._next = 0
        self._t0 = time.time()
        self.seconds = 0.0                # wall-clock spent validating so far

    def _on_training_start(self) -> None:
        self._t0 = time.time()
        self._next = self.num_timesteps

    def _evaluate(self) -> None:
        started = time.perf_counter()
        self._validate()
        self.seconds += time.perf_counter() - started

    def _validate(self) -> None:
        policy = as_policy(self.model, self.model.get_vec_normalize_env())
        s = validate(self.venvs, policy, self.seeds)
        success = s.pop("success")
        for key, value in (("success_passable", s["success_rate_passable"]),
                           ("safe_stop", s["success_rate_impassable"]),
                           ("collision", s["collision_rate"]), ("success", success),
                           ("clearance_min", s["clearance_min"]),
                           ("clearance_mean", s["clearance_mean"]),
                           ("wall_s", time.time() - self._t0)):
            self.logger.record(f"eval/{key}", float(value))
        self.logger.record("eval/timesteps", self.num_timesteps)
        rank = validation_rank({**s, "success": success})
        if rank > self.best:
            self.best = rank
            save_model(self.model, self.best_dir)
            write_json(self.best_dir / "validation.json",
                       {"timesteps": self.num_timesteps, "seeds": [self.seeds[0], self.seeds[-1]],
                        **{k: v for k, v in s.items() if not k.startswith("compute")}}, indent=2)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._evaluate()
            self._next = self.num_timesteps + self.freq
        return True

    def _on_training_end(self) -> None:
        self._evaluate()
        self.logger.dump(self.num_timesteps)
        for v in self.venvs:
            v.close()


class PhaseTimes(BaseCallback):
    """Where a run's wall-clock goes: collecting rollouts (SB3's ``collect_rollouts``), the rest
    between them (the updates) and validating (flown inside a rollout or at the end, counted
    apart from both). Logs the running totals as ``time/collect_s``, ``time/update_s`` and
    ``time/validation_s``; :attr:`seconds` holds them."""

    def __init__(self, validation: ValidationCallback | None = None):
        super().__init__()
        self.validation = validation
        self.seconds = {"collect": 0.0, "update": 0.0, "validation": 0.0}
        self._mark = time.perf_counter()

    def _lap(self, phase: str) -> None:
        """The time since the last mark to ``phase``, less the validation flown in it."""
        now = time.perf_counter()
        val = self.validation.seconds if self.validation is not None else 0.0
        self.seconds[phase] += now - self._mark - (val - self.seconds["validation"])
        self.seconds["validation"] = val
        self._mark = now

    def _on_training_start(self) -> None:
        self._mark = time.perf_counter()

    def _on_rollout_start(self) -> None:
        self._lap("update")

    def _on_rollout_end(self) -> None:
        self._lap("collect")
        for key, value in self.seconds.items():
            self.logger.record(f"time/{key}_s", value)

    def _on_training_end(self) -> None:
        self._lap("update")

    def _on_step(self) -> bool:
        return True


class StudentFeatures(BaseFeaturesExtractor):
    """A BC/DAgger student's input standardisation as a fixed (untrained) layer: ``clip(obs *
    scale - shift, -clip, clip)``, so a PPO actor can start as the student's network exactly."""

    def __init__(self, observation_space: gym.spaces.Box, scale: list[float],
                 shift: list[float], clip: float | None = None):
        super().__init__(observation_space, features_dim=int(np.prod(observation_space.shape)))
        self.register_buffer("scale", torch.tensor(scale, dtype=torch.float32))
        self.register_buffer("shift", torch.tensor(shift, dtype=torch.float32))
        self.clip = None if clip is None else float(clip)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        h = obs * self.scale - self.shift
        return h if self.clip is None else torch.clamp(h, -self.clip, self.clip)


def student_policy_kwargs(student: str | Path, log_std_init: float,
                          critic: list[int] | None = None) -> tuple[dict[str, Any], Any]:
    """PPO ``policy_kwargs`` whose actor has the shape of the student checkpoint ``student``
    (a ``morph-gym train dagger`` output), and that student's loaded policy; the weights are
    copied in by :func:`load_student_weights` once the model exists."""
    from morph_gym_baselines.imitation import _ACTIVATIONS, load as load_student

    pol = load_student("dagger", student)
    if pol.members:
        raise ValueError(f"init.student: {student} is an ensemble; PPO starts from one network")
    if pol.history is not None:
        raise ValueError(f"init.student: {student} has a memory of past observations "
                         f"(network.history); the PPO actor reads one observation")
    hidden = [int(w.shape[-1]) for w in pol._w[:-1]]
    kwargs = {"net_arch": {"pi": hidden, "vf": list(critic or hidden)},
              "activation_fn": _ACTIVATIONS[pol.model.activation],
              "log_std_init": float(log_std_init), "ortho_init": False,
              "features_extractor_class": StudentFeatures,
              "features_extractor_kwargs": {"scale": pol._scale.tolist(),
                                            "shift": pol._shift.tolist(),
                                            "clip": pol._clip}}
    return kwargs, pol


def load_student_weights(model: PPO, student: Any) -> None:
    """Copy the student's layers (input standardisation in the features extractor, action
    de-standardisation folded into the last layer) into ``model``'s actor; then the PPO mean
    action equals the student's action before clipping (checked on random observations)."""
    pi = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    layers = pi + [model.policy.action_net]
    if len(layers) != len(student._w):
        raise ValueError("init.student: layer count differs from the PPO actor")
    with torch.no_grad():
        for lin, w, b in zip(layers, student._w, student._b):
            lin.weight.copy_(torch.from_numpy(np.ascontiguousarray(w[0].T)))
            lin.bias.copy_(torch.from_numpy(np.ascontiguousarray(b[0, 0])))
    obs = np.random.default_rng(0).uniform(-1, 1, (64, OBS_DIM)).astype(np.float32)
    with torch.no_grad():
        mean = model.policy.get_distribution(torch.from_numpy(obs)).distribution.mean.numpy()
    ref, _ = student.predict(obs)
    if not np.allclose(np.clip(mean, -1, 1), ref, atol=1e-4):
        raise RuntimeError("init.student: the PPO actor does not reproduce the student")


class StudentRegularizer(BaseCallback):
    """RL from a student: for the first ``critic_warmup`` env-steps only the critic (and not
    the actor or its log-std) learns, so the first policy updates see a fitted value function;
    until ``bc_until`` (a share of the run) each update is followed by ``bc_steps`` gradient steps
    on ``bc_coef * |mean action - student action|^2`` over the update's observations, the weight
    falling linearly to zero (a behaviour-cloning term toward the student at first)."""

    def __init__(self, critic_warmup: int, bc_coef: float, bc_until: float, bc_steps: int = 4,
                 batch_size: int = 8192, lr: float = 1e-4):
        super().__init__()
        self.critic_warmup, self.bc_coef, self.bc_until = int(critic_warmup), float(bc_coef), \
            float(bc_until)
        self.bc_steps, self.batch_size, self.lr = int(bc_steps), int(batch_size), float(lr)
        self._teacher: Any = None
        self._frozen = False

    def _actor_params(self) -> list[torch.nn.Parameter]:
        p = self.model.policy
        own = [] if p.share_features_extractor else [*p.pi_features_extractor.parameters()]
        return [*own, *p.mlp_extractor.policy_net.parameters(), *p.action_net.parameters(),
                p.log_std]

    def _on_training_start(self) -> None:
        import copy

        self._teacher = copy.deepcopy(self.model.policy).eval()
        for q in self._teacher.parameters():
            q.requires_grad_(False)
        self._opt = torch.optim.Adam(self._actor_params()[:-1], lr=self.lr)
        self._set_frozen(self.critic_warmup > 0)

    def _set_frozen(self, frozen: bool) -> None:
        for q in self._actor_params():
            q.requires_grad_(not frozen)
        self._frozen = frozen

    def _on_rollout_end(self) -> None:
        if self._frozen and self.num_timesteps >= self.critic_warmup:
            self._set_frozen(False)
        self.logger.record("student/actor_frozen", float(self._frozen))
        total = self.model._total_timesteps
        weight = self.bc_coef * max(0.0, 1.0 - self.num_timesteps / max(1.0, self.bc_until * total))
        self.logger.record("student/bc_coef", weight)
        if weight <= 0.0 or self._frozen:
            return
        buf = self.model.rollout_buffer.observations
        # (a Dict buffer keeps one array per key, each (n_steps, n_envs, ...))
        obs = ({k: v.reshape(-1, *v.shape[2:]) for k, v in buf.items()}
               if isinstance(buf, dict) else buf.reshape(-1, buf.shape[-1]))
        n = len(next(iter(obs.values()))) if isinstance(obs, dict) else len(obs)
        rng = np.random.default_rng(self.num_timesteps)
        for _ in range(self.bc_steps):
            idx = rng.integers(n, size=min(self.batch_size, n))
            x = ({k: torch.as_tensor(v[idx], dtype=torch.float32) for k, v in obs.items()}
                 if isinstance(obs, dict) else torch.as_tensor(obs[idx], dtype=torch.float32))
            with torch.no_grad():
                target = self._teacher.get_distribution(x).distribution.mean
            mean = self.model.policy.get_distribution(x).distribution.mean
            loss = weight * ((mean - target) ** 2).mean()
            self._opt.zero_grad()
            loss.backward()
            self._opt.step()
        self.logger.record("student/bc_loss", float(loss.detach()))

    def _on_step(self) -> bool:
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
                   start_states: dict[str, Any] | None = None,
                   tiers: list[str] | None = None) -> VecEnv:
    """The training VecEnv: native batched env, ``VecMonitor``, optional ``VecNormalize``;
    ``start_states: {dataset, root, probability}`` starts that share of the training episodes
    from the expert states of a Minari dataset (expert-state resets; see
    :func:`load_start_states`); ``tiers``: every one of those tiers at once
    (:class:`~morph_gym_baselines.sb3_env.TierMixVecEnv`, the envs split evenly)."""
    if tiers:
        if start_states:
            raise ValueError("start_states: not available with a tier mix (tiers)")
        venv: VecEnv = VecMonitor(TierMixVecEnv(list(tiers), n_envs, seed, **env_kwargs))
        return VecNormalize(venv, **normalize) if normalize else venv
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


def validation_env_kwargs(env_kwargs: dict[str, Any], eval_cfg: dict[str, Any]
                          ) -> dict[str, Any]:
    """The validation env's kwargs: ``eval.env`` (the task measured; default: the training
    env's kwargs) at ``eval.difficulty`` (default 1, the full randomisation)."""
    unknown = sorted(set(eval_cfg) - {"freq", "episodes", "seed", "difficulty", "env"})
    if unknown:
        raise ValueError(f"eval.{unknown[0]}: unknown key (expected freq, episodes, seed, "
                         "difficulty, env)")
    kwargs = dict(env_kwargs if eval_cfg.get("env") is None else eval_cfg["env"])
    overrides = {**(kwargs.get("overrides") or {})}
    overrides["randomization"] = {**(overrides.get("randomization") or {}),
                                  "difficulty": float(eval_cfg.get("difficulty", 1.0))}
    kwargs["overrides"] = overrides
    return kwargs


def train(algo: str, config: dict[str, Any], out_dir: Path, seed: int,
          progress: bool = True) -> Path:
    """Train ``algo`` from ``config``; returns the saved model path (``out_dir/model.zip``)."""
    if algo not in ALGOS:
        raise ValueError(f"algo: expected one of {sorted(ALGOS)}, got {algo!r}")
    cfg = dict(config)
    known = {"algo", "n_envs", "total_timesteps", "policy", "policy_kwargs", "hyperparams",
             "normalize", "curriculum", "eval", "env", "action_noise", "torch_threads",
             "start_states", "init", "tiers", "prior_data"}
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
    init = dict(cfg.get("init") or {})
    tiers = cfg.get("tiers")
    # a sensor student (depth, ToF, blind) as init.student: the asymmetric PPO
    # (morph_gym_baselines.asymmetric), its actor on the student's inputs, its critic privileged
    sensor = None
    if init.get("student") is not None and algo == "ppo":
        from morph_gym_baselines import asymmetric

        sensor = asymmetric.sensor_student(init["student"])
    if cfg.get("start_states") and sensor is not None:
        raise ValueError("start_states: not available with a sensor student")
    if sensor is not None:
        venv = asymmetric.make_train_env(n_envs, seed, env_kwargs, tiers, normalize, sensor)
    else:
        venv = make_train_env(n_envs, seed, env_kwargs, normalize, cfg.get("start_states"),
                              tiers)
    eval_cfg = dict(cfg.get("eval") or {})
    eval_kwargs = validation_env_kwargs(env_kwargs, eval_cfg)
    if sensor is not None:             # validation flies the actor in the student's sensor mode
        eval_kwargs["overrides"]["observation"] = {
            **(eval_kwargs["overrides"].get("observation") or {}), "mode": sensor.key or "tof"}

    hyper = dict(cfg.get("hyperparams") or {})
    prior = cfg.get("prior_data")
    if prior:
        bad = sorted(set(prior) - {"datasets", "root", "ratio"})
        if bad or not prior.get("datasets"):
            raise ValueError(f"prior_data.{bad[0] if bad else 'datasets'}: unknown or missing "
                             "(expected datasets, root, ratio)")
        if algo not in ("sac", "td3"):
            raise ValueError("prior_data: an off-policy replay (sac, td3) only")
        from morph_gym_baselines.prior_replay import PriorReplayBuffer

        hyper["replay_buffer_class"] = PriorReplayBuffer
        hyper["replay_buffer_kwargs"] = {
            "datasets": [str(d) for d in prior["datasets"]], "root": prior.get("root"),
            "ratio": float(prior.get("ratio", 0.5)), "seed": int(seed)}
    noise = cfg.get("action_noise")
    if noise:
        hyper["action_noise"] = NormalActionNoise(np.zeros(7), float(noise) * np.ones(7))
    policy_kwargs, student = cfg.get("policy_kwargs"), None
    if init:
        known_init = {"student", "log_std_init", "critic", "critic_warmup", "bc_coef", "bc_until",
                      "bc_steps"}
        bad = sorted(set(init) - known_init) or (["student"] if "student" not in init else [])
        if bad:
            raise ValueError(f"init.{bad[0]}: unknown or missing key (expected "
                             f"{sorted(known_init)}, student required)")
        if algo != "ppo":
            raise ValueError("init: starting from a student is implemented for ppo only")
        if normalize and normalize.get("norm_obs", True) and sensor is None:
            raise ValueError("normalize.norm_obs: must be false with init.student (the actor "
                             "keeps the student's fixed input standardisation)")
        if policy_kwargs:
            raise ValueError("policy_kwargs: the network comes from init.student; remove it")
        if sensor is not None:
            policy_kwargs, student = asymmetric.policy_kwargs(
                sensor, float(init.get("log_std_init", -1.5)), init.get("critic")), sensor
        else:
            policy_kwargs, student = student_policy_kwargs(
                init["student"], float(init.get("log_std_init", -1.5)), init.get("critic"))
    policy = (asymmetric.AsymmetricPolicy if sensor is not None
              else policy_class(cfg.get("policy", "MlpPolicy"), algo))
    model = ALGOS[algo](policy, venv, seed=seed, verbose=0, policy_kwargs=policy_kwargs,
                        device="cpu", **hyper)
    if sensor is not None:
        asymmetric.load_student_weights(model, sensor)
    elif student is not None:
        load_student_weights(model, student)
    # progress.csv, and SB3's TensorBoard events beside it (`tensorboard --logdir runs/`): SB3's
    # own scalars and the validation metrics (eval/...)
    model.set_logger(configure(str(out_dir), ["csv", "tensorboard"]))
    requested = total
    rollout = getattr(model, "n_steps", 1) * n_envs
    if rollout > 1:
        # an on-policy learner stops after a whole rollout: the run takes whole rollouts, so say
        # so up front (its progress bar then ends at its total)
        total = -(-total // rollout) * rollout

    # periodic snapshots (with normalisation statistics) so an interrupted run keeps a model
    callbacks: list[BaseCallback] = [CheckpointCallback(
        save_freq=max(1, requested // 10 // n_envs), save_path=str(out_dir / "snapshots"),
        name_prefix="model", save_vecnormalize=True)]
    if init:
        callbacks.append(StudentRegularizer(
            int(float(init.get("critic_warmup", 0))), float(init.get("bc_coef", 0.0)),
            float(init.get("bc_until", 0.0)), int(init.get("bc_steps", 4)),
            int(hyper.get("batch_size", 8192))))
    cur = cfg.get("curriculum")
    if cur:
        callbacks.append(CurriculumCallback(float(cur["start"]), float(cur["end"]),
                                            float(cur["fraction"]), requested))
    validation = (ValidationCallback(
        int(eval_cfg["freq"]), int(eval_cfg.get("episodes", 200)),
        int(eval_cfg.get("seed", 5_000)), eval_kwargs, out_dir / "best", tiers)
        if eval_cfg.get("freq", 0) else None)
    phases = PhaseTimes(validation)
    # (PhaseTimes after the validation: its last lap must see the final validation's seconds)
    callbacks += [c for c in (validation, phases) if c is not None]
    write_text(out_dir / "config.yaml", yaml.safe_dump({"algo": algo, "seed": seed, **cfg},
                                                       sort_keys=False))
    t0 = time.time()
    interrupted = False
    # SIGTERM (a scheduler's stop, `kill`) stops the run as Ctrl-C does; a background job started
    # from a script ignores SIGINT, so without this only SIGKILL's loss would be left to it
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt) if main else None
    try:
        model.learn(total_timesteps=total, callback=CallbackList(callbacks), progress_bar=progress)
    except KeyboardInterrupt:
        # a stopped run keeps what it learnt: the model as it stands and a run.json that says so
        # (best/ holds the best validated model so far), then the interrupt goes on
        interrupted = True
    finally:
        if main:
            signal.signal(signal.SIGTERM, previous)
    elapsed = time.time() - t0
    path = save_model(model, out_dir)
    write_json(out_dir / "run.json", {
        "algo": algo, "seed": seed, "total_timesteps": total,
        "total_timesteps_requested": requested, "n_envs": n_envs, "seconds": elapsed,
        "phase_seconds": dict(phases.seconds), "machine": machine_description(),
        **({"interrupted_at_timesteps": int(model.num_timesteps)} if interrupted else {})},
        indent=2)
    venv.close()
    if interrupted:
        raise KeyboardInterrupt(f"{algo} run stopped at {model.num_timesteps} env-steps; saved "
                                f"{path} and {out_dir / 'run.json'}")
    return path


def _terminate_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


class SB3Policy:
    """A trained SB3 model behind ``predict(obs, deterministic=True)``; observations go through
    the saved ``VecNormalize`` statistics (its own ``normalize_obs``) when the run had them."""

    def __init__(self, model, vec_normalize: VecNormalize | None = None):
        self.model = model
        self.vec_normalize = vec_normalize

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        """The action for one observation ``(OBS_DIM,)`` or a batch ``(n, OBS_DIM)``;
        ``ValueError`` on another shape or a non-finite value."""
        obs = check_obs_batch(obs, self.model.observation_space.shape[0])
        if self.vec_normalize is not None:
            obs = self.vec_normalize.normalize_obs(obs).astype(np.float32)
        action, _ = self.model.predict(obs, deterministic=deterministic)
        return np.asarray(action, dtype=np.float32), None

    def reset(self) -> None:
        pass


def as_policy(model: Any, vec_normalize: VecNormalize | None = None) -> Any:
    """A trained SB3 model as a policy on the env's own observations: :class:`SB3Policy`, or
    for an asymmetric PPO (Dict observations) its actor as a sensor student
    (:func:`morph_gym_baselines.asymmetric.actor_student`; the actor needs no normalisation)."""
    if isinstance(model.observation_space, gym.spaces.Dict):
        from morph_gym_baselines.asymmetric import actor_student

        return actor_student(model)
    return SB3Policy(model, vec_normalize)


def save_model(model: Any, folder: Path) -> Path:
    """``folder/model.zip`` and, when the model trains on normalised observations,
    ``folder/vecnormalize.pkl``, each written atomically with its content hash beside it
    (:func:`morph_gym.files.verify_digest` checks it on load); returns the model's path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "model.zip"
    with atomic_path(path) as tmp:
        model.save(tmp)
    write_digest(path)
    venv = model.get_vec_normalize_env()
    if venv is not None:
        with atomic_path(folder / "vecnormalize.pkl") as tmp:
            venv.save(str(tmp))
        write_digest(folder / "vecnormalize.pkl")
    return path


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
        verify_digest(model_path)
    except ValueError as e:
        raise ValueError(f"--model: {e}") from None
    try:
        import zipfile

        with zipfile.ZipFile(model_path) as zf:
            data = json.loads(zf.read("data"))
    except (zipfile.BadZipFile, KeyError, ValueError, OSError) as e:
        raise ValueError(f"--model: {model_path} is not a readable SB3 model ({e})") from None
    # SB3 stores the policy class's own methods ("<function SACPolicy.__init__ ...>"), whose
    # class names tell the algorithm family; a subclass shows only the methods it overrides
    methods = " ".join(str(v) for v in data.get("policy_class", {}).values())
    expected = {"ppo": ("ActorCriticPolicy", "AsymmetricPolicy"), "sac": ("SACPolicy",),
                "td3": ("TD3Policy",)}[algo]
    expected += tuple(c[algo].__name__ for c in POLICIES.values() if algo in c)
    defining = re.findall(r"<function (\w+)\.", methods)
    if not set(defining) & set(expected):
        found = defining[0] if defining else "?"
        raise ValueError(f"--model: {model_path} is not a {algo} model (its policy is {found})")
    with warnings.catch_warnings():
        # an n-step model stores SB3's NStepReplayBuffer as its buffer class, with its n-step
        # kwargs; loading passes that class back and SB3 warns that n_steps is ignored, though
        # the kwargs keep the n-step set-up (and a loaded policy never fills a buffer)
        warnings.filterwarnings("ignore", message=r"`n_steps=\d+` is ignored because a custom")
        model = ALGOS[algo].load(model_path, device="cpu")
    for name, p in model.policy.named_parameters():
        if not torch.isfinite(p).all():
            raise ValueError(f"--model: {model_path}: weight {name} holds NaN or inf")
    if isinstance(model.observation_space, gym.spaces.Dict):
        return as_policy(model)          # the asymmetric PPO's actor: no VecNormalize needed
    if (model.observation_space.shape not in ((OBS_DIM,), (OBS_WALL_DIM,))
            or model.action_space.shape != (ACTION_DIM,)):
        raise ValueError(f"--model: {model_path} was trained on observations "
                         f"{model.observation_space.shape} and actions "
                         f"{model.action_space.shape}, not ({OBS_DIM},) or ({OBS_WALL_DIM},) / "
                         f"({ACTION_DIM},)")
    norm = model_path.parent / "vecnormalize.pkl"
    if not norm.is_file():
        norm = model_path.with_suffix("") / "vecnormalize.pkl"
    vec_normalize = None
    if norm.is_file():
        import pickle

        try:
            verify_digest(norm)
            with open(norm, "rb") as fh:
                vec_normalize = pickle.load(fh)   # statistics only; no env is attached
        except Exception as e:               # unpickling can raise nearly anything
            raise ValueError(f"--model: {norm} is not readable ({type(e).__name__}: {e})"
                             ) from None
        if not isinstance(vec_normalize, VecNormalize):
            raise ValueError(f"--model: {norm} holds a {type(vec_normalize).__name__}, "
                             "not VecNormalize statistics")
        vec_normalize.training = False
    return SB3Policy(model, vec_normalize)
