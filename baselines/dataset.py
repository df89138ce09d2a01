"""Expert demonstrations as `Minari <https://minari.farama.org>`_ datasets.

``morph-gym dataset --policy nmpc --episodes N --seed S --dataset-id morph/NAME-v0`` rolls the
expert (the NMPC, or the scripted PD controller) out on randomised ``MorphEntrance-v0`` episodes,
episode ``k`` reset with seed ``S + k``, and writes the Minari dataset ``morph/NAME-v0`` under
``$MINARI_DATASETS_PATH`` (Minari's default: ``~/.minari/datasets``). ``minari.load_dataset``
opens it (after importing :mod:`morph_gym_baselines`, which registers the storage format:
:mod:`morph_gym_baselines.minari_storage`), ``recover_environment()`` rebuilds the env with the
kwargs it was made with. Training seeds must stay below 10 000: the benchmark holds out seeds
10 000..10 499.

Each episode (``EpisodeData``; ``T`` steps):

============================  ===========  =====================================================
field                         rows         meaning
============================  ===========  =====================================================
``observations``              ``T + 1``    the reset observation, then one after every step
``actions``                   ``T``        the action the env executed
``rewards``                   ``T``        the reward of each step
``terminations``              ``T``        ``terminated`` after each step
``truncations``               ``T``        ``truncated`` after each step (the time limit)
``infos[key]``                ``T + 1``    every key of :data:`morph_gym.layout.INFO`, as the env
                                           returns it (reset info first)
``infos["expert_action"]``    ``T + 1``    the expert's action at ``observations[t]``: the label
                                           a learner imitates; it differs from ``actions`` with
                                           DART noise or a ``behaviour`` policy; NaN on the final
                                           observation (nothing is decided there)
``infos["state"][array]``     ``T + 1``    with ``--snapshots``: the simulator's state at
                                           ``observations[t]`` (``Simulator.STATE_ARRAYS`` and
                                           ``steps``), the start states of RL's expert-state
                                           resets (:func:`morph_gym_baselines.rl.load_start_states`)
============================  ===========  =====================================================

Every episode's reset seed is in its Minari metadata (``dataset.storage.get_episode_metadata``,
see :func:`episode_seeds`); the recording's summary (expert, noise, seconds, transitions per
second, success and failure rates, expert call times and statistics) is
``dataset.storage.metadata["morph_gym"]`` (:func:`summary`). :func:`transitions` gives the
``(observation, label)`` rows a learner trains on, each row's episode index, and one seed per
episode; :func:`open_dataset` opens a dataset by id
(optionally under a given root folder) or by its local folder.

``python -m morph_gym_baselines.dataset convert OLD.npz --dataset-id morph/NAME-v0`` converts a
dataset of the earlier ``.npz`` format: it replays every episode (reset seed and executed actions),
checks that the env reproduces the recorded observations, rewards and ends exactly, and records the
env's full infos on the way.
"""

from __future__ import annotations

import argparse
import dataclasses
import contextlib
import json
import lzma
import math
import os
import shutil
import tempfile
import time
import warnings
import zipfile
from pathlib import Path
from typing import Any, Iterator, Sequence

import gymnasium as gym
import minari
import numpy as np
from minari.data_collector.episode_buffer import EpisodeBuffer
from minari.dataset.minari_dataset import MinariDataset, parse_dataset_id
from minari.storage.datasets_root_dir import get_dataset_path
from tqdm.auto import tqdm

import morph_gym
from morph_gym.core import command_to_action
from morph_gym.env import privileged_view
from morph_gym.evaluate import make_env
from morph_gym.files import finite_json, write_json
from morph_gym.layout import INFO, OBS
from morph_gym.rollout import rollout
from morph_gym_baselines.minari_storage import FORMAT as COMPACT_FORMAT

# Datasets, the committed ones included, use Minari's own HDF5 storage, gzip-compressed
# (compress_hdf5): they open with plain ``minari.load_dataset`` (extra ``minari[hdf5]``). The
# package's zip-lzma storage (COMPACT_FORMAT) is about 1.6x smaller but opens only where this
# package is imported.
FORMAT = "hdf5"

__all__ = ["LABELLER_OPTIONS", "EpisodeRecorder", "expert_view", "stack_observations",
           "record_episodes_ray", "ScriptedExpert", "make_expert",
           "record_episodes", "episode_buffer", "create_dataset",
           "generate_dataset", "dataset_exists", "open_dataset", "summary", "episode_seeds",
           "transitions", "outcomes", "episode_outcome", "convert", "reformat", "compress_hdf5",
           "main", "FORMAT", "COMPACT_FORMAT",
           "check_destination",
           "TRAINING_SEED_LIMIT"]

TRAINING_SEED_LIMIT = 10_000        # the benchmark's held-out seeds start here
_DATASETS_PATH = "MINARI_DATASETS_PATH"

_GOAL, _VEL, _ENT = OBS["goal_offset"], OBS["velocity"], OBS["entrance_offset"]
# the one-hot's and the opening's components, in the layout's documented order
_CYL, _RECT = OBS.start("entrance_type"), OBS.start("entrance_type") + 1        # (cylinder, rect)
_WIDTH, _HEIGHT = OBS.start("opening_size"), OBS.start("opening_size") + 1      # (along y, along z)
_THICK = OBS.start("wall_thickness")


