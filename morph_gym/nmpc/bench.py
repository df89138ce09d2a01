"""Benchmark the NMPC backends on the same closed loop: ``python -m morph_gym.nmpc.bench``.

For each (formulation, solver) pair, in one run and one process: build the solver (compiling it
the first time, timed), build it again from the on-disk cache (the "cached start", timed), then
fly paper scenario 1 (``spherical``, or ``--scenario``) closed loop in the env and report the
per-solve time (mean / p95 / max), iterations, fallbacks, and the honest outcome (entrances passed,
wall contact, minimum clearance; flown on through wall contacts, as in
:mod:`morph_gym.nmpc.paper`). Single-threaded (``OMP_NUM_THREADS=1`` etc. are set before the
numerical libraries load). The expert's speed targets: mean <= 3 ms, p95 <= 5 ms, max <= 10 ms.

``--latency`` instead times every ``predict()`` of the expert (what a control loop waits for:
wall clock, as ``morph-gym evaluate`` measures it, and the thread's CPU time) on the five paper
scenarios and on ``--random N`` seeded ``MorphEntrance-v0`` episodes, each set ``--repeat`` times,
and reports mean / p95 / p99 / max, the steps over 10 ms, the outcomes, the load average before
and after each set and the CPU time the hypervisor gave to other guests meanwhile (steal). A
step whose wall-clock time is over 10 ms while its CPU time is not waited for the CPU (another
process ran): that count is reported apart. The HPIPM iterations of the worst step are the
load-free measure of its work (~0.24 ms + 0.22 us a QP row, each, on the machine of
docs/nmpc.md).

    python -m morph_gym.nmpc.bench [--pairs exact:ipopt paper:panoc ...] [--scenario spherical]
    python -m morph_gym.nmpc.bench --latency [--random 100] [--seed 10000] [--repeat 2]
    python -m morph_gym.nmpc.bench --latency --env-id MorphEntranceIrregular-v0 --random 40
"""

from __future__ import annotations

import os
import sys

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    # numba rereads NUMBA_NUM_THREADS at every compile and refuses a value other than its running
    # pool's: once it is imported (this module imported inside a process), leave it alone
    if _v != "NUMBA_NUM_THREADS" or "numba" not in sys.modules:
        os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import gymnasium as gym  # noqa: E402

import morph_gym  # noqa: E402,F401
from morph_gym.nmpc.paper import non_negative_int, positive_int  # noqa: E402
from morph_gym.files import write_json  # noqa: E402

__all__ = ["main", "machine", "latency", "latency_table"]

_COMPILED = {True: "yes", False: "no, cached", None: "alpaqa cache"}
DEFAULT_PAIRS = ("exact:rti", "exact:fatrop", "exact:ipopt", "paper:fatrop", "paper:panoc",
                 "paper:ipopt")


def machine() -> str:
    """CPU model, cores and versions (``morph_gym.bench``) plus CasADi's, for the results table."""
    import casadi

    from morph_gym.system import machine_description

    return f"{machine_description()}, CasADi {casadi.__version__}, one thread"


def bench_pair(formulation: str, solver: str, scenario: str, codegen: bool = True) -> dict:
    """Build (compile or load), rebuild from the disk cache, then fly ``scenario``."""
    from morph_gym.nmpc import NMPCPolicy, clear_backend_cache

    env = gym.make("MorphEntrancePaper-v0", scenario=scenario)
    clear_backend_cache()
    t0 = time.perf_counter()
    pol = NMPCPolicy.from_config(formulation, env, solver=solver, codegen=codegen)
    first = time.perf_counter() - t0
    compiled = pol.backend.compiled
    clear_backend_cache()
    t0 = time.perf_counter()
    pol = NMPCPolicy.from_config(formulation, env, solver=solver, codegen=codegen)
    cached = time.perf_counter() - t0
    env.close()
    from morph_gym.nmpc.paper import run_scenario

    # flown on through wall contacts, so that a formulation that touches a wall is timed on the
    # whole scenario
    run = run_scenario(pol, scenario)
    summ = run["summary"]
    st = pol.stats
    return {"formulation": formulation, "solver": solver, "codegen": codegen,
            "first_build_s": first, "first_build_compiled": compiled,
            "cached_build_s": cached, "solves": st["solves"],
            "mean_ms": st["solve_ms_mean"], "p95_ms": st["solve_ms_p95"],
            "max_ms": st["solve_ms_max"], "iterations_mean": st["iterations_mean"],
            "fallbacks": st["fallbacks"], "passed": summ["passed"],
            "wall_contact": summ["wall_contact"], "failed": summ["failed"],
            "min_clearance_m": summ["min_clearance"],
            "success": summ["success"], "failures": st["failures"]}


