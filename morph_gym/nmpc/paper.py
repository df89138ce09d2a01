"""``morph-gym paper``: the paper's scenarios flown by the NMPC in the env, figures and a table.

Runs scenario 1 (``spherical``), scenario 2 from all three starts (``impassable-1/2/3``) and
scenario 3 (``rectangular``) with each requested formulation, judged by the env's honest checker;
saves, per scenario and formulation, the paper's figures (3-D path with the entrances, top view,
roll/pitch/thrust against time, distance to each entrance against time, ``r_front``/``r_rear``
against time with the opening width, plus the honest clearance) as
``docs/paper/<formulation>_<scenario>.png``, and prints a summary table (also written to
``docs/paper/summary.md``). Every run flies on through wall contacts (the env's
``sim.terminate_on_collision: false``; see :func:`run_scenario`), so that the table shows both
what the paper claims (entrances passed, width at each crossing) and what the honest checker finds
(wall contact, its first time, the minimum clearance)::

    python -m morph_gym.nmpc.paper [--formulation exact paper] [--out docs/paper]
    python -m morph_gym.nmpc.paper --random 20 --seed 0   # both formulations, random episodes
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import morph_gym  # noqa: F401  (registers the env ids)
from morph_gym.core import action_to_command
from morph_gym.rollout import rollout
from morph_gym.layout import A_ARMS, A_THRUST, ACTION_DIM, S_ATT, S_POS, STATE

__all__ = ["main", "run_scenario", "SCENARIOS", "positive_int", "non_negative_int"]

SCENARIOS = ("spherical", "impassable-1", "impassable-2", "impassable-3", "rectangular")

# What the tables count, said once: wall contact is info["collision"] (the runner flies on
# through it); a failure is info["failed"]: wall contact, ground contact or leaving the flight box.
LEGEND = ("wall contact: a step with `info[\"collision\"]` (the run flies on through it, "
          "`sim.terminate_on_collision: false`); failed: a step with `info[\"failed\"]` (wall "
          "contact, ground contact or leaving the flight box; the last two end the episode); "
          "success: `info[\"is_success\"]` at the last step (any wall contact voids it)")


def run_scenario(policy: Any, name: str, seed: int = 0, through_collisions: bool = True
                 ) -> dict[str, Any]:
    """Fly one paper scenario; the per-step log and the episode's summary.

    ``through_collisions``: fly on through wall contacts (the env's
    ``sim.terminate_on_collision: false``), so that a formulation is judged both by what the paper
    claims (passing the entrances) and by the honest checker (every contact is recorded; ground
    contact and leaving the flight box still end the episode). ``False``: the env's default, the
    first contact ends the episode.
    """
    over = {"sim": {"terminate_on_collision": False}} if through_collisions else None
    env = gym.make("MorphEntrancePaper-v0", scenario=name, overrides=over)
    cfg = env.unwrapped.cfg
    policy.reset_stats()
    log: dict[str, list] = {k: [] for k in ("t", "state", "command", "clearance", "width_front",
                                            "width_rear", "collision", "failed", "passed")}

    def record(t, info, cmd):
        log["t"].append(t)
        log["state"].append(env.unwrapped.state)
        log["command"].append(cmd)
        for k in ("clearance", "width_front", "width_rear", "collision", "failed"):
            log[k].append(float(info[k]))
        log["passed"].append(int(info["entrances_passed"]))

    times = {"goal": math.nan, "hit": math.nan}
    info: dict[str, Any] = {}        # the last step's

    def on_step(step) -> None:
        info.update(step.info)
        t = (step.t + 1) * cfg.sim.dt
        record(t, info, action_to_command(step.action, cfg)[:A_ARMS])
        if info["collision"] and math.isnan(times["hit"]):
            times["hit"] = t
        if step.terminated and not (info["ground_contact"] or info["out_of_bounds"]) \
                and info["entrances_passed"] == len(env.unwrapped.scenario.entrances):
            times["goal"] = t        # the final goal ends the episode, contact or not

    hover = action_to_command(np.zeros(ACTION_DIM), cfg)[:A_ARMS]
    rollout(env, policy, seed, on_reset=lambda obs, info: record(0.0, info, hover),
            on_step=on_step)
    t_goal, t_hit = times["goal"], times["hit"]
    sc = env.unwrapped.scenario
    env.close()
    S = np.asarray(log["state"])
    st = policy.stats
    x = S[:, S_POS]
    wmax = np.maximum(np.asarray(log["width_front"]), np.asarray(log["width_rear"]))
    widths = []      # width at the crossing: centre within the slab widened by one sample
    step = max(float(np.abs(np.diff(x)).max()) if x.size > 1 else 0.0, 1e-3)
    for e in sc.entrances:
        near = np.abs(x - e.center[0]) <= 0.5 * e.thickness + step
        widths.append(float(wmax[near].max()) if near.any() else math.nan)
    dists = [np.linalg.norm(S[:, STATE["position"]] - np.asarray(e.center), axis=1)
             for e in sc.entrances]
    summary = {
        "scenario": name, "formulation": policy.cfg.formulation, "solver": policy.backend.name,
        "passed": int(info["entrances_passed"]), "entrances": len(sc.entrances),
        "success": bool(info["is_success"]),
        "wall_contact": bool(max(log["collision"]) > 0), "failed": bool(max(log["failed"]) > 0),
        "ground_contact": bool(info["ground_contact"]), "out_of_bounds": bool(info["out_of_bounds"]),
        "min_clearance": float(np.min(log["clearance"])),
        "width_at_entrance": widths, "opening": [e.opening_width for e in sc.entrances],
        "min_distance_to_entrance": [float(d.min()) for d in dists],
        "time_to_goal": t_goal, "held": bool(info["held"]), "first_wall_contact": t_hit,
        "solve_ms_mean": st["solve_ms_mean"], "solve_ms_p95": st["solve_ms_p95"],
        "solve_ms_max": st["solve_ms_max"], "fallbacks": st["fallbacks"],
    }
    return {"log": {k: np.asarray(v) for k, v in log.items()}, "summary": summary,
            "scenario": sc, "dists": dists}


def compare_random(formulations: list[str], episodes: int, seed: int,
                   solver: str | None = None) -> list[dict[str, Any]]:
    """Both formulations on the same seeded random ``MorphEntrance-v0`` episodes (honest checker).

    Returns one row per formulation: successes and failures (``info["failed"]``: wall contact,
    ground contact or leaving the flight box; the env's default ends the episode at the first) on
    passable and impassable episodes separately, the minimum clearance, and the solve times.
    """
    from morph_gym.nmpc import NMPCPolicy

    rows = []
    for form in formulations:
        env = gym.make("MorphEntrance-v0")
        over = {"solver": solver} if solver else {}
        policy = NMPCPolicy.from_config(form, env, verbose=False, **over)
        policy.reset_stats()
        res = {True: [], False: []}
        for ep in range(episodes):
            obs, info = env.reset(seed=seed + ep)
            policy.reset()
            passable = bool(env.unwrapped.scenario.passable(env.unwrapped.cfg.vehicle,
                                                            env.unwrapped.cfg.limits))
            min_clear, failed = math.inf, False
            while True:
                a, _ = policy.predict(obs, deterministic=True)
                obs, _, term, trunc, info = env.step(a)
                min_clear = min(min_clear, info["clearance"])
                failed |= bool(info["failed"])
                if term or trunc:
                    break
            res[passable].append((bool(info["is_success"]), failed, min_clear))
            print(f"[compare] {form} episode {ep} (seed {seed + ep}, passable {passable}): "
                  f"success {info['is_success']}, failed {failed}, min clearance "
                  f"{min_clear:.3f}", file=sys.stderr, flush=True)
        env.close()
        st = policy.stats
        row = {"formulation": form, "solver": policy.backend.name, "episodes": episodes,
               "seed": seed, "solve_ms_mean": st["solve_ms_mean"],
               "solve_ms_p95": st["solve_ms_p95"], "solve_ms_max": st["solve_ms_max"],
               "fallbacks": st["fallbacks"]}
        for key, name in ((True, "passable"), (False, "impassable")):
            r = res[key]
            row[f"{name}_episodes"] = len(r)
            row[f"{name}_success"] = sum(x[0] for x in r)
            row[f"{name}_failures"] = sum(x[1] for x in r)
            row[f"{name}_min_clearance"] = min((x[2] for x in r), default=math.nan)
        rows.append(row)
    return rows


def compare_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of :func:`compare_random` (a failure is ``info["failed"]``: wall contact,
    ground contact or leaving the flight box)."""
    out = ["| formulation | solver | passable: success / failures / episodes | impassable: safe "
           "stops / failures / episodes | min clearance [cm] | solve mean / p95 / max [ms] "
           "| fallbacks |", "|" + "---|" * 7]
    for r in rows:
        mc = min(r["passable_min_clearance"], r["impassable_min_clearance"]) \
            if r["impassable_episodes"] else r["passable_min_clearance"]
        out.append(f"| {r['formulation']} | {r['solver']} | {r['passable_success']} / "
                   f"{r['passable_failures']} / {r['passable_episodes']} | "
                   f"{r['impassable_success']} / {r['impassable_failures']} / "
                   f"{r['impassable_episodes']} | {_fmt(mc, 100)} | {_fmt(r['solve_ms_mean'])} / "
                   f"{_fmt(r['solve_ms_p95'])} / {_fmt(r['solve_ms_max'])} | {r['fallbacks']} |")
    out.append("")
    out.append("failure: a step with `info[\"failed\"]` (wall contact, ground contact or leaving "
               "the flight box; it ends the episode)")
    return "\n".join(out)


def _opening_outline(e, n: int = 100):
    if e.type == "cylinder":
        a = np.linspace(0, 2 * np.pi, n)
        return e.center[1] + e.radius * np.cos(a), e.center[2] + e.radius * np.sin(a)
    hw, hh = 0.5 * e.width, 0.5 * e.height
    y = e.center[1] + np.array([-hw, hw, hw, -hw, -hw])
    z = e.center[2] + np.array([-hh, -hh, hh, hh, -hh])
    return y, z


def plot_run(run: dict[str, Any], path: Path) -> None:
    """The paper's five figures for one run, as panels of one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log, sc, s = run["log"], run["scenario"], run["summary"]
    S, t, C = log["state"], log["t"], log["command"]
    px, py, pz = (S[:, S_POS + i] for i in range(3))
    fig = plt.figure(figsize=(16, 9))
    title = (f"{s['scenario']} - {s['formulation']} formulation ({s['solver']}): passed "
             f"{s['passed']}/{s['entrances']}, wall contact {s['wall_contact']}, "
             f"min clearance {s['min_clearance'] * 100:.1f} cm")
    fig.suptitle(title)
    ax = fig.add_subplot(2, 3, 1, projection="3d")
    ax.plot(px, py, pz, "b-", label="path")
    for e in sc.entrances:
        y, z = _opening_outline(e)
        ax.plot(np.full_like(y, e.center[0]), y, z, "r-")
    g = np.asarray(sc.goals)
    ax.scatter(g[:, 0], g[:, 1], g[:, 2], c="g", marker="*", s=80, label="goals")
    ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.set_zlabel("z [m]")
    ax.set_title("3-D path and entrances")
    ax = fig.add_subplot(2, 3, 2)
    ax.plot(px, py, "b-")
    for e in sc.entrances:
        half = 0.5 * e.opening_width
        for lo, hi in ((e.center[1] + half, e.center[1] + 2.0), (e.center[1] - 2.0,
                                                                  e.center[1] - half)):
            ax.fill_between([e.x_front, e.x_back], lo, hi, color="0.4")
    ax.plot(g[:, 0], g[:, 1], "g*", ms=10)
    ax.set_ylim(py.min() - 0.8, py.max() + 0.8)
    ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]")
    ax.set_title("top view (wall cut at z of centre)")
    ax = fig.add_subplot(2, 3, 3)
    ax.plot(t, S[:, S_ATT], label="roll phi")
    ax.plot(t, S[:, S_ATT + 1], label="pitch theta")
    ax.set_xlabel("t [s]"), ax.set_ylabel("rad"), ax.legend(loc="upper left")
    ax2 = ax.twinx()
    ax2.plot(t, C[:, A_THRUST], "k--", lw=0.8, label="thrust T")
    ax2.set_ylabel("T [m/s^2]"), ax.set_title("roll, pitch, thrust")
    ax = fig.add_subplot(2, 3, 4)
    for i, d in enumerate(run["dists"]):
        ax.plot(t, d, label=f"entrance {i + 1}")
    ax.set_xlabel("t [s]"), ax.set_ylabel("m"), ax.legend(), ax.set_title("distance to entrances")
    ax = fig.add_subplot(2, 3, 5)
    ax.plot(t, log["width_front"], label="r_front")
    ax.plot(t, log["width_rear"], "--", label="r_rear")
    for i, e in enumerate(sc.entrances):
        ax.axhline(e.opening_width, color=f"C{i + 2}", ls=":", label=f"opening {i + 1}")
    ax.set_xlabel("t [s]"), ax.set_ylabel("m"), ax.legend(), ax.set_title("vehicle width")
    ax = fig.add_subplot(2, 3, 6)
    ax.plot(t, log["clearance"])
    ax.axhline(0.0, color="r", lw=0.8)
    ax.set_ylim(-0.05, 0.3)
    ax.set_xlabel("t [s]"), ax.set_ylabel("m"), ax.set_title("clearance to the walls (honest)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _fmt(x: float, scale: float = 1.0, nd: int = 1) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x * scale:.{nd}f}"


def table(rows: list[dict[str, Any]]) -> str:
    """The summary table as Markdown, with :data:`LEGEND` below it."""
    head = ("| scenario | formulation | solver | passed | success | wall contact | failed "
            "| min clearance [cm] | width at crossing / opening [m] | min dist to entrance [m] "
            "| time to goal [s] | first wall contact [s] | solve mean / p95 / max [ms] "
            "| fallbacks |")
    out = [head, "|" + "---|" * 14]
    for r in rows:
        w = ", ".join(f"{a:.3f}/{b:.2f}" for a, b in zip(r["width_at_entrance"], r["opening"]))
        d = ", ".join(f"{v:.2f}" for v in r["min_distance_to_entrance"])
        out.append(f"| {r['scenario']} | {r['formulation']} | {r['solver']} | "
                   f"{r['passed']}/{r['entrances']} | {r['success']} | {r['wall_contact']} | "
                   f"{r['failed']} | {_fmt(r['min_clearance'], 100)} | {w} | {d} | "
                   f"{_fmt(r['time_to_goal'], 1, 2)} | "
                   f"{_fmt(r['first_wall_contact'], 1, 2)} | "
                   f"{_fmt(r['solve_ms_mean'])} / {_fmt(r['solve_ms_p95'])} / "
                   f"{_fmt(r['solve_ms_max'])} | {r['fallbacks']} |")
    return "\n".join([*out, "", LEGEND])


def _write_table(out: Path, stem: str, text: str, rows: list) -> None:
    """Print a Markdown table and save it with its rows as ``stem.md`` / ``stem.json``."""
    print(text)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{stem}.md").write_text(text + "\n")
    (out / f"{stem}.json").write_text(json.dumps(rows, indent=1, default=float) + "\n")


def _integer(text: str, low: int, what: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if n < low:
        raise argparse.ArgumentTypeError(f"expected {what}, got {n}")
    return n


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (a count of episodes, runs ...)."""
    return _integer(text, 1, "a positive integer")


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0 (a seed)."""
    return _integer(text, 0, "a non-negative integer")


def main(argv: list[str] | None = None) -> int:
    """Run the paper scenarios, save the figures, print the summary table; 0 on success."""
    ap = argparse.ArgumentParser(prog="morph-gym paper", description=__doc__.splitlines()[0])
    ap.add_argument("--formulation", nargs="+", default=["exact", "paper"],
                    choices=["exact", "paper"])
    ap.add_argument("--solver", default=None, help="override the configs' backend")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    ap.add_argument("--out", default="docs/paper", help="figure directory")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--random", type=positive_int, default=None, metavar="N",
                    help="instead: compare the formulations on N (>= 1) seeded random episodes")
    ap.add_argument("--seed", type=non_negative_int, default=0,
                    help="first seed of --random (>= 0)")
    args = ap.parse_args(argv)
    from morph_gym.nmpc import NMPCPolicy

    out = Path(args.out)
    if args.random is not None:
        rows = compare_random(args.formulation, args.random, args.seed, args.solver)
        _write_table(out, "random", compare_table(rows), rows)
        return 0
    rows = []
    env = gym.make("MorphEntrancePaper-v0")
    for form in args.formulation:
        over = {"solver": args.solver} if args.solver else {}
        t0 = time.perf_counter()
        policy = NMPCPolicy.from_config(form, env, **over)
        print(f"[paper] {form}: solver {policy.backend.name} ready in "
              f"{time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
        for name in args.scenarios:
            run = run_scenario(policy, name)
            r = run["summary"]
            rows.append(r)
            print(f"[paper] {form} {name}: passed {r['passed']}/{r['entrances']}, success "
                  f"{r['success']}, wall contact {r['wall_contact']}, failed {r['failed']}, "
                  f"min clearance {r['min_clearance']:.4f} m", file=sys.stderr, flush=True)
            if not args.no_figures:
                plot_run(run, out / f"{form}_{name}.png")
    env.close()
    _write_table(out, "summary", table(rows), rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