class ScriptedExpert:
    """A cheap hand-written expert: a cascaded PD controller, for tests and as a fallback.

    It flies to the entrance centre's line in y/z, then along x to the goal; it folds to H when
    the next wall is within ``fold_distance``; before an impassable opening it targets the hold
    point 0.7 m in front of the wall. It acts from the observation alone and keeps no state, so
    it relabels any state (DAgger) at ~20 us per action. It is far weaker than the NMPC.
    """

    def __init__(self, env: Any = None, speed: float = 1.0, fold_distance: float = 0.9,
                 kp: float = 1.2, kv: float = 2.0, align_tolerance: float = 0.04):
        base = getattr(env, "unwrapped", env)
        cfg = getattr(base, "cfg", None)
        if cfg is None:
            from morph_gym.params import load_config
            cfg = load_config()
        self.cfg = cfg
        v = cfg.vehicle
        self.g = v.gravity
        self.hw, self.hh = v.half_width, 0.5 * v.body_height
        self.reach = v.half_length + v.arm_length     # X arms reach this far ahead of the centre
        self.speed, self.fold_distance = speed, fold_distance
        self.kp, self.kv, self.tol = kp, kv, align_tolerance
        self.hold = cfg.sim.hold_distance

    def reset(self) -> None:
        """Stateless; present for the policy protocol."""

    def _passable(self, o: np.ndarray) -> bool:
        if o[_CYL] > 0.5:                                   # cylinder: opening_size = 2 r
            return 0.5 * o[_WIDTH] > math.hypot(self.hw, self.hh)
        return 0.5 * o[_WIDTH] > self.hw and 0.5 * o[_HEIGHT] > self.hh

    def _one(self, o: np.ndarray) -> np.ndarray:
        goal, vel, ent = o[_GOAL].astype(float), o[_VEL].astype(float), o[_ENT].astype(float)
        has_ent = o[_CYL] + o[_RECT] > 0.5
        target = goal.copy()
        fold = False
        vmax_x = self.speed
        if has_ent:
            face = ent[0] - 0.5 * o[_THICK]                # distance to the wall's front face
            if self._passable(o):
                target[1:] = ent[1:]
                err = float(np.max(np.abs(ent[1:])))
                fold = face < self.fold_distance
                # do not approach the wall before being on the entrance's axis
                if face < self.reach + 0.6 and err > self.tol:
                    vmax_x = 0.1
            else:
                target = np.array([face - self.hold, ent[1], ent[2]])
        v_des = self.kp * target
        v_des[0] = np.clip(v_des[0], -self.speed, vmax_x)
        v_des[1:] = np.clip(v_des[1:], -0.8, 0.8)
        acc = self.kv * (v_des - vel)
        acc = np.clip(acc, -3.0, 3.0)
        az = acc[2] + self.g
        theta = math.atan2(acc[0], az)
        phi = -math.atan2(acc[1] * math.cos(theta), az)
        thrust = az / max(math.cos(phi) * math.cos(theta), 0.5)
        ths = np.full(4, math.pi / 2 if fold else math.pi / 4)
        cmd = np.array([thrust, phi, theta, *ths])
        return command_to_action(cmd, self.cfg).astype(np.float32)

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The action for one observation (27,) or a batch (n, 27); SB3 signature."""
        o = np.asarray(obs, dtype=np.float32)
        if o.ndim == 2:
            return np.stack([self._one(x) for x in o]), None
        return self._one(o), None


# The expert as a labeller: a cold start (from hover, or from a state another pilot flew) iterates
# to convergence instead of stopping at the closed-loop expert's time bound (u0_tol, iter_budget),
# so labels are the converged plan's first action (and the committed datasets are reproduced).
LABELLER_OPTIONS: dict[str, Any] = {"solver_options": {"rti": {"u0_tol": 0.0,
                                                               "iter_budget": 1000}}}


def make_expert(name: str, env: gym.Env, **options: Any) -> Any:
    """The expert by name: ``"nmpc"`` (``morph_gym.nmpc.NMPCPolicy(env, **options)`` over
    :data:`LABELLER_OPTIONS`, e.g. ``solver="ipopt"``) or ``"scripted"``
    (:class:`ScriptedExpert`)."""
    if name == "nmpc":
        from morph_gym.config import deep_merge
        from morph_gym.nmpc import NMPCPolicy

        opts = deep_merge(LABELLER_OPTIONS, options,
                          open_keys=frozenset({"", "solver_options", "solver_options.rti"}))
        return NMPCPolicy(env, verbose=False, **opts)
    if name == "scripted":
        return ScriptedExpert(env, **options)
    raise ValueError(f"expert: unknown expert {name!r} (expected 'nmpc' or 'scripted')")


# --- recording ---------------------------------------------------------------------------------
# what an expert acts on: the observation, or a sensor mode's "privileged" vector
expert_view = privileged_view


def stack_observations(obs: Sequence[Any]) -> np.ndarray | dict[str, np.ndarray]:
    """Observations as one float32 array, or (Dict observations) one array per key."""
    if obs and isinstance(obs[0], dict):
        return {k: np.asarray([o[k] for o in obs], np.float32) for k in obs[0]}
    return np.asarray(obs, np.float32)


def _final_row(rows: list[np.ndarray], width: int) -> np.ndarray:
    """``rows`` stacked, plus a NaN row for the final observation (no decision there)."""
    return np.concatenate([np.asarray(rows, np.float32).reshape(-1, width),
                           np.full((1, width), np.nan, np.float32)])


def episode_buffer(eid: int | None, seed: int, obs: list[np.ndarray], actions: list[np.ndarray],
                    rewards: list[float], terms: list[bool], truncs: list[bool],
                    infos: dict[str, list], labels: list[np.ndarray],
                    extra: dict[str, Any] | None = None) -> EpisodeBuffer:
    """One episode as Minari's ``EpisodeBuffer`` (the fields of the module docstring)."""
    info = {k: np.asarray(v) for k, v in infos.items()}
    info["expert_action"] = _final_row(labels, len(labels[0]) if labels else 7)
    info.update(extra or {})
    return EpisodeBuffer(id=eid, seed=int(seed), observations=stack_observations(obs),
                         actions=np.asarray(actions, np.float32).reshape(len(actions), -1),
                         rewards=np.asarray(rewards, np.float64).tolist(),
                         terminations=np.asarray(terms, bool).tolist(),
                         truncations=np.asarray(truncs, bool).tolist(), infos=info)


class EpisodeRecorder:
    """Collects one episode flown by :func:`morph_gym.rollout.rollout` (pass ``on_reset`` and
    ``on_step``) into the fields of an ``EpisodeBuffer``: observations, executed actions, rewards,
    ends and every info key of the layout."""

    def __init__(self) -> None:
        self.obs: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.terms: list[bool] = []
        self.truncs: list[bool] = []
        self.infos: dict[str, list] = {key: [] for key in INFO}

    def on_reset(self, obs: np.ndarray, info: dict[str, Any]) -> None:
        self.obs.append(obs)
        for key in INFO:
            self.infos[key].append(info[key])

    def on_step(self, step: Any) -> None:
        self.obs.append(step.next_obs)
        self.actions.append(step.action)
        self.rewards.append(step.reward)
        self.terms.append(step.terminated)
        self.truncs.append(step.truncated)
        for key in INFO:
            self.infos[key].append(step.info[key])

    def buffer(self, eid: int | None, seed: int, labels: list[np.ndarray],
               extra: dict[str, Any] | None = None) -> EpisodeBuffer:
        """The episode as an ``EpisodeBuffer`` with the expert's ``labels``."""
        return episode_buffer(eid, seed, self.obs, self.actions, self.rewards, self.terms,
                              self.truncs, self.infos, labels, extra)