# What the paper reports for its own solver (OpEn's PANOC on the paper formulation): mean and
# maximum time per NMPC solve over all of its simulations, Intel i7-8550U, one core.
PAPER_TIMING = {"mean_ms": 10.0, "max_ms": 18.0,
                "what": "the paper's report: OpEn PANOC, all its simulations, Intel i7-8550U, "
                        "one core"}


def table(rows: list[dict]) -> str:
    """Markdown table of the results, with the paper's reported timing as the last row."""
    out = ["| formulation | solver | first build [s] (compiled?) | cached start [s] | solves "
           "| mean [ms] | p95 [ms] | max [ms] | iters | fallbacks | passed | wall contact "
           "| min clearance [cm] |",
           "|" + "---|" * 13]
    for r in rows:
        if "error" in r:
            out.append(f"| {r['formulation']} | {r['solver']} | error: {r['error']} |" + " |" * 10)
            continue
        out.append(f"| {r['formulation']} | {r['solver']} | {r['first_build_s']:.1f} "
                   f"({_COMPILED[r['first_build_compiled']]}) | "
                   f"{r['cached_build_s']:.1f} | {r['solves']} | {r['mean_ms']:.1f} | "
                   f"{r['p95_ms']:.1f} | {r['max_ms']:.1f} | {r['iterations_mean']:.1f} | "
                   f"{r['fallbacks']} | {r['passed']} | {r['wall_contact']} | "
                   f"{100 * r['min_clearance_m']:.1f} |")
    out.append(f"| paper | panoc (OpEn) | - | - | - | {PAPER_TIMING['mean_ms']:.1f} | - | "
               f"{PAPER_TIMING['max_ms']:.1f} | - | - | 2 | - | - |")
    out.append("")
    out.append(f"last row: {PAPER_TIMING['what']}")
    return "\n".join(out)


class _Timed:
    """A policy whose every ``predict()`` is timed: wall clock and the thread's CPU time (s)."""

    def __init__(self, policy):
        self.policy = policy
        self.wall: list[float] = []
        self.cpu: list[float] = []

    def reset(self) -> None:
        self.policy.reset()

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        c0, t0 = time.thread_time(), time.perf_counter()
        out = self.policy.predict(obs, state, episode_start, deterministic)
        self.wall.append(time.perf_counter() - t0)
        self.cpu.append(time.thread_time() - c0)
        return out


