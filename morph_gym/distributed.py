"""Scale-out on Ray: joining or starting a cluster, splitting seed ranges, mapping over tasks.

Owns: joining ``RAY_ADDRESS`` when it is set or starting a local instance otherwise, splitting a
seed range into contiguous chunks, and running a picklable function over them as Ray tasks with
progress. What runs in the tasks (evaluation, dataset recording) lives with its own protocol.
Needs the ``ray`` extra; importing this module does not import Ray.
"""

from __future__ import annotations

import os
from typing import Any, Callable

__all__ = ["ray_session", "split_range", "map_ray"]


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
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            out[index[ref]] = ray.get(ref)
            if hasattr(bar, "update"):      # counted as each task ends, so it ends at its total
                bar.update(1)
    if hasattr(bar, "close"):
        bar.close()
    return [out[i] for i in range(len(refs))]