class _Snapshots:
    """The simulator's state at every observation of an episode (``--snapshots``)."""

    def __init__(self) -> None:
        self.rows: list[dict[str, np.ndarray]] = []
        self.steps: list[int] = []

    def take(self, env: gym.Env) -> None:
        snap = env.unwrapped.snapshot()
        self.rows.append(snap["sim"])
        self.steps.append(int(snap["steps"]))

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.stack([r[k] for r in self.rows]) for k in self.rows[0]}
        out["steps"] = np.asarray(self.steps, np.int64)
        return out


class _LabelledPilot:
    """What flies while a dataset is recorded: the expert (or ``behaviour``), with DART noise on
    the executed action; the expert labels every visited state (timed on its own) and, with
    ``snapshots``, the simulator's state is taken before each step."""

    def __init__(self, env: gym.Env, expert: Any, behaviour: Any, noise: float,
                 rng: np.random.Generator, snapshots: bool):
        self.env, self.expert, self.behaviour = env, expert, behaviour
        self.noise, self.rng = noise, rng
        self.snap = _Snapshots() if snapshots else None
        self.labels: list[np.ndarray] = []
        self.ms: list[float] = []

    def reset(self) -> None:
        for policy in (self.expert, self.behaviour):
            if hasattr(policy, "reset"):
                policy.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        if self.snap is not None:
            self.snap.take(self.env)
        t0 = time.perf_counter()
        label, _ = self.expert.predict(expert_view(obs), deterministic=True)
        self.ms.append((time.perf_counter() - t0) * 1e3)
        label = np.asarray(label, dtype=np.float32).reshape(-1)
        self.labels.append(label)
        run = label
        if self.behaviour is not None:
            run = np.asarray(self.behaviour.predict(obs, deterministic=True)[0],
                             dtype=np.float32).reshape(-1)
        if self.noise > 0:
            run = np.clip(run + self.rng.normal(0.0, self.noise, run.shape), -1, 1
                          ).astype(np.float32)
        return run, None


def record_episodes(expert: Any, episodes: int, seed: int, env: gym.Env | None = None,
                    progress: bool = True, noise: float = 0.0, behaviour: Any = None,
                    snapshots: bool = False) -> tuple[list[EpisodeBuffer], dict[str, Any]]:
    """Roll ``expert`` out on ``episodes`` episodes seeded ``seed + k``.

    Returns Minari ``EpisodeBuffer`` s (fields in the module docstring) and the recording's
    summary (transitions per second counts expert compute and simulation together).
    ``noise > 0`` adds Gaussian noise of that standard deviation (action units, clipped to
    [-1, 1]) to the *executed* action, DART style (Laskey et al. 2017), so that the data covers the
    expert's recoveries from the small errors a learner makes; ``infos["expert_action"]`` stays the
    expert's clean label. ``behaviour`` (a policy with ``predict``) flies instead of the expert,
    which only labels the states it visits (one DAgger-style pass with a fixed learner); noise is
    added to the behaviour's action then. ``snapshots``: also record the simulator's complete state
    at every observation.
    """
    env = env if env is not None else gym.make("MorphEntrance-v0")
    buffers, raw = _record(expert, episodes, seed, env, progress, noise, behaviour, snapshots)
    env_id = env.spec.id if env.spec is not None else None
    return buffers, _recording_meta(raw, env_id, episodes, seed, noise, snapshots)


