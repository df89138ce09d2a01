"""Simulation throughput benchmark: ``python -m morph_gym.bench`` (or ``morph-gym bench``).

Measures, in one run on this machine, steps per second with uniformly random actions (episodes
reset as they end, resets included in the time):

- ``Pendulum-v1`` through ``gym.make`` (the yardstick),
- ``MorphEntrance-v0`` through ``gym.make`` (time limit and checker wrappers included),
- the native vector env through ``gym.make_vec(..., vectorization_mode="vector_entry_point")`` at
  1, 64 and 1024 envs (autoreset included), and at 64 and 1024 envs flying forward into the walls
  (the collision sweep's busy case);
- the native vector env at the largest size again on one numba thread, and then both beside a
  busy neighbour (a process this bench starts, spinning one core, ended after the rows);

the sensor observation modes (a single env's privileged, depth and ToF step; the vector env at
the largest size with the 64 x 48 depth camera and the ToF sensor, on the standard and the
irregular tier, both workloads); and milliseconds per ``render()`` frame (``rgb_array``, a frame
after every random step, episodes reset as they end, only ``render()`` timed) of
``MorphEntrance-v0`` and of ``CartPole-v1`` (the yardstick; it needs pygame, ``pip install
"gymnasium[classic-control]"``) and their ratio. ``--only sim``, ``--only sensors`` or ``--only
render`` runs one part. The first lines name the machine and numba's threading layer, thread
count and OpenMP wait policy the run used.

Actions are drawn before timing so that the sampler is not measured.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.layout import A_ARMS, A_PITCH, A_ROLL, A_THRUST
from morph_gym.params import DYNAMICS_MODELS
from morph_gym.system import TorchThreadGuard, machine_description, thread_description
from morph_gym.files import write_json

__all__ = ["bench_single", "bench_vector", "bench_render", "busy_neighbour", "one_numba_thread",
           "sensor_markdown", "sim_markdown", "dynamics_markdown", "main"]

RENDER_TARGET = 5.0     # MorphEntrance-v0's frame at most this many times CartPole-v1's


def bench_single(env_id: str, steps: int, seed: int = 0,
                 overrides: dict[str, Any] | None = None) -> float:
    """Steps per second of one env made with ``gym.make`` under random actions."""
    env = gym.make(env_id, **({"overrides": overrides} if overrides else {}))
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


def bench_vector(num_envs: int, steps: int, seed: int = 0, workload: str = "random",
                 env_id: str = "MorphEntrance-v0", overrides: dict[str, Any] | None = None
                 ) -> float:
    """Env-steps per second of the native vector env (``num_envs`` per call).

    ``workload="random"``: uniform random actions (the vehicles jitter near their starts, far
    from the walls); ``"forward"``: fold to H and pitch forward at a random rate, so the vehicles
    reach the walls and the collision sweep works hard, as it does under a policy in training;
    ``"hover"``: the zero action (hover, level, X) with a little noise, so episodes run to their
    time limit and resets are rare (the steady state of a long-lived policy).
    """
    vec = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                       **({"overrides": overrides} if overrides else {}))
    vec.reset(seed=seed)
    calls = max(steps // num_envs, 20)
    rng = np.random.default_rng(seed)
    acts = rng.uniform(-1, 1, (min(calls, 64), num_envs, 7)).astype(np.float32)
    if workload == "forward":
        acts[..., A_THRUST] = 0.05 * acts[..., A_THRUST]
        acts[..., A_ROLL] = 0.0
        acts[..., A_PITCH] = 0.3 + 0.2 * acts[..., A_PITCH]
        acts[..., A_ARMS:] = 1.0
    elif workload == "hover":
        acts *= 0.02
    elif workload != "random":
        raise ValueError(f"workload: expected 'random', 'forward' or 'hover', got {workload!r}")
    for k in range(5):
        vec.step(acts[k % len(acts)])
    t0 = time.perf_counter()
    for k in range(calls):
        vec.step(acts[k % len(acts)])
    rate = calls * num_envs / (time.perf_counter() - t0)
    vec.close()
    return rate


# The neighbour's loop: spins one core until its deadline (it ends itself if the bench dies).
_SPIN = "import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end:\n    pass\n"


@contextmanager
def busy_neighbour(seconds: float = 300.0):
    """A Python process spinning one core for at most ``seconds``, terminated on leaving."""
    proc = subprocess.Popen([sys.executable, "-c", _SPIN.format(seconds=float(seconds))])
    try:
        time.sleep(0.2)                   # let it start spinning
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextmanager
def one_numba_thread():
    """numba's parallel kernels on one thread inside the block (``numba.set_num_threads(1)``)."""
    import numba

    with TorchThreadGuard():
        n = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(n)


