"""Expert demonstrations: ``morph-gym dataset --episodes N --seed S --output FILE [--expert nmpc]``.

The expert (the NMPC by default, any object with ``predict(obs, deterministic=True)`` and
optionally ``reset()``) is rolled out on randomised ``MorphEntrance-v0`` episodes; episode ``k`` is
``env.reset(seed=seed + k)``. Training seeds must stay below 10 000: the benchmark holds out seeds
10 000..10 499.

The file is an ``.npz`` with `Minari <https://minari.farama.org>`_'s field names, the episodes
concatenated in order (Minari keeps one HDF5 group per episode; ``h5py`` is not a dependency here):

=========================  ==============  ========================================================
key                        rows            meaning
=========================  ==============  ========================================================
``observations``           ``sum(T_k+1)``  as in Minari: initial *and* final observation of each
                                           episode, so one more row per episode than steps
``actions``                ``sum(T_k)``    expert action at each step (float32, (7,))
``rewards``                ``sum(T_k)``    reward after each step
``terminations``           ``sum(T_k)``    ``terminated`` after each step
``truncations``            ``sum(T_k)``    ``truncated`` after each step (time limit)
``infos/<key>``            ``sum(T_k+1)``  the env's scalar infos, reset info first (as Minari)
``episode_ids``            ``sum(T_k)``    episode id of each step (``id`` in Minari)
``episode_lengths``        episodes        ``total_steps`` of each episode
``seeds``                  episodes        the seed each episode was reset with
``expert_compute_ms``      ``sum(T_k)``    wall time of each expert ``predict`` call
``executed_actions``       ``sum(T_k)``    the action the env executed (only with ``noise`` or a
                                           ``behaviour`` policy; otherwise ``actions``)
``states/<array>``         ``sum(T_k)``    the simulator's state before each step (``snapshots``)
``metadata``               scalar          JSON string: env id, expert, seeds, transitions/s,
                                           success of whatever flew (expert or ``behaviour``)
=========================  ==============  ========================================================

:func:`transitions` returns the aligned ``(observation, action)`` pairs a learner trains on.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.core import OBS_DIM, command_to_action

__all__ = ["INFO_KEYS", "ScriptedExpert", "make_expert", "generate_dataset", "save_dataset",
           "load_dataset", "concat_datasets", "metadata", "transitions", "episodes", "main"]

INFO_KEYS = ("is_success", "collision", "ground_contact", "out_of_bounds", "passable",
             "entrances_passed", "clearance", "width_front", "width_rear", "distance_to_goal",
             "distance_to_entrance", "held", "goal_index", "substeps", "constraint_violation")
_STEP_KEYS = ("actions", "rewards", "terminations", "truncations", "episode_ids",
              "expert_compute_ms")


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
        if o[15] > 0.5:                                     # cylinder, opening_size = 2 r
            return 0.5 * o[17] > math.hypot(self.hw, self.hh)
        return 0.5 * o[17] > self.hw and 0.5 * o[18] > self.hh

    def _one(self, o: np.ndarray) -> np.ndarray:
        goal, vel, ent = o[0:3].astype(float), o[3:6].astype(float), o[12:15].astype(float)
        has_ent = o[15] + o[16] > 0.5
        target = goal.copy()
        fold = False
        vmax_x = self.speed
        if has_ent:
            face = ent[0] - 0.5 * o[19]                    # distance to the wall's front face
            if self._passable(o):
                target[1:] = ent[1:]
                err = float(np.max(np.abs(ent[1:])))
                fold = face < self.fold_distance
                # do not approach the wall before being on the entrance's axis
                if face < self.reach + 0.6 and err > self.tol:
                    vmax_x = 0.1
            else:
                target = np.array([ent[0] - 0.5 * o[19] - self.hold, ent[1], ent[2]])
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


def make_expert(name: str, env: gym.Env, **options: Any) -> Any:
    """The expert by name: ``"nmpc"`` (``morph_gym.nmpc.NMPCPolicy(env, **options)``, e.g.
    ``solver="ipopt"``) or ``"scripted"`` (:class:`ScriptedExpert`)."""
    if name == "nmpc":
        from morph_gym.nmpc import NMPCPolicy

        return NMPCPolicy(env, verbose=False, **options)
    if name == "scripted":
        return ScriptedExpert(env, **options)
    raise ValueError(f"expert: unknown expert {name!r} (expected 'nmpc' or 'scripted')")


def _info_row(info: dict[str, Any]) -> list[float]:
    return [float(info[k]) for k in INFO_KEYS]


def generate_dataset(expert: Any, episodes: int, seed: int, env: gym.Env | None = None,
                     progress: bool = True, noise: float = 0.0, behaviour: Any = None,
                     snapshots: bool = False) -> dict[str, np.ndarray]:
    """Roll ``expert`` out on ``episodes`` episodes seeded ``seed + k``; Minari-named arrays.

    Returns the arrays described in the module docstring; ``metadata`` holds the measured
    transitions per second (expert compute and simulation together). ``noise > 0`` injects
    Gaussian noise of that standard deviation (action units) into the *executed* action, DART
    style (Laskey et al. 2017), so that the data covers the expert's recoveries from the small
    errors a learner makes; ``actions`` stays the expert's clean label and the executed action is
    saved as ``executed_actions``. ``behaviour`` (a policy with ``predict``): it flies instead of
    the expert, which only labels the states it visits (one DAgger-style pass with a fixed learner,
    e.g. to collect the states a trained ensemble visits for distilling it); noise is added to the
    behaviour's action then. ``snapshots``: also save the simulator's complete state before
    every step (``states/<array>`` and ``states/steps``, one row per action), the start states of
    expert-state resets in RL (:meth:`morph_gym.vector_env.MorphEntranceVectorEnv.set_start_states`).
    """
    if episodes < 1:
        raise ValueError(f"episodes: must be >= 1, got {episodes}")
    if seed < 0:
        raise ValueError(f"seed: must be >= 0, got {seed}")
    if not (math.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise: must be a finite number >= 0, got {noise}")
    rng = np.random.default_rng(seed)
    executed: list[np.ndarray] = []
    env = env if env is not None else gym.make("MorphEntrance-v0")
    obs_l, info_l = [], []
    snaps: list[dict[str, np.ndarray]] = []
    snap_steps: list[int] = []
    step = {k: [] for k in _STEP_KEYS}
    lengths, successes, collisions = [], [], []
    t_start = time.perf_counter()
    bar = tqdm(range(episodes), desc="dataset", unit="ep", disable=not progress)
    for k in bar:
        obs, info = env.reset(seed=seed + k)
        for policy in (expert, behaviour):
            if hasattr(policy, "reset"):
                policy.reset()
        obs_l.append(obs)
        info_l.append(_info_row(info))
        n, collided = 0, False
        while True:
            if snapshots:
                snaps.append(env.unwrapped.sim.snapshot(0))
                snap_steps.append(n)
            t0 = time.perf_counter()
            action, _ = expert.predict(obs, deterministic=True)
            step["expert_compute_ms"].append((time.perf_counter() - t0) * 1e3)
            action = np.asarray(action, dtype=np.float32).reshape(-1)
            run = action
            if behaviour is not None:
                run = np.asarray(behaviour.predict(obs, deterministic=True)[0],
                                 dtype=np.float32).reshape(-1)
            if noise > 0:
                run = np.clip(run + rng.normal(0.0, noise, run.shape), -1, 1).astype(np.float32)
            if noise > 0 or behaviour is not None:
                executed.append(run)
            obs, reward, term, trunc, info = env.step(run)
            n += 1
            collided |= bool(info["collision"] or info["ground_contact"] or info["out_of_bounds"])
            obs_l.append(obs)
            info_l.append(_info_row(info))
            step["actions"].append(action)
            step["rewards"].append(reward)
            step["terminations"].append(term)
            step["truncations"].append(trunc)
            step["episode_ids"].append(k)
            if term or trunc:
                break
        lengths.append(n)
        successes.append(bool(info["is_success"]) and not collided)
        collisions.append(collided)
        elapsed = time.perf_counter() - t_start
        bar.set_postfix(tps=f"{sum(lengths) / elapsed:.0f}",
                        succ=f"{np.mean(successes):.2f}", coll=f"{np.mean(collisions):.2f}")
    elapsed = time.perf_counter() - t_start
    total = int(sum(lengths))
    infos = np.asarray(info_l, dtype=np.float64)
    data: dict[str, np.ndarray] = {
        "observations": np.asarray(obs_l, dtype=np.float32).reshape(-1, OBS_DIM),
        "actions": np.asarray(step["actions"], dtype=np.float32),
        "rewards": np.asarray(step["rewards"], dtype=np.float64),
        "terminations": np.asarray(step["terminations"], dtype=bool),
        "truncations": np.asarray(step["truncations"], dtype=bool),
        "episode_ids": np.asarray(step["episode_ids"], dtype=np.int64),
        "episode_lengths": np.asarray(lengths, dtype=np.int64),
        "seeds": np.arange(seed, seed + episodes, dtype=np.int64),
        "expert_compute_ms": np.asarray(step["expert_compute_ms"], dtype=np.float64),
    }
    if snapshots:
        for key in snaps[0]:
            data[f"states/{key}"] = np.stack([sn[key] for sn in snaps])
        data["states/steps"] = np.asarray(snap_steps, dtype=np.int64)
    if noise > 0 or behaviour is not None:
        data["executed_actions"] = np.asarray(executed, dtype=np.float32)
    for j, key in enumerate(INFO_KEYS):
        col = infos[:, j]
        data[f"infos/{key}"] = col.astype(bool) if key in _BOOL_INFOS else (
            col.astype(np.int64) if key in _INT_INFOS else col)
    meta = {"env_id": env.spec.id if env.spec is not None else None,
            "expert": type(expert).__name__, "episodes": episodes, "seed": seed,
            "total_steps": total, "seconds": elapsed,
            "transitions_per_second": total / elapsed if elapsed > 0 else math.inf,
            "success_rate": float(np.mean(successes)),
            "collision_rate": float(np.mean(collisions)),
            "expert_compute_ms_mean": float(np.mean(step["expert_compute_ms"])),
            "noise": float(noise),
            "behaviour": None if behaviour is None else type(behaviour).__name__}
    if hasattr(expert, "stats"):
        meta["expert_stats"] = _jsonable(expert.stats)
    data["metadata"] = np.array(json.dumps(meta))
    return data


_BOOL_INFOS = {"is_success", "collision", "ground_contact", "out_of_bounds", "passable", "held",
               "constraint_violation"}
_INT_INFOS = {"entrances_passed", "goal_index", "substeps"}


def _jsonable(x: Any) -> Any:
    return json.loads(json.dumps(x, default=lambda o: o.item() if hasattr(o, "item") else str(o)))


def metadata(data: dict[str, np.ndarray]) -> dict[str, Any]:
    """The JSON metadata of a dataset as a dict."""
    return json.loads(str(data["metadata"]))


def save_dataset(data: dict[str, np.ndarray], path: str | Path) -> Path:
    """Write ``data`` to a compressed ``.npz`` (the suffix is added if missing)."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)
    return path