def _record(expert: Any, episodes: int, seed: int, env: gym.Env | None, progress: bool,
            noise: float, behaviour: Any, snapshots: bool
            ) -> tuple[list[EpisodeBuffer], dict[str, Any]]:
    """The episodes of :func:`record_episodes` and their raw outcomes and expert timings."""
    if isinstance(episodes, bool) or int(episodes) != episodes or episodes < 1:
        raise ValueError(f"episodes: must be an integer >= 1, got {episodes}")
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed: must be an integer >= 0, got {seed}")
    if not (math.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise: must be a finite number >= 0, got {noise}")
    env = env if env is not None else gym.make("MorphEntrance-v0")
    rng = np.random.default_rng(seed)
    buffers: list[EpisodeBuffer] = []
    successes, failures, steps, all_ms = [], [], 0, []
    t_start = time.perf_counter()
    bar = tqdm(range(int(episodes)), desc="dataset", unit="ep", disable=not progress)
    for k in bar:
        s = int(seed) + k
        pilot = _LabelledPilot(env, expert, behaviour, noise, rng, snapshots)
        rec = EpisodeRecorder()
        result = rollout(env, pilot, s, on_reset=rec.on_reset, on_step=rec.on_step)
        if pilot.snap is not None:
            pilot.snap.take(env)
        extra = {"state": pilot.snap.arrays()} if pilot.snap is not None else None
        buffers.append(rec.buffer(k, s, pilot.labels, extra))
        steps += result.steps
        all_ms += pilot.ms
        successes.append(result.success)
        failures.append(result.collision)
        elapsed = time.perf_counter() - t_start
        bar.set_postfix(tps=f"{steps / elapsed:.0f}", succ=f"{np.mean(successes):.2f}",
                        fail=f"{np.mean(failures):.2f}")
    raw = {"successes": successes, "failures": failures, "ms": all_ms, "steps": steps,
           "seconds": time.perf_counter() - t_start, "expert": type(expert).__name__,
           "behaviour": None if behaviour is None else type(behaviour).__name__,
           "expert_stats": _jsonable(expert.stats) if hasattr(expert, "stats") else None}
    return buffers, raw


def _recording_meta(raw: dict[str, Any], env_id: str | None, episodes: int, seed: int,
                    noise: float, snapshots: bool) -> dict[str, Any]:
    """The recording's summary from its raw per-episode outcomes, expert timings and names."""
    steps, elapsed = raw["steps"], raw["seconds"]
    meta = {"env_id": env_id, "expert": raw["expert"], "episodes": int(episodes),
            "seed": int(seed), "total_steps": steps, "seconds": elapsed,
            "transitions_per_second": steps / elapsed if elapsed > 0 else math.inf,
            "success_rate": float(np.mean(raw["successes"])),
            "failure_rate": float(np.mean(raw["failures"])),
            **_compute_stats(raw["ms"]), "noise": float(noise), "behaviour": raw["behaviour"],
            "snapshots": bool(snapshots)}
    if raw.get("expert_stats") is not None:
        meta["expert_stats"] = raw["expert_stats"]
    return meta


def _behaviour(spec: str | None, env: gym.Env) -> Any:
    """The policy ``KIND:PATH`` names (``--behaviour``), or None."""
    if not spec:
        return None
    from morph_gym.evaluate import make_policy

    kind, sep, path = spec.partition(":")
    if not sep or not path:
        raise ValueError(f"--behaviour: expected KIND:PATH, got {spec!r}")
    return make_policy(kind, env, path)


def record_episodes_ray(policy: str, episodes: int, seed: int, env_id: str = "MorphEntrance-v0",
                        behaviour: str | None = None, snapshots: bool = False,
                        tasks: int | None = None, progress: bool = True
                        ) -> tuple[list[EpisodeBuffer], dict[str, Any]]:
    """:func:`record_episodes` with the seed range split over Ray tasks (``RAY_ADDRESS``, else a
    local instance): the same episodes, in seed order, as one process records."""
    from morph_gym.distributed import map_ray, ray_session, split_range

    ray = ray_session()
    tasks = tasks or max(1, int(ray.cluster_resources().get("CPU", 1)))
    t0 = time.perf_counter()
    chunks = split_range(seed, episodes, tasks)
    parts = map_ray(_record_chunk, [(policy, env_id, behaviour, snapshots, s, n)
                                    for s, n in chunks], progress=progress, desc="dataset")
    buffers: list[EpisodeBuffer] = []
    raw: dict[str, Any] = {"successes": [], "failures": [], "ms": [], "steps": 0,
                           "expert": parts[0][1]["expert"], "behaviour": parts[0][1]["behaviour"],
                           "expert_stats": [r["expert_stats"] for _, r in parts
                                            if r["expert_stats"] is not None] or None}
    for bufs, r in parts:
        for b in bufs:                       # ids are the episode's index in the whole run
            buffers.append(dataclasses.replace(b, id=len(buffers)))
        for k in ("successes", "failures", "ms"):
            raw[k] += r[k]
        raw["steps"] += r["steps"]
    raw["seconds"] = time.perf_counter() - t0
    meta = _recording_meta(raw, env_id, episodes, seed, 0.0, snapshots)
    meta["ray_tasks"] = len(chunks)
    return buffers, meta


def _record_chunk(policy: str, env_id: str, behaviour: str | None, snapshots: bool, seed: int,
                  episodes: int) -> tuple[list[EpisodeBuffer], dict[str, Any]]:
    """One Ray task of ``morph-gym dataset --ray``: build the env, the expert and the behaviour
    from their names in this worker and record ``episodes`` episodes from ``seed`` (no DART
    noise: it is one stream over a whole run)."""
    from morph_gym.system import pin_torch_threads

    pin_torch_threads(1)
    env = gym.make(env_id)
    return _record(make_expert(policy, env), episodes, seed, env, False, 0.0,
                   _behaviour(behaviour, env), snapshots)


def _compute_stats(ms: Sequence[float]) -> dict[str, float]:
    """Wall time of the expert calls (ms): mean, median, 95th percentile, maximum."""
    ms = np.asarray(ms, np.float64)
    return {"expert_compute_ms_mean": float(ms.mean()),
            "expert_compute_ms_p50": float(np.percentile(ms, 50)),
            "expert_compute_ms_p95": float(np.percentile(ms, 95)),
            "expert_compute_ms_max": float(ms.max())}


def _jsonable(x: Any) -> Any:
    """``x`` as plain JSON values (numpy scalars as numbers, NaN and inf as None: Minari writes
    the metadata with Python's json, which would write them as bare tokens)."""
    return finite_json(json.loads(json.dumps(
        x, default=lambda o: o.item() if hasattr(o, "item") else str(o))))


@contextlib.contextmanager
def _datasets_root(root: str | Path | None) -> Iterator[None]:
    """Minari resolves dataset ids under ``$MINARI_DATASETS_PATH``: point it at ``root`` for the
    duration (``None``: leave it)."""
    if root is None:
        yield
        return
    old = os.environ.get(_DATASETS_PATH)
    os.environ[_DATASETS_PATH] = str(Path(root).resolve())
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(_DATASETS_PATH, None)
        else:
            os.environ[_DATASETS_PATH] = old


def _check_id(dataset_id: str) -> str:
    try:
        parse_dataset_id(dataset_id)
    except (ValueError, TypeError):
        raise ValueError(f"dataset-id: {dataset_id!r} is not a Minari id "
                         "(namespace/name-vN, e.g. morph/nmpc-expert-v0)") from None
    return dataset_id


def _id_arg(value: str) -> str:
    try:
        return _check_id(value)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _exists(dataset_id: str, root: str | Path | None = None) -> Path | None:
    """Where ``dataset_id`` already is (under ``root`` or ``$MINARI_DATASETS_PATH``), or None."""
    with _datasets_root(root):
        where = get_dataset_path(dataset_id)
    return where if where.exists() else None


def dataset_exists(dataset_id: str, root: str | Path | None = None) -> bool:
    """Whether the Minari dataset ``dataset_id`` exists under ``root`` (default
    ``$MINARI_DATASETS_PATH``)."""
    return _exists(_check_id(dataset_id), root) is not None


def _check_format(data_format: str) -> None:
    """``ValueError`` unless ``data_format`` is a Minari storage format that loads here."""
    from minari.dataset._storages import _registry, get_storage_keys

    if data_format not in get_storage_keys():
        raise ValueError(f"data-format: {data_format!r} is not a Minari storage format "
                         f"(expected one of {get_storage_keys()})")
    try:
        _registry[data_format]()
    except ImportError as e:
        raise ValueError(f"data-format: {data_format} needs a package that is not installed "
                         f"({e})") from None


def check_destination(dataset_id: str, root: str | Path | None = None,
                      data_format: str = FORMAT) -> Path:
    """Where ``dataset_id`` will be written, checked before anything is recorded: a Minari id
    not taken yet, a storage format Minari knows and can load here, a folder that can be written.
    ``ValueError`` naming the option otherwise."""
    _check_id(dataset_id)
    try:
        where = _exists(dataset_id, root)      # Minari creates its root folder on the way
    except OSError as e:
        raise ValueError(f"dataset root: cannot create {e.filename} ({e.strerror})") from None
    if where is not None:
        raise ValueError(f"dataset-id: {dataset_id} already exists at {where}; choose another "
                         "name or version")
    _check_format(data_format)
    with _datasets_root(root):
        target = get_dataset_path(dataset_id)
    base = target.parent.parent            # the datasets root (namespace folders below it)
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"dataset root: cannot create {base} ({e.strerror})") from None
    if not os.access(base, os.W_OK):
        raise ValueError(f"dataset root: {base} is not writable (set {_DATASETS_PATH} or pass "
                         "a root)")
    return target


def _buffer_bytes(buffers: Sequence[EpisodeBuffer]) -> int:
    """The arrays' bytes of ``buffers`` (what the storage writes, before compression)."""
    def size(x: Any) -> int:
        if isinstance(x, dict):
            return sum(size(v) for v in x.values())
        return int(np.asarray(x).nbytes) if x is not None else 0
    return sum(size(b.observations) + size(b.actions) + size(b.rewards) + size(b.infos)
               for b in buffers)


