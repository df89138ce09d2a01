"""Benchmark the NMPC backends on the same closed loop: ``python -m morph_gym.nmpc.bench``.

For each (formulation, solver) pair, in one run and one process: build the solver (compiling it
the first time, timed), build it again from the on-disk cache (the "cached start", timed), then
fly paper scenario 1 (``spherical``, or ``--scenario``) closed loop in the env and report the
per-solve time (mean / p95 / max), iterations, fallbacks, and the honest outcome (entrances passed,
wall contact, minimum clearance; flown on through wall contacts, as in
:mod:`morph_gym.nmpc.paper`). Single-threaded (``OMP_NUM_THREADS=1`` etc. are set before the
numerical libraries load). The expert's speed targets: mean <= 3 ms, p95 <= 5 ms, max <= 10 ms.

    python -m morph_gym.nmpc.bench [--pairs exact:ipopt paper:panoc ...] [--scenario spherical]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import gymnasium as gym  # noqa: E402

import morph_gym  # noqa: E402,F401

__all__ = ["main", "machine"]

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


def table(rows: list[dict]) -> str:
    """Markdown table of the results."""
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
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym.nmpc.bench",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", nargs="+", default=list(DEFAULT_PAIRS),
                    help="formulation:solver pairs (formulation exact|paper, solver "
                         "ipopt|fatrop|panoc|rti)")
    ap.add_argument("--scenario", default="spherical")
    ap.add_argument("--no-codegen", action="store_true", help="interpret the CasADi functions")
    ap.add_argument("--json", help="also write the rows to this JSON file")
    ap.add_argument("--fresh-cache", action="store_true",
                    help="compile into an empty temporary cache (measures first-compile times)")
    args = ap.parse_args(argv)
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
        print(table(rows[-1:]).splitlines()[-1], file=sys.stderr, flush=True)
    print(f"scenario: {args.scenario}; speed targets: mean <= 3 ms, p95 <= 5 ms, max <= 10 ms")
    print(table(rows))
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
