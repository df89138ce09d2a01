"""Simulation throughput benchmark: ``python -m morph_gym.bench`` (or ``morph-gym bench``).

Measures, in one run on this machine, steps per second with uniformly random actions (episodes
reset as they end, resets included in the time):

- ``Pendulum-v1`` through ``gym.make`` (the yardstick),
- ``MorphEntrance-v0`` through ``gym.make`` (time limit and checker wrappers included),
- the native vector env through ``gym.make_vec(..., vectorization_mode="vector_entry_point")`` at
  1, 64 and 1024 envs (autoreset included).

Actions are drawn before timing so that the sampler is not measured.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.system import machine_description

__all__ = ["bench_single", "bench_vector", "main"]


def bench_single(env_id: str, steps: int, seed: int = 0) -> float:
    """Steps per second of one env made with ``gym.make`` under random actions."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    space = env.action_space
    acts = np.random.default_rng(seed).uniform(space.low, space.high,
                                               (steps,) + space.shape).astype(space.dtype)
    for a in acts[: min(500, steps)]:     # warm-up (first-call compilation, caches)
        if any(env.step(a)[2:4]):
            env.reset()
    env.reset(seed=seed)
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def bench_vector(num_envs: int, steps: int, seed: int = 0) -> float:
    """Env-steps per second of the native vector env (``num_envs`` per call)."""
    vec = gym.make_vec("MorphEntrance-v0", num_envs=num_envs,
                       vectorization_mode="vector_entry_point")
    vec.reset(seed=seed)
    calls = max(steps // num_envs, 20)
    rng = np.random.default_rng(seed)
    acts = rng.uniform(-1, 1, (min(calls, 64), num_envs, 7)).astype(np.float32)
    for k in range(5):
        vec.step(acts[k % len(acts)])
    t0 = time.perf_counter()
    for k in range(calls):
        vec.step(acts[k % len(acts)])
    rate = calls * num_envs / (time.perf_counter() - t0)
    vec.close()
    return rate


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="morph-gym bench", description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=100_000, help="steps per single-env run")
    ap.add_argument("--vector-steps", type=int, default=2_000_000,
                    help="env-steps per vector-env run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--output", type=Path, help="write the results as JSON here")
    args = ap.parse_args(argv)

    rows = []
    pend = bench_single("Pendulum-v1", args.steps)
    rows.append(("Pendulum-v1 (gym.make)", 1, pend))
    rows.append(("MorphEntrance-v0 (gym.make)", 1, bench_single("MorphEntrance-v0", args.steps)))
    for n in args.sizes:
        steps = args.vector_steps if n >= 64 else max(args.steps, 20 * n)
        rows.append(("MorphEntrance-v0 vector_entry_point", n, bench_vector(n, steps)))
    print(f"machine: {machine_description()}")
    print(f"{'env':40s} {'envs':>6s} {'steps/s':>12s} {'x Pendulum':>11s}")
    for name, n, rate in rows:
        print(f"{name:40s} {n:6d} {rate:12,.0f} {rate / pend:11.2f}")
    single = rows[1][2]
    big = [r for r in rows[2:] if r[1] == 1024]
    print(f"target single >= 0.5x Pendulum: {'met' if single >= 0.5 * pend else 'MISSED'} "
          f"({single / pend:.2f}x)")
    if big:
        print(f"target vector@1024 >= 25x Pendulum: "
              f"{'met' if big[0][2] >= 25 * pend else 'MISSED'} ({big[0][2] / pend:.1f}x)")
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps({"machine": machine_description(), "results": [
            {"env": name, "num_envs": n, "steps_per_s": rate} for name, n, rate in rows]},
            indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