def _algorithm(meta: dict[str, Any]) -> str:
    who = meta.get("expert", "expert")
    if meta.get("behaviour"):
        who = f"{meta['behaviour']} flies, {who} labels"
    if meta.get("noise"):
        who += f", DART noise {meta['noise']:g}"
    return who


def create_dataset(dataset_id: str, buffers: Sequence[EpisodeBuffer], env: gym.Env,
                   meta: dict[str, Any], root: str | Path | None = None,
                   data_format: str = FORMAT, description: str | None = None) -> MinariDataset:
    """Write ``buffers`` as the Minari dataset ``dataset_id`` (under ``root``, default
    ``$MINARI_DATASETS_PATH``); ``meta`` becomes ``metadata["morph_gym"]``.

    ``env`` must come from ``gym.make`` (its spec, kwargs included, is what
    ``recover_environment()`` rebuilds).
    """
    _check_id(dataset_id)
    spec = getattr(env, "spec", None)
    if spec is None:
        raise ValueError("env: make it with gym.make (the dataset records its spec so that "
                         "recover_environment() can rebuild it)")
    try:
        spec.to_json()
    except TypeError as e:
        raise ValueError(f"env: its gym.make kwargs are not JSON-serialisable ({e}); pass a "
                         "scenario or config by name, path or plain mapping") from None
    if not buffers:
        raise ValueError("buffers: a dataset needs at least one episode")
    target = check_destination(dataset_id, root, data_format)
    base = target.parent.parent
    need = 2 * _buffer_bytes(buffers) + (16 << 20)
    free = shutil.disk_usage(base).free
    if free < need:
        raise OSError(f"{base}: {free / 2**20:.0f} MiB free, the dataset needs about "
                      f"{need / 2**20:.0f} MiB; nothing was written")
    # written complete under a temporary root beside the real one, then moved into place: an
    # interrupted or failed write never leaves a dataset under the id
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=base))
    try:
        with _datasets_root(staging), warnings.catch_warnings():
            # the author/contact/permalink fields Minari asks for are optional here
            warnings.filterwarnings("ignore", message=r"`(author|author_email|code_permalink|"
                                    r"eval_env)` is set to None")
            ds = minari.create_dataset_from_buffers(
                dataset_id, list(buffers), env=env, algorithm_name=_algorithm(meta),
                description=description or _describe(meta, buffers), data_format=data_format,
                requirements=[f"morph-gym=={morph_gym.__version__}"], jpeg_encoding=False)
            ds.storage.update_metadata({"morph_gym": _jsonable(meta)})
            written = get_dataset_path(dataset_id)
        if data_format == "hdf5":
            compress_hdf5(written / "data")
        namespace = target.parent
        if namespace.exists():
            os.replace(written, target)
        else:                              # a new namespace: its metadata file comes along
            os.replace(written.parent, namespace)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    with _datasets_root(root):
        return minari.load_dataset(dataset_id)


def compress_hdf5(data_path: str | Path, level: int = 9) -> None:
    """Rewrite the HDF5 files of a Minari dataset's ``data`` folder with every array
    gzip-compressed as one chunk (byte shuffle on; HDF5's standard filters, which every h5py
    reads, so the dataset still opens with ``minari.load_dataset`` alone) and the HDF5 1.10
    object format (small headers: a dataset holds one array per episode and info key). Groups,
    attributes and values are kept exactly; each file is replaced atomically."""
    import h5py

    def copy(src: "h5py.Group", dst: "h5py.Group") -> None:
        dst.attrs.update(dict(src.attrs))
        for name, item in src.items():
            if isinstance(item, h5py.Group):
                copy(item, dst.create_group(name, track_order=True))
                continue
            data = item[()]
            if item.shape == () or item.size == 0 or item.dtype.kind in "OSU":
                dst.create_dataset(name, data=data, dtype=item.dtype)
            else:
                dst.create_dataset(name, data=data, dtype=item.dtype, chunks=item.shape,
                                   compression="gzip", compression_opts=int(level), shuffle=True)
            dst[name].attrs.update(dict(item.attrs))

    for path in sorted(Path(data_path).glob("*.hdf5")):
        tmp = path.with_name(f".{path.name}.tmp")
        with h5py.File(path, "r") as src, h5py.File(tmp, "w", libver=("v110", "latest"),
                                                      track_order=True) as dst:
            copy(src, dst)
        os.replace(tmp, path)


def _same(a: Any, b: Any) -> bool:
    """Equal arrays (NaN equal to NaN), or equal nested dicts of them."""
    if isinstance(a, dict) or isinstance(b, dict):
        return (isinstance(a, dict) and isinstance(b, dict) and a.keys() == b.keys()
                and all(_same(a[k], b[k]) for k in a))
    x, y = np.asarray(a), np.asarray(b)
    if x.shape != y.shape or x.dtype != y.dtype:
        return False
    return bool(np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"))


def reformat(dataset_id: str, root: str | Path | None = None, data_format: str = FORMAT,
             progress: bool = True) -> MinariDataset:
    """Rewrite the Minari dataset ``dataset_id`` in the storage ``data_format`` (default Minari's
    own HDF5, compressed by :func:`compress_hdf5`): the same episodes (seeds, options, every
    array), the same dataset metadata. The copy is written beside the dataset, compared with it
    episode by episode, and only then put in its place."""
    from minari.dataset.minari_storage import MinariStorage

    _check_id(dataset_id)
    where = _exists(dataset_id, root)
    if where is None:
        raise ValueError(f"dataset-id: {dataset_id} not found under "
                         f"{root or os.environ.get(_DATASETS_PATH, '~/.minari/datasets')}")
    src = MinariStorage.read(where / "data")
    raw = MinariStorage.read_raw_metadata(where / "data")
    if raw.get("data_format") == data_format:
        raise ValueError(f"data-format: {dataset_id} is already stored as {data_format}")
    _check_format(data_format)
    staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=where.parent))
    try:
        dst = MinariStorage.new(staging / "data", observation_space=src.observation_space,
                                action_space=src.action_space, data_format=data_format,
                                jpeg_encoding=False)
        n = src.total_episodes
        metas = list(src.get_episode_metadata(range(n)))
        for k, ep in enumerate(tqdm(src.get_episodes(range(n)), total=n, unit="ep",
                                    desc=f"reformat {dataset_id}", disable=not progress)):
            m = metas[k]
            dst.update_episodes([EpisodeBuffer(
                id=k, seed=m.get("seed"), options=m.get("options"),
                observations=ep["observations"], actions=ep["actions"], rewards=ep["rewards"],
                terminations=ep["terminations"], truncations=ep["truncations"],
                infos=ep.get("infos"))])
        if data_format == "hdf5":
            compress_hdf5(staging / "data")
        kept = MinariStorage.read_raw_metadata(staging / "data")
        fixed = {"data_format", "jpeg_encoding", "total_episodes", "total_steps",
                 "dataset_size", "observation_space", "action_space"}
        kept.update({k: v for k, v in raw.items() if k not in fixed})
        kept["dataset_size"] = dst.get_size()
        write_json(staging / "data" / "metadata.json", kept)
        check = MinariStorage.read(staging / "data")
        for k, (a, b) in enumerate(zip(src.get_episodes(range(n)), check.get_episodes(range(n)))):
            if not all(_same(a[key], b[key]) for key in ("observations", "actions", "rewards",
                                                         "terminations", "truncations", "infos")):
                raise RuntimeError(f"{dataset_id}: episode {k} differs after the rewrite")
        if list(check.get_episode_metadata(range(n))) != metas:
            raise RuntimeError(f"{dataset_id}: the episodes' metadata differs after the rewrite")
        old = where.with_name(f".{where.name}.old")
        os.replace(where, old)
        os.replace(staging, where)
        shutil.rmtree(old)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return open_dataset(where)


