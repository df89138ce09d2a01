"""Scale-out on Ray: seeded episodes as Ray tasks, merged into what one process would give.

Owns: splitting a seed range into tasks, running each task (the env and the policy are built
inside the worker from their names, so nothing unpicklable crosses the wire), and merging.
Episode ``k`` is still ``env.reset(seed=seed + k)``: every episode's outcome equals the
single-process run's (only the measured compute times differ). Ray joins the cluster named by
``RAY_ADDRESS`` when it is set and starts a local instance otherwise. Needs the ``ray`` extra;
importing this module does not import Ray.
"""

from __future__ import annotations

import os
from typing import Any, Callable

__all__ = ["ray_session", "split_range", "evaluate_ray", "map_ray"]


def ray_session(num_cpus: int | None = None):
    """``ray`` initialised: joins ``$RAY_ADDRESS`` if set, else starts (or reuses) a local
    instance; ``ImportError`` with the install hint when Ray is missing."""
    try:
        import ray
    except ImportError as e:
        raise ImportError("--ray needs Ray: pip install 'morph-gym[ray]'") from e
    if not ray.is_initialized():
        address = os.environ.get("RAY_ADDRESS")
        kwargs: dict[str, Any] = {"address": address} if address else {"num_cpus": num_cpus}
        ray.init(log_to_driver=False, include_dashboard=False, **kwargs)
    return ray


def split_range(start: int, count: int, parts: int) -> list[tuple[int, int]]:
    """``count`` consecutive seeds from ``start`` as at most ``parts`` contiguous (start, n)
    chunks of near-equal size."""
    if count < 1 or parts < 1:
        raise ValueError(f"split_range: count and parts must be >= 1, got {count}, {parts}")
    parts = min(parts, count)
    bounds = [start + count * k // parts for k in range(parts + 1)]
    return [(a, b - a) for a, b in zip(bounds[:-1], bounds[1:])]


def map_ray(fn: Callable[..., Any], arg_lists: list[tuple], num_cpus: int | None = None,
            progress: bool = True, desc: str = "ray") -> list[Any]:
    """``[fn(*args) for args in arg_lists]`` as Ray tasks (one CPU each), in order."""
    from morph_gym.system import progress as progress_bar

    ray = ray_session(num_cpus)
    task = ray.remote(num_cpus=1)(fn)
    refs = [task.remote(*args) for args in arg_lists]
    out: dict[int, Any] = {}
    pending = list(refs)
    index = {ref: i for i, ref in enumerate(refs)}
    bar = progress_bar(range(len(refs)), desc=desc, unit="task", disable=not progress)
    it = iter(bar)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            out[index[ref]] = ray.get(ref)
            next(it, None)
    if hasattr(bar, "close"):
        bar.close()
    return [out[i] for i in range(len(refs))]


def _evaluate_chunk(policy: str, model: str | None, env_id: str, env_kwargs: dict[str, Any],
                    seed: int, episodes: int) -> dict[str, Any]:
    """One task: evaluate ``episodes`` episodes from ``seed`` in this worker; the result as the
    JSON an evaluation file holds (picklable, no env or policy objects)."""
    from morph_gym.evaluate import evaluate, make_env, make_policy
    from morph_gym.rollout import TimingHistogram
    from morph_gym.system import pin_torch_threads

    env = make_env(env_id, **env_kwargs)
    pin_torch_threads(1)
    pol = make_policy(policy, env, model)
    _, results = evaluate(pol, episodes, seed, env=env, progress=False)
    hist = TimingHistogram()
    for r in results:
        hist = hist.merge(r.compute_hist)
    env.close()
    return {"episode_results": [r.to_json() for r in results], "compute_hist": hist.to_json()}


def evaluate_ray(policy: str, model: str | None, episodes: int, seed: int,
                 env_id: str = "MorphEntrance-v0", env_kwargs: dict[str, Any] | None = None,
                 tasks: int | None = None, progress: bool = True):
    """:func:`morph_gym.evaluate.evaluate` of a registered policy, its seed range split over
    Ray tasks; returns ``(summary, episodes)`` merged exactly as shards of one run."""
    from morph_gym.evaluate import merge_chunks

    ray = ray_session()
    if tasks is None:
        tasks = max(1, int(ray.cluster_resources().get("CPU", 1)))
    chunks = split_range(seed, episodes, tasks)
    parts = map_ray(_evaluate_chunk, [(policy, model, env_id, dict(env_kwargs or {}), s, n)
                                      for s, n in chunks], progress=progress, desc="evaluate")
    return merge_chunks(parts)
