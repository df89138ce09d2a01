"""Evaluate any controller on the same seeded episodes: ``morph-gym evaluate --policy nmpc ...``.

Episode ``k`` of a run with seed ``S`` is ``env.reset(seed=S + k)``, so every controller evaluated
with the same ``--seed`` and ``--episodes`` meets exactly the same scenarios. A policy is anything
with ``predict(obs, deterministic=True) -> (action, state)`` (SB3's signature) and optionally
``reset()``, called at the start of each episode.

Metrics (rates with Wilson 95 % intervals): success on passable and on impassable scenarios
separately, collision rate (safe-control-gym's ``failure_rate``: wall collision, ground contact or
leaving the flight box), mean and worst clearance, time to goal (successful passable episodes),
mean |action change|, compute time per action (mean, p95).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
from importlib.metadata import EntryPoint, entry_points
from typing import Any, Callable

import gymnasium as gym
import numpy as np

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.cache import CompileError
from morph_gym.config import load_file
from morph_gym.rollout import EpisodeResult, Policy, TimingHistogram, rollout
from morph_gym.system import machine_description, pin_torch_threads
from morph_gym.system import progress as progress_bar
from morph_gym.files import read_json, write_json

__all__ = ["Policy", "RandomPolicy", "EpisodeResult", "evaluate", "summarize", "wilson",
           "write_results", "check_output_path", "make_env", "merge_chunks", "evaluate_ray",
           "make_policy", "register_policy", "policy_names", "merge_results", "restore_metrics",
           "read_results", "main"]


class RandomPolicy:
    """Uniformly random actions (seeded), the floor of every table."""

    def __init__(self, action_space: gym.spaces.Box, seed: int = 0):
        self.space = action_space
        self.rng = np.random.default_rng(seed)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        a = self.rng.uniform(self.space.low, self.space.high).astype(np.float32)
        return a, None


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n``."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


def _mean_ci(x: np.ndarray) -> tuple[float, list[float]]:
    if len(x) == 0:
        return math.nan, [math.nan, math.nan]
    m = float(np.mean(x))
    h = 1.96 * float(np.std(x, ddof=1)) / math.sqrt(len(x)) if len(x) > 1 else 0.0
    return m, [m - h, m + h]


def summarize(results: list[EpisodeResult], hist: TimingHistogram | None = None
              ) -> dict[str, Any]:
    """Aggregate episode results into the benchmark's metrics (rates with 95 % intervals)."""
    n = len(results)
    pas = [r for r in results if r.passable]
    imp = [r for r in results if not r.passable]
    ks = sum(r.success for r in pas)
    ki = sum(r.success for r in imp)
    kc = sum(r.collision for r in results)
    clear = np.array([r.clearance_min for r in results if math.isfinite(r.clearance_min)])
    ttg = np.array([r.time_to_goal for r in pas if r.time_to_goal is not None])
    ttg_mean, ttg_ci = _mean_ci(ttg)
    steps = sum(r.steps for r in results)
    if hist is None:
        hist = TimingHistogram.combine(r.compute_hist for r in results)
    return {
        "episodes": n,
        "passable_episodes": len(pas),
        "impassable_episodes": len(imp),
        "success_rate_passable": ks / len(pas) if pas else math.nan,
        "success_rate_passable_ci95": list(wilson(ks, len(pas))),
        "success_rate_impassable": ki / len(imp) if imp else math.nan,
        "success_rate_impassable_ci95": list(wilson(ki, len(imp))),
        "collision_rate": kc / n if n else math.nan,
        "collision_rate_ci95": list(wilson(kc, n)),
        "clearance_min": float(clear.min()) if len(clear) else math.inf,
        "clearance_mean": float(clear.mean()) if len(clear) else math.inf,
        "time_to_goal_mean": ttg_mean,
        "time_to_goal_ci95": ttg_ci,
        "action_change_mean": float(np.mean([r.action_change for r in results])) if n else 0.0,
        "compute_ms_mean": (sum(r.compute_ms_mean * r.steps for r in results) / steps
                            if steps else math.nan),
        "compute_ms_p50": hist.percentile(50),
        "compute_ms_p95": hist.percentile(95),
        "compute_ms_p99": hist.percentile(99),
        "compute_ms_max": max((r.compute_ms_max for r in results), default=math.nan),
    }