def _describe(meta: dict[str, Any], buffers: Sequence[EpisodeBuffer]) -> str:
    seeds = [b.seed for b in buffers if b.seed is not None]
    span = f", reset seeds {min(seeds)}..{max(seeds)}" if seeds else ""
    return (f"morph-gym {meta.get('env_id', '')} demonstrations: {_algorithm(meta)}; "
            f"{len(buffers)} episodes{span}. infos['expert_action'] is the expert's label of "
            "each observation (NaN on the final one).")


def generate_dataset(expert: Any, episodes: int, seed: int, dataset_id: str,
                     env: gym.Env | None = None, root: str | Path | None = None,
                     progress: bool = True, noise: float = 0.0, behaviour: Any = None,
                     snapshots: bool = False, data_format: str = FORMAT) -> MinariDataset:
    """:func:`record_episodes` then :func:`create_dataset`: the Minari dataset ``dataset_id``."""
    check_destination(dataset_id, root, data_format)       # before recording, not after
    env = env if env is not None else gym.make("MorphEntrance-v0")
    buffers, meta = record_episodes(expert, episodes, seed, env=env, progress=progress,
                                    noise=noise, behaviour=behaviour, snapshots=snapshots)
    return create_dataset(dataset_id, buffers, env, meta, root=root, data_format=data_format)


# --- reading -----------------------------------------------------------------------------------
def open_dataset(source: str | Path, root: str | Path | None = None) -> MinariDataset:
    """A Minari dataset by id (under ``root``, default ``$MINARI_DATASETS_PATH`` as
    ``minari.load_dataset``) or by its local folder (the one holding ``data/metadata.json``)."""
    p = Path(source)
    if p.suffix == ".npz":
        raise ValueError(f"dataset: {source} is an .npz file of the earlier format; convert it: "
                         f"python -m morph_gym_baselines.dataset convert {source} --dataset-id "
                         "morph/NAME-v0")
    for data in (p / "data", p):
        if (data / "metadata.json").is_file():
            return MinariDataset(data.resolve())
    try:
        _check_id(str(source))
    except ValueError:
        raise FileNotFoundError(f"dataset: {source} is neither a Minari dataset folder nor a "
                                "Minari id (namespace/name-vN)") from None
    with _datasets_root(root):
        where = get_dataset_path(str(source))
        if not (where / "data").is_dir():
            raise FileNotFoundError(
                f"dataset: no Minari dataset {source} at {where} (record it with "
                f"`MINARI_DATASETS_PATH={get_dataset_path()} morph-gym dataset --dataset-id "
                f"{source} ...`)")
        return minari.load_dataset(str(source))


def summary(dataset: MinariDataset) -> dict[str, Any]:
    """The recording's summary (``metadata["morph_gym"]``; empty for other datasets)."""
    return dict(dataset.storage.metadata.get("morph_gym") or {})


def episode_seeds(dataset: MinariDataset) -> list[int | None]:
    """The reset seed of each episode (Minari's episode metadata)."""
    return [m.get("seed") for m in dataset.storage.get_episode_metadata(dataset.episode_indices)]


def episode_outcome(episode: Any) -> tuple[bool, bool]:
    """``(success, failed)`` of an episode (``EpisodeData`` or ``EpisodeBuffer``): success at the
    last step without any failure (wall or ground contact, leaving the flight box) on the way."""
    failed = bool(np.any(np.asarray(episode.infos["failed"])[1:]))
    return bool(np.asarray(episode.infos["is_success"])[-1]) and not failed, failed


# what a damaged dataset file raises while its episodes are read (zip, lzma, JSON, HDF5, numpy)
_READ_ERRORS = (OSError, EOFError, ValueError, KeyError, IndexError, TypeError,
                zipfile.BadZipFile, lzma.LZMAError, json.JSONDecodeError)


def _dataset_name(ds: MinariDataset) -> str:
    return f"{getattr(ds.spec, 'dataset_id', '?')} ({ds.storage.data_path})"


def _check_finite(name: str, eid: Any, episode: Any) -> None:
    """``ValueError`` naming the dataset and episode if its observations, actions or labels
    hold NaN or infinities (a learner would train on them)."""
    obs = episode.observations
    parts = dict(obs) if isinstance(obs, dict) else {"observations": obs}
    parts["actions"] = episode.actions
    infos = episode.infos or {}
    if "expert_action" in infos:
        parts["infos['expert_action']"] = np.asarray(infos["expert_action"])[:-1]
    for field, values in parts.items():
        v = np.asarray(values, dtype=np.float64)
        if not np.isfinite(v).all():
            row = int(np.argwhere(~np.isfinite(v))[0][0])
            raise ValueError(f"dataset {name}: episode {eid}: {field} holds NaN or inf at "
                             f"step {row}")