def _steal_seconds() -> float:
    """CPU time the hypervisor gave to other guests so far, all CPUs (``/proc/stat``; nan
    where unreadable)."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def latency(formulation: str, solver: str, which: str, episodes: int = 100,
            seed: int = 10000, env_id: str = "MorphEntrance-v0") -> dict:
    """Per-step ``predict()`` times of one expert on ``which``: ``"paper"`` (the five paper
    scenarios, the env's defaults) or ``"random"`` (``episodes`` seeded ``env_id`` episodes
    from ``seed``); with the outcomes, the load average around the run, and the times over the
    steps of the passing runs alone (passable episodes flown to success)."""
    import numpy as np

    from morph_gym.nmpc import NMPCPolicy
    from morph_gym.nmpc.paper import SCENARIOS
    from morph_gym.rollout import rollout

    if which == "paper":
        runs = [(gym.make("MorphEntrancePaper-v0", scenario=name), 0) for name in SCENARIOS]
    elif which == "random":
        env = gym.make(env_id)
        runs = [(env, seed + k) for k in range(episodes)]
    else:
        raise ValueError(f"which: expected 'paper' or 'random', got {which!r}")
    timed = _Timed(NMPCPolicy.from_config(formulation, runs[0][0], verbose=False, solver=solver))
    load0, steal0 = os.getloadavg(), _steal_seconds()
    results, spans = [], []
    for env, s in runs:
        first = len(timed.wall)
        results.append(rollout(env, timed, s))
        spans.append((first, len(timed.wall)))
    load1, steal1 = os.getloadavg(), _steal_seconds()
    for env in {id(e): e for e, _ in runs}.values():
        env.close()
    wall, cpu = np.asarray(timed.wall) * 1e3, np.asarray(timed.cpu) * 1e3
    over = wall > 10.0
    passable = [r for r in results if r.passable]
    held = [r for r in results if not r.passable]
    passing = np.concatenate([wall[a:b] for r, (a, b) in zip(results, spans)
                              if r.passable and r.success] or [np.zeros(0)])
    return {"formulation": formulation, "solver": solver, "set": which, "env_id": env_id,
            "passing_steps": int(passing.size),
            "passing_mean_ms": float(passing.mean()) if passing.size else float("nan"),
            "passing_p95_ms": float(np.percentile(passing, 95)) if passing.size else float("nan"),
            "episodes": len(results), "steps": int(wall.size),
            "mean_ms": float(wall.mean()), "p95_ms": float(np.percentile(wall, 95)),
            "p99_ms": float(np.percentile(wall, 99)), "max_ms": float(wall.max()),
            "over_10ms": int(over.sum()), "over_10ms_cpu_below": int((over & (cpu <= 10.0)).sum()),
            "cpu_max_ms": float(cpu.max()), "cpu_p99_ms": float(np.percentile(cpu, 99)),
            "passable": len(passable), "passable_success": sum(r.success for r in passable),
            "impassable": len(held), "impassable_held": sum(r.success for r in held),
            "failures": sum(r.collision for r in results),
            "fallbacks": timed.policy.stats["fallbacks"],
            "hpipm_iterations_max": timed.policy.stats["iterations_max"],
            "load_before": [round(x, 2) for x in load0], "load_after": [round(x, 2) for x in load1],
            "steal_s": round(steal1 - steal0, 2)}


def latency_table(rows: list[dict]) -> str:
    """Markdown table of :func:`latency` rows."""
    out = ["| set | formulation / solver | load 1/5/15 min before -> 1 min after; steal [s] "
           "| steps "
           "| mean [ms] | p95 [ms] | p99 [ms] | max [ms] | steps > 10 ms (CPU time <= 10 ms) "
           "| CPU p99 / max [ms] | HPIPM iterations max | passable success | impassable held "
           "| failures | fallbacks |",
           "|" + "---|" * 15]
    for r in rows:
        name = "paper scenarios" if r["set"] == "paper" else f"{r['episodes']} random"
        lb = "/".join(f"{x:.2f}" for x in r["load_before"])
        out.append(f"| {name} | {r['formulation']} / {r['solver']} | {lb} -> "
                   f"{r['load_after'][0]:.2f}; {r['steal_s']:.2f} | {r['steps']} | "
                   f"{r['mean_ms']:.2f} | "
                   f"{r['p95_ms']:.2f} | {r['p99_ms']:.2f} | {r['max_ms']:.2f} | "
                   f"{r['over_10ms']} ({r['over_10ms_cpu_below']}) | {r['cpu_p99_ms']:.2f} / "
                   f"{r['cpu_max_ms']:.2f} | {r['hpipm_iterations_max']} | "
                   f"{r['passable_success']}/{r['passable']} | "
                   f"{r['impassable_held']}/{r['impassable']} | {r['failures']} | "
                   f"{r['fallbacks']} |")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym.nmpc.bench",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", nargs="+", default=None,
                    help="formulation:solver pairs (formulation exact|paper, solver "
                         "ipopt|fatrop|panoc|rti; default: " + " ".join(DEFAULT_PAIRS) + ")")
    ap.add_argument("--scenario", default="spherical")
    ap.add_argument("--no-codegen", action="store_true", help="interpret the CasADi functions")
    ap.add_argument("--json", help="also write the rows to this JSON file")
    ap.add_argument("--fresh-cache", action="store_true",
                    help="compile into an empty temporary cache (measures first-compile times)")
    ap.add_argument("--latency", action="store_true",
                    help="instead: time every predict() on the paper scenarios and on --random "
                         "episodes (pairs default to exact:rti, the default expert)")
    ap.add_argument("--random", type=positive_int, default=100, metavar="N",
                    help="--latency: random episodes (seeds --seed ... --seed + N - 1)")
    ap.add_argument("--seed", type=non_negative_int, default=10000,
                    help="--latency: first seed")
    ap.add_argument("--repeat", type=positive_int, default=1,
                    help="--latency: measure each set this many times")
    ap.add_argument("--env-id", default="MorphEntrance-v0",
                    help="--latency: the env of the random episodes (another than "
                         "MorphEntrance-v0 leaves the paper scenarios out)")
    args = ap.parse_args(argv)
    if args.latency:
        return _main_latency(args.pairs or ["exact:rti"], args)
    args.pairs = args.pairs or list(DEFAULT_PAIRS)
    if args.fresh_cache:
        import tempfile

        os.environ["MORPH_GYM_CACHE_DIR"] = tempfile.mkdtemp(prefix="morph_gym_cache_")
        os.environ.pop("ALPAQA_CACHE_DIR", None)
    rows = []
    print(f"machine: {machine()}", flush=True)
    for pair in args.pairs:
        form, solver = pair.split(":")
        print(f"[bench] {form} / {solver} ...", file=sys.stderr, flush=True)
        try:
            rows.append(bench_pair(form, solver, args.scenario, not args.no_codegen))
        except Exception as exc:  # report and go on with the other backends
            rows.append({"formulation": form, "solver": solver, "error": repr(exc)[:80]})
        print(table(rows[-1:]).splitlines()[2], file=sys.stderr, flush=True)
    print(f"scenario: {args.scenario}; speed targets: mean <= 3 ms, p95 <= 5 ms, max <= 10 ms")
    print(table(rows))
    if args.json:
        write_json(args.json, rows, indent=1)
    return 0


def _main_latency(pairs: list[str], args: argparse.Namespace) -> int:
    rows = []
    print(f"machine: {machine()}", flush=True)
    for pair in pairs:
        form, solver = pair.split(":")
        for k in range(args.repeat):
            sets = ("paper", "random") if args.env_id == "MorphEntrance-v0" else ("random",)
            for which in sets:
                print(f"[bench] latency {form} / {solver}, {which} (run {k + 1}) ...",
                      file=sys.stderr, flush=True)
                rows.append(latency(form, solver, which, args.random, args.seed, args.env_id))
                print(latency_table(rows[-1:]).splitlines()[-1], file=sys.stderr, flush=True)
    print(f"predict() per step, wall clock (CPU time: the thread's); random episodes: "
          f"{args.env_id}, seeds {args.seed}..{args.seed + args.random - 1}")
    print(latency_table(rows))
    for r in rows:
        print(f"{r['set']}: passing runs {r['passing_steps']} steps, mean "
              f"{r['passing_mean_ms']:.2f} ms, p95 {r['passing_p95_ms']:.2f} ms")
    if args.json:
        write_json(args.json, rows, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