# a binned summary's metrics (the benchmark's clearance-ratio bins) beside summarize()'s
_BIN_METRICS = {"success_rate": math.nan, "collision_rate": math.nan,
                "success_rate_ci95": [math.nan, math.nan],
                "collision_rate_ci95": [math.nan, math.nan], "hi": math.inf}


def restore_metrics(obj: Any) -> Any:
    """A results file's content with each metric written as null (JSON has no NaN or inf: see
    :func:`morph_gym.files.write_json`) given back its no-data value, the one
    :func:`summarize` gives an empty run (NaN for rates and times, inf for clearances), at any
    depth; every other null stays None."""
    empty = {**summarize([]), **_BIN_METRICS}

    def fill(x: Any, like: Any) -> Any:
        if isinstance(like, list):
            return [like[0] if v is None else v for v in x] if isinstance(x, list) else x
        return like if x is None else x

    def walk(x: Any) -> Any:
        if isinstance(x, dict):
            return {k: fill(v, empty[k]) if k in empty else walk(v) for k, v in x.items()}
        if isinstance(x, list):
            return [walk(v) for v in x]
        return x
    return walk(obj)


def read_results(path: str | Path) -> Any:
    """A results file (an evaluation, a suite, a summary) with its metrics restored
    (:func:`restore_metrics`); ``ValueError`` naming the file if it is unreadable."""
    return restore_metrics(read_json(path))


def evaluate(policy: Policy, episodes: int, seed: int, env: gym.Env | None = None,
             env_id: str = "MorphEntrance-v0", progress: bool = True,
             **env_kwargs: Any) -> tuple[dict[str, Any], list[EpisodeResult]]:
    """Run ``episodes`` episodes seeded ``seed, seed + 1, ...``; returns (summary, episodes)."""
    if episodes < 1:
        raise ValueError(f"episodes: must be >= 1, got {episodes}")
    env = env if env is not None else gym.make(env_id, **env_kwargs)
    results = []
    bar = progress_bar(range(episodes), desc="evaluate", unit="ep", disable=not progress)
    for k in bar:
        results.append(rollout(env, policy, seed + k))
        if progress and hasattr(bar, "set_postfix") and (k % 10 == 0 or k == episodes - 1):
            s = summarize(results)
            bar.set_postfix(succ=f"{s['success_rate_passable']:.2f}",
                            coll=f"{s['collision_rate']:.2f}")
    return summarize(results), results


def _episodes_from_file(data: dict[str, Any], path: str | Path
                        ) -> tuple[list[EpisodeResult], TimingHistogram]:
    """The episodes and the run's compute-time histogram of an evaluation file; a file that
    lists every step's compute time per episode (the older format) is summarised on the way."""
    episodes, hist = [], TimingHistogram.from_json(data.get("compute_hist", {}))
    for row in data.get("episode_results", []):
        row = dict(row)
        if "compute_ms" in row:
            times = [float(c) for c in row.pop("compute_ms")]
            own = TimingHistogram()
            for c in times:
                own.add(c)
            hist = hist.merge(own)
            row.update(compute_ms_mean=float(np.mean(times)), compute_ms_max=max(times),
                       compute_ms_p95=own.percentile(95))
        episodes.append(EpisodeResult.from_json(row))
    if episodes and hist.n == 0:
        raise ValueError(f"--results: {path} has no compute-time histogram")
    return episodes, hist