def _episodes_with_seeds(source: Any) -> Iterator[tuple[Any, int | None]]:
    """``(episode, reset seed)`` pairs of a dataset, of datasets, or of ``EpisodeBuffer`` s,
    each checked finite; a damaged file is a ``ValueError`` naming the dataset and episode."""
    if isinstance(source, MinariDataset):
        source = [source]
    for item in source:
        if isinstance(item, MinariDataset):
            name = _dataset_name(item)
            try:
                seeds = episode_seeds(item)
            except _READ_ERRORS as e:
                raise ValueError(f"dataset {name}: unreadable episode metadata "
                                 f"({type(e).__name__}: {e})") from None
            episodes = item.iterate_episodes()
            for k, seed in enumerate(seeds):
                try:
                    ep = next(episodes)
                except StopIteration:
                    break
                except _READ_ERRORS as e:
                    raise ValueError(f"dataset {name}: episode {k} is unreadable "
                                     f"({type(e).__name__}: {e})") from None
                _check_finite(name, getattr(ep, "id", k), ep)
                yield ep, seed
        elif isinstance(item, EpisodeBuffer):
            _check_finite("(in memory)", item.id, item)
            yield item, item.seed
        else:
            raise ValueError(f"dataset: expected Minari datasets or episode buffers, got "
                             f"{type(item).__name__}")


def transitions(source: Any, episodes: int | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(observations, labels, episode_ids, seeds)`` of the first ``episodes`` episodes (all by
    default) of ``source`` (a Minari dataset, several in order, or ``EpisodeBuffer`` s): every
    observation an action was taken at (Dict observations: one array per key), the expert's label
    there (``infos["expert_action"]``, else the executed action), its episode's position and, per
    episode, the reset seed (-1: none)."""
    O, A, E, seeds = [], [], [], []
    for ep, s in _episodes_with_seeds(source):
        if episodes is not None and len(seeds) >= episodes:
            break
        infos = ep.infos or {}
        labels = np.asarray(infos["expert_action"][:-1] if "expert_action" in infos
                            else ep.actions, np.float32)
        if isinstance(ep.observations, dict):
            O.append({k: np.asarray(v[:-1], np.float32) for k, v in ep.observations.items()})
        else:
            O.append(np.asarray(ep.observations[:-1], np.float32)
                     .reshape(-1, np.shape(ep.observations)[-1]))
        A.append(labels)
        E.append(np.full(len(labels), len(seeds), np.int64))
        seeds.append(-1 if s is None else int(s))
    if not seeds:
        raise ValueError("dataset: no episodes")
    obs = ({k: np.concatenate([o[k] for o in O]) for k in O[0]} if isinstance(O[0], dict)
           else np.concatenate(O))
    return obs, np.concatenate(A), np.concatenate(E), np.asarray(seeds, np.int64)


def outcomes(source: Any, episodes: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per episode of ``source`` (as :func:`transitions`): ``(success, failed)`` booleans, see
    :func:`episode_outcome`."""
    out = []
    for ep, _ in _episodes_with_seeds(source):
        if episodes is not None and len(out) >= episodes:
            break
        out.append(episode_outcome(ep))
    res = np.asarray(out, bool).reshape(-1, 2)
    return res[:, 0], res[:, 1]


# --- conversion of the earlier .npz format -----------------------------------------------------
_NPZ_FIELDS = ("observations", "actions", "rewards", "terminations", "truncations",
               "episode_lengths", "seeds")


def convert(npz: str | Path, dataset_id: str, root: str | Path | None = None,
            env_id: str | None = None, progress: bool = True,
            data_format: str = FORMAT) -> MinariDataset:
    """The Minari dataset ``dataset_id`` holding the episodes of an ``.npz`` of the earlier
    format (``actions``: the expert's labels, ``executed_actions``: what the env executed, when
    they differ; ``infos/<key>``, ``states/<array>``, JSON ``metadata``).

    Every episode is replayed (its seed, its executed actions) in ``gym.make(env_id)`` (default:
    the npz's ``env_id``); the replay must reproduce the recorded observations, rewards, ends and
    infos exactly, so the dataset holds the env's full current infos (and fresh snapshots when
    the npz had ``states/``).
    """
    _check_id(dataset_id)
    path = Path(npz)
    with np.load(path, allow_pickle=False) as f:
        data = {k: f[k] for k in f.files}
    missing = [k for k in _NPZ_FIELDS if k not in data]
    if missing:
        raise ValueError(f"{path}: not a morph-gym npz dataset, missing {missing}")
    meta = json.loads(str(data["metadata"])) if "metadata" in data else {}
    env = gym.make(env_id or meta.get("env_id") or "MorphEntrance-v0")
    lengths = data["episode_lengths"].astype(np.int64)
    o0 = np.concatenate([[0], np.cumsum(lengths + 1)])
    a0 = np.concatenate([[0], np.cumsum(lengths)])
    if len(data["observations"]) != o0[-1] or len(data["actions"]) != a0[-1]:
        raise ValueError(f"{path}: observations/actions rows do not match episode_lengths")
    executed = data.get("executed_actions", data["actions"])
    old_infos = {k[len("infos/"):]: v for k, v in data.items() if k.startswith("infos/")}
    snapshots = any(k.startswith("states/") for k in data)
    buffers = []
    for k in tqdm(range(len(lengths)), desc=f"convert {path.name}", unit="ep",
                  disable=not progress):
        seed = int(data["seeds"][k])
        obs, info = env.reset(seed=seed)
        O, R, TE, TR = [obs], [], [], []
        infos = {key: [info[key]] for key in INFO}
        snap = _Snapshots() if snapshots else None
        steps = slice(a0[k], a0[k + 1])
        for a in executed[steps]:
            if snap is not None:
                snap.take(env)
            obs, reward, term, trunc, info = env.step(a)
            O.append(obs)
            R.append(reward)
            TE.append(term)
            TR.append(trunc)
            for key in INFO:
                infos[key].append(info[key])
            if term or trunc:
                break
        if snap is not None:
            snap.take(env)
        rows = slice(o0[k], o0[k + 1])
        checks = {"observations": (np.asarray(O), data["observations"][rows]),
                  "rewards": (np.asarray(R), data["rewards"][steps]),
                  "terminations": (np.asarray(TE), data["terminations"][steps]),
                  "truncations": (np.asarray(TR), data["truncations"][steps])}
        checks.update({f"infos/{key}": (np.asarray(infos[key]), old[rows])
                       for key, old in old_infos.items() if key in infos})
        for name, (got, want) in checks.items():
            if got.shape != want.shape or not np.array_equal(got.astype(want.dtype), want):
                raise ValueError(f"{path}: episode {k} (seed {seed}): the env does not reproduce "
                                 f"the recorded {name} (another env version or config?)")
        extra = {"state": snap.arrays()} if snap is not None else None
        buffers.append(episode_buffer(k, seed, O, list(executed[steps]), R, TE, TR, infos,
                                       list(data["actions"][steps]), extra))
    success, failed = outcomes(buffers)
    meta = {k: v for k, v in meta.items() if k != "collision_rate"}   # now failure_rate
    meta.update(converted_from=path.name, episodes=len(buffers),
                success_rate=float(success.mean()), failure_rate=float(failed.mean()))
    if "expert_compute_ms" in data:
        meta.update(_compute_stats(data["expert_compute_ms"]))
    return create_dataset(dataset_id, buffers, env, meta, root=root, data_format=data_format)


# --- command line ------------------------------------------------------------------------------
def _convert_main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.dataset convert",
                                 description="Convert an .npz dataset of the earlier format into "
                                             "a Minari dataset (replaying and checking it).")
    ap.add_argument("npz", type=Path)
    ap.add_argument("--dataset-id", required=True, type=_id_arg)
    ap.add_argument("--env-id", default=None, help="default: the npz's own env id")
    args = ap.parse_args(argv)
    ds = convert(args.npz, args.dataset_id, env_id=args.env_id)
    print(f"{args.dataset_id}: {ds.total_episodes} episodes, {ds.total_steps} steps at "
          f"{ds.storage.data_path.parent} ({ds.storage.get_size():.1f} MB)")
    return 0