def load_dataset(path: str | Path) -> dict[str, np.ndarray]:
    """Read a dataset written by :func:`save_dataset` (no pickles); checks the field layout."""
    with np.load(Path(path), allow_pickle=False) as f:
        data = {k: f[k] for k in f.files}
    missing = [k for k in ("observations", "actions", "rewards", "terminations", "truncations",
                           "episode_ids", "episode_lengths") if k not in data]
    if missing:
        raise ValueError(f"{path}: not a morph-gym dataset, missing {missing}")
    n, e = len(data["actions"]), len(data["episode_lengths"])
    if len(data["observations"]) != n + e:
        raise ValueError(f"{path}: observations has {len(data['observations'])} rows, "
                         f"expected actions + episodes = {n + e}")
    return data


def transitions(data: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(obs, action, episode_id)`` aligned per step: each episode's final observation dropped."""
    lengths = data["episode_lengths"]
    starts = np.concatenate([[0], np.cumsum(lengths + 1)[:-1]])
    idx = np.concatenate([s + np.arange(n) for s, n in zip(starts, lengths)])
    return data["observations"][idx], data["actions"], data["episode_ids"]


def episodes(data: dict[str, np.ndarray]):
    """Iterate the episodes as Minari-like dicts (``id``, ``seed``, ``total_steps``, fields)."""
    lengths = data["episode_lengths"]
    o0 = np.concatenate([[0], np.cumsum(lengths + 1)])
    a0 = np.concatenate([[0], np.cumsum(lengths)])
    info_keys = [k for k in data if k.startswith("infos/")]
    for i, n in enumerate(lengths):
        yield {"id": i, "seed": int(data["seeds"][i]) if "seeds" in data else None,
               "total_steps": int(n),
               "observations": data["observations"][o0[i]:o0[i + 1]],
               **{k: data[k][a0[i]:a0[i + 1]] for k in ("actions", "rewards", "terminations",
                                                        "truncations")},
               "infos": {k[6:]: data[k][o0[i]:o0[i + 1]] for k in info_keys}}


def concat_datasets(parts: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Join datasets recorded in pieces (episode ids renumbered, metadata merged)."""
    if not parts:
        raise ValueError("parts: need at least one dataset")
    out: dict[str, np.ndarray] = {}
    offset = 0
    ids = []
    for p in parts:
        ids.append(p["episode_ids"] + offset)
        offset += len(p["episode_lengths"])
    shared = [k for k in parts[0] if all(k in p for p in parts)]   # e.g. executed_actions
    for k in shared:
        if k == "metadata":
            continue
        out[k] = np.concatenate([p[k] for p in parts])
    out["episode_ids"] = np.concatenate(ids)
    metas = [metadata(p) for p in parts]
    steps = sum(m["total_steps"] for m in metas)
    secs = sum(m["seconds"] for m in metas)
    eps = sum(m["episodes"] for m in metas)
    meta = {**metas[0], "episodes": eps, "total_steps": steps, "seconds": secs,
            "transitions_per_second": steps / secs if secs > 0 else math.inf,
            "success_rate": sum(m["success_rate"] * m["episodes"] for m in metas) / eps,
            "collision_rate": sum(m["collision_rate"] * m["episodes"] for m in metas) / eps,
            "expert_compute_ms_mean": float(np.mean(out["expert_compute_ms"])),
            "parts": [{k: m[k] for k in ("seed", "episodes", "seconds")} for m in metas]}
    meta.pop("expert_stats", None)
    out["metadata"] = np.array(json.dumps(meta))
    return out


def main(argv: list[str] | None = None) -> int:
    """``morph-gym dataset``: roll the expert out and save the demonstrations."""
    ap = argparse.ArgumentParser(prog="morph-gym dataset",
                                 description="Record expert demonstrations (Minari field names, "
                                             "npz).")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0,
                    help="episode k uses seed + k; keep below 10000 (benchmark seeds)")
    ap.add_argument("--output", type=Path, required=True)
    ap.add_argument("--expert", choices=["nmpc", "scripted"], default="nmpc")
    ap.add_argument("--env-id", default="MorphEntrance-v0")
    ap.add_argument("--noise", type=float, default=0.0,
                    help="std of Gaussian noise added to the executed action (DART); the saved "
                         "actions stay the expert's labels")
    ap.add_argument("--behaviour", metavar="KIND:PATH", default=None,
                    help="a trained policy that flies instead of the expert (e.g. "
                         "dagger:checkpoints/dagger_12net); the expert labels the states it visits")
    ap.add_argument("--snapshots", action="store_true",
                    help="also save the simulator state before every step (start states for "
                         "expert-state resets in RL)")
    args = ap.parse_args(argv)
    if args.seed + args.episodes > 10_000:
        print(f"warning: seeds {args.seed}..{args.seed + args.episodes - 1} overlap the "
              "benchmark's held-out seeds (10000..10499)")
    env = gym.make(args.env_id)
    expert = make_expert(args.expert, env)
    behaviour = None
    if args.behaviour:
        from morph_gym.evaluate import make_policy

        kind, sep, path = args.behaviour.partition(":")
        if not sep or not path:
            ap.error(f"--behaviour: expected KIND:PATH, got {args.behaviour!r}")
        behaviour = make_policy(kind, env, path)
    data = generate_dataset(expert, args.episodes, args.seed, env=env, noise=args.noise,
                            behaviour=behaviour, snapshots=args.snapshots)
    path = save_dataset(data, args.output)
    m = metadata(data)
    print(f"{path}: {m['episodes']} episodes, {m['total_steps']} transitions in "
          f"{m['seconds']:.1f} s = {m['transitions_per_second']:.1f} transitions/s; "
          f"{'behaviour' if behaviour is not None else 'expert'} success "
          f"{m['success_rate']:.3f}, collisions {m['collision_rate']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