def merge_chunks(chunks: list[dict[str, Any]], names: list[str] | None = None
                 ) -> tuple[dict[str, Any], list[EpisodeResult]]:
    """Merge evaluations over disjoint seed ranges (each the JSON content of an evaluation file)
    into one summary, the same one run over the whole range gives (timing percentiles merge
    through the runs' histograms).

    Raises ``ValueError`` if a chunk lacks compute times, seeds repeat, or the seeds do not form
    one contiguous range (the result would not be "the same episodes").
    """
    episodes: list[EpisodeResult] = []
    hist = TimingHistogram()
    for k, data in enumerate(chunks):
        eps, h = _episodes_from_file(data, names[k] if names else f"chunk {k}")
        episodes += eps
        hist = hist.merge(h)
    seeds = sorted(r.seed for r in episodes)
    if not seeds or len(set(seeds)) != len(seeds) or seeds != list(range(seeds[0], seeds[0] +
                                                                          len(seeds))):
        raise ValueError("--results: the files' seeds must be distinct and contiguous")
    episodes.sort(key=lambda r: r.seed)
    return {"seed": seeds[0], **summarize(episodes, hist)}, episodes


def merge_results(paths: list[str | Path]) -> tuple[dict[str, Any], list[EpisodeResult]]:
    """:func:`merge_chunks` of ``evaluate --output`` files."""
    return merge_chunks([load_file(p, "--results") for p in paths], [str(p) for p in paths])


def write_results(path: Path, summary: dict[str, Any], episodes: list[EpisodeResult],
                  hist: TimingHistogram | None = None) -> None:
    """An evaluation file: the summary, the run's compute-time histogram and one row per
    episode (its timing as mean, p95 and max)."""
    write_json(path, {**summary, **_episodes_json(episodes, hist)}, default=float)


def _episodes_json(episodes: list[EpisodeResult], hist: TimingHistogram | None = None
                   ) -> dict[str, Any]:
    """The episode rows and the run's compute-time histogram, as an evaluation file holds them."""
    if hist is None:
        hist = TimingHistogram.combine(r.compute_hist for r in episodes)
    return {"compute_hist": hist.to_json(), "episode_results": [r.to_json() for r in episodes]}


def check_output_path(path: Path) -> Path:
    """``path`` if a file can be written there (checked before any work starts)."""
    path = Path(path)
    if path.exists() and path.is_dir():
        raise ValueError(f"--output: {path} is a directory")
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"--output: cannot create {parent}: {e.strerror}") from None
    if not os.access(parent, os.W_OK):
        raise ValueError(f"--output: {parent} is not writable")
    return path


def _evaluate_chunk(policy: str, model: str | None, env_id: str, env_kwargs: dict[str, Any],
                    seed: int, episodes: int) -> dict[str, Any]:
    """One task: evaluate ``episodes`` episodes from ``seed`` in this worker; the result as the
    JSON an evaluation file holds (picklable, no env or policy objects)."""
    env = make_env(env_id, **env_kwargs)
    pin_torch_threads(1)
    pol = make_policy(policy, env, model)
    _, results = evaluate(pol, episodes, seed, env=env, progress=False)
    env.close()
    out = _episodes_json(results)
    if hasattr(pol, "stats"):
        out["policy_stats"] = pol.stats
    return out