def _reformat_main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.dataset reformat",
                                 description="Rewrite Minari datasets in another storage format "
                                             "(default hdf5), checked episode by episode.")
    ap.add_argument("dataset_ids", nargs="+", type=_id_arg)
    ap.add_argument("--root", type=Path, default=None, help="default $MINARI_DATASETS_PATH")
    ap.add_argument("--data-format", default=FORMAT)
    args = ap.parse_args(argv)
    for dataset_id in args.dataset_ids:
        try:
            ds = reformat(dataset_id, args.root, args.data_format)
        except ValueError as e:
            ap.error(str(e))
        print(f"{dataset_id}: {ds.total_episodes} episodes as {args.data_format} at "
              f"{ds.storage.data_path.parent} ({ds.storage.get_size():.1f} MB)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``morph-gym dataset``: roll the expert out and write the demonstrations as a Minari dataset
    (``convert OLD.npz --dataset-id ID``: convert an earlier ``.npz``; ``reformat ID ...``:
    rewrite datasets in another storage format)."""
    import sys

    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0] == "convert":
        return _convert_main(argv[1:])
    if argv and argv[0] == "reformat":
        return _reformat_main(argv[1:])
    ap = argparse.ArgumentParser(
        prog="morph-gym dataset",
        description="Record expert demonstrations as a Minari dataset under "
                    "$MINARI_DATASETS_PATH (default ~/.minari/datasets). `convert OLD.npz "
                    "--dataset-id ID` converts a dataset of the earlier .npz format.")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0,
                    help="episode k uses seed + k; keep below 10000 (benchmark seeds)")
    ap.add_argument("--dataset-id", required=True, type=_id_arg,
                    help="Minari id of the new dataset, e.g. morph/nmpc-expert-v0")
    ap.add_argument("--policy", "--expert", dest="policy", choices=["nmpc", "scripted"],
                    default="nmpc", help="the expert that labels every state")
    ap.add_argument("--env-id", default="MorphEntrance-v0")
    ap.add_argument("--overrides", type=json.loads, default=None, metavar="JSON",
                    help="env config overrides, e.g. '{\"observation\": {\"mode\": \"depth\", "
                         "\"privileged\": true}}' (depth episodes; the expert reads the "
                         "privileged view)")
    ap.add_argument("--expert-options", type=json.loads, default=None, metavar="JSON",
                    help="NMPC config overrides for the labelling expert, e.g. "
                         "'{\"new_episode_on_command\": false}'")
    ap.add_argument("--noise", type=float, default=0.0,
                    help="std of Gaussian noise added to the executed action (DART); "
                         "infos['expert_action'] stays the expert's label")
    ap.add_argument("--behaviour", metavar="KIND:PATH", default=None,
                    help="a trained policy that flies instead of the expert (e.g. "
                         "dagger:checkpoints/dagger_12net); the expert labels the states it visits")
    ap.add_argument("--snapshots", action="store_true",
                    help="also record the simulator state at every observation (start states "
                         "for expert-state resets in RL)")
    ap.add_argument("--data-format", default=FORMAT,
                    help=f"Minari storage format (default {FORMAT}, Minari's own, gzip-compressed; "
                         f"{COMPACT_FORMAT}: this package's storage, smaller, but it opens only "
                         "where morph_gym_baselines is imported)")
    ap.add_argument("--ray", action="store_true",
                    help="record the episodes as Ray tasks ($RAY_ADDRESS, else a local instance)")
    ap.add_argument("--tasks", type=int, help="Ray tasks (default: the cluster's CPUs)")
    args = ap.parse_args(argv)
    if args.seed + args.episodes > TRAINING_SEED_LIMIT:
        print(f"warning: seeds {args.seed}..{args.seed + args.episodes - 1} overlap the "
              "benchmark's held-out seeds (10000..10499)")
    try:
        check_destination(args.dataset_id, None, args.data_format)
    except ValueError as e:
        ap.error(f"--{e}")
    if args.episodes < 1 or args.seed < 0:
        ap.error("--episodes must be >= 1 and --seed >= 0")
    if args.ray and args.expert_options:
        ap.error("--expert-options: not with --ray")
    if args.ray and args.overrides:
        ap.error("--overrides: not with --ray (name a registered id with --env-id)")
    if args.ray and args.noise > 0:
        ap.error("--ray: DART noise (--noise) is one random stream over the whole run; record "
                 "it in one process")
    try:
        env = make_env(args.env_id, overrides=args.overrides)
    except ValueError as e:
        ap.error(str(e))
    try:
        behaviour = _behaviour(args.behaviour, env)
    except ValueError as e:
        ap.error(str(e))
    if args.ray:
        buffers, meta = record_episodes_ray(args.policy, args.episodes, args.seed, args.env_id,
                                            args.behaviour, args.snapshots, args.tasks)
        ds = create_dataset(args.dataset_id, buffers, env, meta, data_format=args.data_format)
    else:
        try:
            expert = make_expert(args.policy, env, **(args.expert_options or {}))
        except (TypeError, ValueError) as e:
            ap.error(f"--expert-options: {e}")
        ds = generate_dataset(expert, args.episodes, args.seed, args.dataset_id, env=env,
                              noise=args.noise, behaviour=behaviour, snapshots=args.snapshots,
                              data_format=args.data_format)
    m = summary(ds)
    print(f"{args.dataset_id} ({ds.storage.data_path.parent}): {m['episodes']} episodes, "
          f"{m['total_steps']} transitions in {m['seconds']:.1f} s = "
          f"{m['transitions_per_second']:.1f} transitions/s; "
          f"{'behaviour' if behaviour is not None else 'expert'} success "
          f"{m['success_rate']:.3f}, failures {m['failure_rate']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