def bench_render(env_id: str, frames: int, seed: int = 0) -> float:
    """Mean milliseconds per ``render()`` of ``gym.make(env_id, render_mode="rgb_array")``, one frame
    after every step of uniformly random actions (resets included in the run, not in the time).
    Raises ``gymnasium.error.DependencyNotInstalled`` when the env cannot render here."""
    if frames < 1:
        raise ValueError(f"frames: must be >= 1, got {frames}")
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=seed)
    space = env.action_space
    space.seed(seed)
    acts = [space.sample() for _ in range(frames + 20)]
    try:
        for a in acts[:20]:                 # warm-up: first-call compilation, caches
            env.render()
            if any(env.step(a)[2:4]):
                env.reset()
        env.reset(seed=seed)
        total = 0.0
        for a in acts[20:]:
            if any(env.step(a)[2:4]):
                env.reset()
            t0 = time.perf_counter()
            env.render()
            total += time.perf_counter() - t0
    finally:
        env.close()
    return 1e3 * total / frames


def _render_section(frames: int) -> dict[str, Any]:
    """Print and return the render timings: per env ``ms_per_frame`` (``None`` and ``not_measured``,
    the reason, for an env that cannot render here), and the ``ratio`` when both were measured."""
    out: dict[str, Any] = {"frames": frames}
    print(f"render: ms per rgb_array frame (gym.make), a frame after every random step, "
          f"{frames} frames")
    ms: dict[str, float | None] = {}
    for env_id in ("MorphEntrance-v0", "CartPole-v1"):
        try:
            ms[env_id] = bench_render(env_id, frames)
            out[env_id] = {"ms_per_frame": ms[env_id]}
            print(f"{env_id:40s} {ms[env_id]:8.3f} ms")
        except gym.error.DependencyNotInstalled as e:
            ms[env_id] = None
            out[env_id] = {"ms_per_frame": None, "not_measured": str(e)}
            print(f"{env_id:40s} not measured: {e}")
    ours, ref = ms["MorphEntrance-v0"], ms["CartPole-v1"]
    if ours is not None and ref is not None:
        out["ratio"] = ours / ref
        print(f"target render <= {RENDER_TARGET:g}x CartPole-v1: "
              f"{'met' if ours <= RENDER_TARGET * ref else 'MISSED'} ({ours / ref:.2f}x)")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="morph-gym bench", description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=100_000, help="steps per single-env run")
    ap.add_argument("--vector-steps", type=int, default=2_000_000,
                    help="env-steps per vector-env run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024])
    ap.add_argument("--render-frames", type=int, default=1000,
                    help="frames per render run (MorphEntrance-v0 and CartPole-v1)")
    ap.add_argument("--only", choices=("sim", "sensors", "render", "dynamics"),
                    help="run only the step-throughput part, the sensor part, the render part or "
                         "the dynamics models' part")
    ap.add_argument("--output", type=Path, help="write the results as JSON here")
    args = ap.parse_args(argv)
    if args.render_frames < 1:
        ap.error(f"--render-frames: must be >= 1, got {args.render_frames}")

    print(f"machine: {machine_description()}")
    print(f"threads: {thread_description()}")
    result: dict[str, Any] = {"machine": machine_description(), "threads": thread_description()}
    if args.only in (None, "sim"):
        result["results"] = _sim_section(args)
    if args.only in (None, "sensors"):
        result["sensors"] = _sensor_section(args)
    if args.only in (None, "render"):
        result["render_ms_per_frame"] = _render_section(args.render_frames)
    if args.only in (None, "dynamics"):
        result["dynamics"] = _dynamics_section(args)
    if args.output:
        write_json(args.output, result, indent=2)
    return 0


def _sim_section(args: argparse.Namespace) -> list[dict]:
    """Run, print and return the steps-per-second rows."""
    rows = []
    pend = bench_single("Pendulum-v1", args.steps)
    rows.append(("Pendulum-v1 (gym.make)", 1, pend))
    rows.append(("MorphEntrance-v0 (gym.make)", 1, bench_single("MorphEntrance-v0", args.steps)))
    for n in args.sizes:
        steps = args.vector_steps if n >= 64 else max(args.steps, 20 * n)
        rows.append(("MorphEntrance-v0 vector_entry_point", n, bench_vector(n, steps)))
    for n in [n for n in args.sizes if n >= 64]:
        rows.append(("  the same, flying into the walls", n,
                     bench_vector(n, args.vector_steps, workload="forward")))
    rows += _thread_rows(args)
    print(f"{'env':40s} {'envs':>6s} {'steps/s':>12s} {'x Pendulum':>11s}")
    for name, n, rate in rows:
        print(f"{name:40s} {n:6d} {rate:12,.0f} {rate / pend:11.2f}")
    single = rows[1][2]
    big = [r for r in rows[2:] if r[1] == 1024 and r[0].startswith("MorphEntrance")]
    print(f"target single >= 0.5x Pendulum: {'met' if single >= 0.5 * pend else 'MISSED'} "
          f"({single / pend:.2f}x)")
    if big:
        print(f"target vector@1024 >= 25x Pendulum: "
              f"{'met' if big[0][2] >= 25 * pend else 'MISSED'} ({big[0][2] / pend:.1f}x)")
    _thread_targets(rows)
    return [{"env": name, "num_envs": n, "steps_per_s": rate} for name, n, rate in rows]


_ONE, _BUSY, _BUSY_ONE = ("  the same, one numba thread", "  the same, beside a busy process",
                          "  beside it, one numba thread")


def _thread_rows(args: argparse.Namespace) -> list[tuple[str, int, float]]:
    """The largest vector size (64 envs or more) on one numba thread, then with the defaults and
    on one thread beside a busy neighbour."""
    big = [n for n in args.sizes if n >= 64]
    if not big:
        return []
    n, steps = max(big), args.vector_steps
    with one_numba_thread():
        rows = [(_ONE, n, bench_vector(n, steps))]
    with busy_neighbour():
        rows.append((_BUSY, n, bench_vector(n, steps)))
        with one_numba_thread():
            rows.append((_BUSY_ONE, n, bench_vector(n, steps)))
    return rows


def _thread_targets(rows: list[tuple[str, int, float]]) -> None:
    """Print whether the defaults were at least as fast as one numba thread, idle and busy."""
    rate = {(name, n): r for name, n, r in rows}
    n = next((n for name, n, _ in rows if name == _ONE), None)
    for label, ours, one in (
            ("idle", rate.get(("MorphEntrance-v0 vector_entry_point", n)), rate.get((_ONE, n))),
            ("beside a busy process", rate.get((_BUSY, n)), rate.get((_BUSY_ONE, n)))):
        if ours is not None and one is not None:
            print(f"target defaults >= one numba thread, {label}: "
                  f"{'met' if ours >= one else 'MISSED'} ({ours / one:.2f}x)")


DEPTH_TARGETS = {"MorphEntrance-v0": 100_000, "MorphEntranceIrregular-v0": 25_000}
SINGLE_DEPTH_TARGET = 3.0     # a single env's depth step at most this many privileged steps


def _sensor_section(args: argparse.Namespace) -> list[dict]:
    """The sensor observation modes: a single env's step in each mode (standard tier, against
    Pendulum-v1 in the same run), and the vector env at the largest size in each mode (the
    default 64 x 48 depth camera, the 8 x 8 ToF sensor) on the standard and the irregular tier,
    the random, forward and hover workloads, ``--vector-steps / 8`` env-steps each; a frame is
    rendered at every step (the camera's 30 Hz is above the control rate). Resets are in the
    time: an irregular scenario's passability searches cost milliseconds, so that tier's
    privileged rows are the ceiling of its sensor rows."""
    pend = bench_single("Pendulum-v1", args.steps)
    rows: list[tuple[str, str, int, str, float]] = []
    single = {}
    for mode in ("privileged", "depth", "tof"):
        single[mode] = bench_single("MorphEntrance-v0", args.steps,
                                    overrides={"observation": {"mode": mode}})
        rows.append(("MorphEntrance-v0 (gym.make)", mode, 1, "random", single[mode]))
    n = max(args.sizes)
    for env_id in DEPTH_TARGETS:
        for mode in ("privileged", "depth", "tof"):
            for workload in ("random", "forward", "hover"):
                rows.append((env_id, mode, n, workload,
                             bench_vector(n, args.vector_steps // 8, workload=workload,
                                          env_id=env_id,
                                          overrides={"observation": {"mode": mode}})))
    print("sensors (the default 64 x 48 depth camera, the 8 x 8 ToF sensor):")
    print(f"{'env':28s} {'mode':>10s} {'envs':>6s} {'workload':>9s} {'steps/s':>12s} "
          f"{'x Pendulum':>11s}")
    for env_id, mode, k, workload, rate in rows:
        print(f"{env_id:28s} {mode:>10s} {k:6d} {workload:>9s} {rate:12,.0f} {rate / pend:11.2f}")
    ratio = single["privileged"] / single["depth"]
    print(f"target single depth step <= {SINGLE_DEPTH_TARGET:g}x the privileged step: "
          f"{'met' if ratio <= SINGLE_DEPTH_TARGET else 'MISSED'} ({ratio:.2f}x)")
    for env_id, target in DEPTH_TARGETS.items():
        for workload in ("random", "forward"):
            rate = next(r[4] for r in rows if r[0] == env_id and r[1] == "depth"
                        and r[3] == workload and r[2] == n)
            print(f"target {env_id} depth vector@{n} >= {target:,} env-steps/s ({workload}): "
                  f"{'met' if rate >= target else 'MISSED'} ({rate:,.0f})")
    print("(the hover rows, where episodes run to their time limit, show the sensors without "
          "the resets' cost; the targets are judged on the random and forward workloads)")
    return [{"env": e, "mode": m, "num_envs": k, "workload": w, "steps_per_s": r,
             "pendulum_steps_per_s": pend} for e, m, k, w, r in rows]


DYNAMICS_TARGET = 0.5   # the rigid-body vector env at least this share of the paper model's


def _dynamics_section(args: argparse.Namespace) -> list[dict]:
    """The vector env on each dynamics model (``dynamics.model``) at the largest size, in the
    same run."""
    n = max(args.sizes)
    rows = []
    for model in DYNAMICS_MODELS:
        # the rigid body is far slower: a fixed share of the paper model's budget
        steps = args.vector_steps if model == "paper" else max(args.vector_steps // 50, 20 * n)
        rate = bench_vector(n, steps, overrides={"dynamics": {"model": model}})
        rows.append({"model": model, "num_envs": n, "steps_per_s": rate})
        print(f"dynamics {model:12s} {n:6d} envs {rate:12,.0f} env-steps/s")
    ratio = rows[1]["steps_per_s"] / rows[0]["steps_per_s"]
    print(f"target rigid_body >= {DYNAMICS_TARGET}x paper: "
          f"{'met' if ratio >= DYNAMICS_TARGET else 'MISSED'} ({ratio:.4f}x)")
    return rows


def dynamics_markdown(result: dict[str, Any]) -> str:
    """The dynamics rows of a saved bench result (``--output`` JSON) as a Markdown table."""
    rows = result["dynamics"]
    paper = rows[0]["steps_per_s"]
    out = [f"Machine: {result['machine']}; {result['threads']}.", "",
           "| dynamics.model | envs | env-steps/s | x paper |", "|---|---:|---:|---:|"]
    for r in rows:
        out.append(f"| {r['model']} | {r['num_envs']} | {r['steps_per_s']:,.0f} | "
                   f"{r['steps_per_s'] / paper:.4f} |")
    ratio = rows[-1]["steps_per_s"] / paper
    out += ["", f"- rigid_body >= {DYNAMICS_TARGET}x paper: "
                f"{'met' if ratio >= DYNAMICS_TARGET else 'missed'} ({ratio:.4f}x)"]
    return "\n".join(out) + "\n"


def sim_markdown(result: dict[str, Any]) -> str:
    """The simulator rows of a saved bench result (``--output`` JSON) as a Markdown table, with
    the machine line and the throughput targets' verdicts."""
    rows = result["results"]
    pend = rows[0]["steps_per_s"]
    out = [f"Machine: {result['machine']}; {result['threads']}.", "",
           "| env | envs | steps/s | x Pendulum-v1 |", "|---|---:|---:|---:|"]
    for r in rows:
        out.append(f"| {r['env'].strip()} | {r['num_envs']} | {r['steps_per_s']:,.0f} | "
                   f"{r['steps_per_s'] / pend:.2f} |")
    single = rows[1]["steps_per_s"]
    out += ["", f"- single env >= 0.5x Pendulum-v1: "
                f"{'met' if single >= 0.5 * pend else 'missed'} ({single / pend:.2f}x)"]
    big = [r for r in rows[2:] if r["num_envs"] == 1024 and r["env"].startswith("MorphEntrance")]
    if big:
        v = big[0]["steps_per_s"]
        out.append(f"- vector env at 1024 envs >= 25x Pendulum-v1: "
                   f"{'met' if v >= 25 * pend else 'missed'} ({v / pend:.1f}x)")
    rate = {(r["env"], r["num_envs"]): r["steps_per_s"] for r in rows}
    n = next((r["num_envs"] for r in rows if r["env"] == _ONE), None)
    for label, ours, one in (
            ("idle", rate.get(("MorphEntrance-v0 vector_entry_point", n)), rate.get((_ONE, n))),
            ("beside a busy process", rate.get((_BUSY, n)), rate.get((_BUSY_ONE, n)))):
        if ours is not None and one is not None:
            out.append(f"- defaults >= one numba thread, {label}: "
                       f"{'met' if ours >= one else 'missed'} ({ours / one:.2f}x)")
    return "\n".join(out) + "\n"


def sensor_markdown(result: dict[str, Any]) -> str:
    """The sensor rows of a saved bench result (``--output`` JSON) as a Markdown table, with the
    machine line and the targets' verdicts."""
    rows = result["sensors"]
    pend = rows[0]["pendulum_steps_per_s"]
    out = [f"Machine: {result['machine']}; {result['threads']}. Pendulum-v1 in the same run: "
           f"{pend:,.0f} steps/s.", "",
           "| env | observation | envs | workload | env-steps/s | x Pendulum-v1 |",
           "|---|---|---:|---|---:|---:|"]
    for r in rows:
        out.append(f"| {r['env']} | {r['mode']} | {r['num_envs']} | {r['workload']} | "
                   f"{r['steps_per_s']:,.0f} | {r['steps_per_s'] / pend:.2f} |")
    single = {r["mode"]: r["steps_per_s"] for r in rows if r["num_envs"] == 1}
    ratio = single["privileged"] / single["depth"]
    out += ["", f"- a single env's depth step: {ratio:.2f}x its privileged step (target <= "
                f"{SINGLE_DEPTH_TARGET:g}x: {'met' if ratio <= SINGLE_DEPTH_TARGET else 'missed'})"]
    n = max(r["num_envs"] for r in rows)
    for env_id, target in DEPTH_TARGETS.items():
        got = {r["workload"]: r["steps_per_s"] for r in rows
               if r["env"] == env_id and r["mode"] == "depth" and r["num_envs"] == n
               and r["workload"] != "hover"}
        verdict = ", ".join(f"{w} {v:,.0f} ({'met' if v >= target else 'missed'})"
                            for w, v in got.items())
        out.append(f"- {env_id}, depth at {n} envs, target >= {target:,} env-steps/s: {verdict}")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