def merge_policy_stats(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``stats`` of one policy per worker as one: counts (ints, and dicts of counts) summed,
    ``*_mean`` weighted by the workers' ``solves`` (equal weights without), ``*_max`` the largest,
    ``*_p95`` the largest worker's (a bound of the pooled 95th percentile), anything else the
    first worker's."""
    parts = [p for p in parts if p]
    if not parts:
        return {}
    weights = [float(p.get("solves", 1) or 0) for p in parts]
    out: dict[str, Any] = {}
    for key, first in parts[0].items():
        values = [p.get(key) for p in parts]
        if isinstance(first, bool) or not all(isinstance(v, (int, float, dict)) for v in values):
            out[key] = first
        elif isinstance(first, dict):
            merged: dict[str, Any] = {}
            for v in values:
                for k, n in v.items():
                    merged[k] = merged.get(k, 0) + n
            out[key] = merged
        elif key.endswith("_mean"):
            pairs = [(v, w) for v, w in zip(values, weights) if w > 0 and not math.isnan(v)]
            total = sum(w for _, w in pairs)
            out[key] = sum(v * w for v, w in pairs) / total if total else math.nan
        elif key.endswith(("_max", "_p95")):
            finite = [v for v in values if not math.isnan(v)]
            out[key] = max(finite) if finite else math.nan
        elif isinstance(first, int):
            out[key] = sum(values)
        else:
            out[key] = first
    return out


def evaluate_ray(policy: str, model: str | None, episodes: int, seed: int,
                 env_id: str = "MorphEntrance-v0", env_kwargs: dict[str, Any] | None = None,
                 tasks: int | None = None, progress: bool = True):
    """:func:`morph_gym.evaluate.evaluate` of a registered policy, its seed range split over
    Ray tasks; returns ``(summary, episodes)`` merged exactly as shards of one run, the summary
    with the workers' policy statistics merged (:func:`merge_policy_stats`)."""
    from morph_gym.distributed import map_ray, ray_session, split_range

    ray = ray_session()
    if tasks is None:
        tasks = max(1, int(ray.cluster_resources().get("CPU", 1)))
    chunks = split_range(seed, episodes, tasks)
    parts = map_ray(_evaluate_chunk, [(policy, model, env_id, dict(env_kwargs or {}), s, n)
                                      for s, n in chunks], progress=progress, desc="evaluate")
    summary, episodes = merge_chunks(parts)
    stats = merge_policy_stats([p.get("policy_stats") for p in parts])
    if stats:
        summary["policy_stats"] = stats      # what the workers' policies did, not the driver's
    return summary, episodes


PolicyLoader = Callable[[gym.Env, "str | None"], Policy]
ENTRY_POINT_GROUP = "morph_gym.policies"
_LOADERS: dict[str, PolicyLoader] = {}
_discovered = False


def register_policy(name: str, loader: PolicyLoader, *, overwrite: bool = False) -> None:
    """Make ``loader(env, model_path_or_None) -> policy`` available as ``--policy name``.

    Other packages register through the ``morph_gym.policies`` entry-point group (the installed
    baselines do), or by calling this on import.
    """
    if not overwrite and name in _LOADERS and _LOADERS[name] is not loader:
        raise ValueError(f"policy {name!r} is already registered")
    _LOADERS[name] = loader


def _discover() -> None:
    global _discovered
    if _discovered:
        return
    _discovered = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in _LOADERS:
            _LOADERS[ep.name] = _lazy(ep)


def _lazy(ep: EntryPoint) -> PolicyLoader:
    """Import an entry point's loader only when that policy is asked for."""
    def load(env: gym.Env, model: str | None) -> Policy:
        return ep.load()(env, model)
    return load


def policy_names() -> list[str]:
    """Every registered policy name (built-in and from installed packages)."""
    _discover()
    return sorted(_LOADERS)


def make_policy(name: str, env: gym.Env, model: str | None = None) -> Policy:
    """A registered policy by name (``random``, ``nmpc``, and those of installed packages)."""
    names = policy_names()
    if name not in _LOADERS:
        raise ValueError(f"--policy: unknown policy {name!r} (expected one of {names})")
    return _LOADERS[name](env, model)


def _load_nmpc(env: gym.Env, model: str | None) -> Policy:
    from morph_gym.nmpc import NMPCPolicy

    return NMPCPolicy.from_config(model, env) if model else NMPCPolicy(env)


register_policy("random", lambda env, model: RandomPolicy(env.action_space, seed=0))
register_policy("nmpc", _load_nmpc)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="morph-gym evaluate",
                                 description="Evaluate a controller on seeded episodes.")
    ap.add_argument("--policy", required=True, choices=policy_names())
    ap.add_argument("--model", help="trained model (RL/imitation) or NMPC config YAML")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=10_000)
    ap.add_argument("--env-id", default="MorphEntrance-v0")
    ap.add_argument("--scenario", help="fixed scenario (paper name or YAML/JSON path)")
    ap.add_argument("--difficulty", type=float, help="randomisation difficulty in [0, 1]")
    ap.add_argument("--overrides", type=json.loads, default=None,
                    help="JSON merged over the env config exactly as gym.make(..., overrides=)")
    ap.add_argument("--max-episode-steps", type=int, default=None,
                    help="time limit in steps (default: sim.episode_seconds / sim.dt)")
    ap.add_argument("--output", type=Path, help="write summary + episodes as JSON")
    ap.add_argument("--ray", action="store_true",
                    help="run the episodes as Ray tasks ($RAY_ADDRESS, else a local instance)")
    ap.add_argument("--tasks", type=int, help="Ray tasks (default: the cluster's CPUs)")
    args = ap.parse_args(argv)
    try:
        if args.episodes < 1:
            raise ValueError(f"--episodes: must be >= 1, got {args.episodes}")
        if args.seed < 0:
            raise ValueError(f"--seed: must be >= 0, got {args.seed}")
        if args.tasks is not None and args.tasks < 1:
            raise ValueError(f"--tasks: must be >= 1, got {args.tasks}")
        if args.output is not None:
            check_output_path(args.output)
        env = make_env(args.env_id, scenario=args.scenario, difficulty=args.difficulty,
                       overrides=args.overrides, max_episode_steps=args.max_episode_steps)
        pin_torch_threads(1)
        policy = make_policy(args.policy, env, args.model)
    except (ValueError, CompileError) as e:
        ap.error(str(e))
    if args.ray:
        env_kwargs = {"scenario": args.scenario, "difficulty": args.difficulty,
                      "overrides": args.overrides, "max_episode_steps": args.max_episode_steps}
        summary, episodes = evaluate_ray(args.policy, args.model, args.episodes, args.seed,
                                         args.env_id, env_kwargs, args.tasks)
        summary.pop("seed", None)
    else:
        summary, episodes = evaluate(policy, args.episodes, args.seed, env=env)
    summary = {"policy": args.policy, "model": args.model, "seed": args.seed,
               "env_id": args.env_id, "overrides": args.overrides,
               "max_episode_steps": args.max_episode_steps, "scenario": args.scenario,
               "difficulty": args.difficulty, "machine": machine_description(), **summary}
    if hasattr(policy, "stats") and "policy_stats" not in summary:
        summary["policy_stats"] = policy.stats
    for k, v in summary.items():
        if not isinstance(v, (list, dict)):
            print(f"{k:28s} {v}")
    if args.output:
        write_results(args.output, summary, episodes)
    return 0


def make_env(env_id: str = "MorphEntrance-v0", *, scenario: str | None = None,
             difficulty: float | None = None, overrides: dict[str, Any] | None = None,
             max_episode_steps: int | None = None, **kwargs: Any) -> gym.Env:
    """A morph-gym env for evaluation (``max_episode_steps`` replaces the config's time limit);
    ``ValueError`` for an id that is not one of ours or a bad value."""
    ours = [k for k, v in gym.registry.items() if str(v.entry_point).startswith("morph_gym.")]
    if env_id not in ours:
        raise ValueError(f"--env-id: {env_id} is not a morph-gym env (expected one of {ours})")
    if overrides is not None and not isinstance(overrides, dict):
        raise ValueError(f"--overrides: expected a JSON object, got {overrides!r}")
    if difficulty is not None:
        overrides = dict(overrides or {})
        section = overrides.get("randomization", {})
        if not isinstance(section, dict):
            raise ValueError(f"--overrides: randomization: expected a mapping, got {section!r}")
        overrides["randomization"] = {**section, "difficulty": difficulty}
    if scenario:
        kwargs["scenario"] = scenario
    if overrides:
        kwargs["overrides"] = overrides
    env = gym.make(env_id, **kwargs)
    if max_episode_steps is not None:
        env.unwrapped.set_max_episode_steps(max_episode_steps)
    return env


if __name__ == "__main__":
    raise SystemExit(main())
