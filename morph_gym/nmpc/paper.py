"""``morph-gym paper``: the paper's scenarios flown by the NMPC in the env, figures and tables.

Runs scenario 1 (``spherical``), scenario 2 from all three starts (``impassable-1/2/3``) and
scenario 3 (``rectangular``) with each requested formulation in ``MorphEntrancePaper-v0`` (the
paper's sequential goals), judged by the env's honest checker; saves, per scenario and
formulation, the paper's figures (3-D path with the entrances, top view, roll and pitch, thrust,
distance to each entrance, ``r_front``/``r_rear`` with the opening width, plus the honest
clearance) with the paper's own digitised curves drawn over ours (``paper_curves``) as
``docs/paper/<formulation>_<scenario>.png``, and prints two tables, also written to
``docs/paper/summary.md``: ours against the paper's curves (closest approaches, width and
attitude RMS, final distances, thrust range, the targets of :data:`TARGETS`) and the honest
checker's findings. Every run flies on through wall contacts (the env's
``sim.terminate_on_collision: false``; see :func:`run_scenario`), so that the table shows both
what the paper claims (entrances passed, width at each crossing) and what the honest checker finds
(wall contact, its first time, the minimum clearance)::

    python -m morph_gym.nmpc.paper [--formulation exact paper] [--out docs/paper]
    python -m morph_gym.nmpc.paper --random 20 --seed 0   # both formulations, random episodes
"""

from __future__ import annotations

import argparse
import copy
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
from morph_gym.files import atomic_path, write_json, write_text

__all__ = ["main", "run_scenario", "SCENARIOS", "positive_int", "non_negative_int", "paper_curves",
           "paper_comparison", "paper_targets", "comparison_table", "targets_table", "TARGETS"]

SCENARIOS = ("spherical", "impassable-1", "impassable-2", "impassable-3", "rectangular")

# What the tables count, said once: wall contact is info["collision"] (the runner flies on
# through it); a failure is info["failed"]: wall contact, ground contact or leaving the flight box.
LEGEND = ("wall contact: a step with `info[\"collision\"]` (the run flies on through it, "
          "`sim.terminate_on_collision: false`); failed: a step with `info[\"failed\"]` (wall "
          "contact, ground contact or leaving the flight box; the last two end the episode); "
          "success: `info[\"is_success\"]` at the last step (any wall contact voids it)")


def run_scenario(policy: Any, name: str, seed: int = 0, through_collisions: bool = True,
                 overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Fly one paper scenario; the per-step log and the episode's summary.

    ``through_collisions``: fly on through wall contacts (the env's
    ``sim.terminate_on_collision: false``), so that a formulation is judged both by what the paper
    claims (passing the entrances) and by the honest checker (every contact is recorded; ground
    contact and leaving the flight box still end the episode). ``False``: the env's default, the
    first contact ends the episode. ``overrides``: further env config overrides (merged under
    that one).
    """
    over = copy.deepcopy(dict(overrides or {}))
    if through_collisions:
        over.setdefault("sim", {})["terminate_on_collision"] = False
    env = gym.make("MorphEntrancePaper-v0", scenario=name, overrides=over or None)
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


def _curve_files():
    from importlib import resources

    return resources.files("morph_gym.nmpc").joinpath("paper_curves")


def paper_curves(scenario: str) -> dict[str, np.ndarray]:
    """The paper's digitised series of one scenario (``morph_gym/nmpc/paper_curves``, see its
    README): series name (``path``, ``distance_1``, ``r_front``, ``thrust`` ...) -> array, time
    series as ``(n, 2)`` rows ``t, value``, paths as ``(n, 3)``. The three impassable runs share
    one width trace. ``ValueError`` for a scenario the paper has no figure of."""
    name = "impassable-1" if scenario == "impassable" else scenario
    if name not in SCENARIOS:
        raise ValueError(f"scenario: the paper has no figure of {scenario!r} (expected one of "
                         f"{list(SCENARIOS)})")
    out = {}
    for f in _curve_files().iterdir():
        stem, _, series = f.name.removesuffix(".csv").partition("__")
        if f.name.endswith(".csv") and (stem == name or (stem == "impassable"
                                                         and name.startswith("impassable"))):
            out[series] = np.loadtxt(f.open(), delimiter=",", ndmin=2)
    return out


def paper_comparison(run: dict[str, Any]) -> dict[str, Any]:
    """One run of :func:`run_scenario` against the paper's curves of its scenario.

    Per entrance, the closest approach (time and distance of the centre to the entrance centre),
    ours and the paper's; the RMS of ``r_front`` / ``r_rear`` (and of roll and pitch where the
    paper plots them) against the paper's trace, over the paper's samples up to the end of our
    run (both sampled every 0.05 s, so no interpolation is involved); the final distance to the
    entrance and the arm angles' largest departure from X (the impassable stop); the thrust
    range, ours (commands) and the paper's.
    """
    s, log = run["summary"], run["log"]
    curves = paper_curves(s["scenario"])
    t = log["t"]
    out: dict[str, Any] = {"closest": [], "span": float(t[-1])}
    for k, d in enumerate(run["dists"]):
        pc = curves[f"distance_{k + 1}"]
        i, j = int(np.argmin(d)), int(np.argmin(pc[:, 1]))
        out["closest"].append({"t": float(t[i]), "d": float(d[i]), "paper_t": float(pc[j, 0]),
                               "paper_d": float(pc[j, 1]), "final": float(d[-1]),
                               "paper_final": float(pc[-1, 1])})
    S = log["state"]
    ours = {"r_front": log["width_front"], "r_rear": log["width_rear"],
            "roll": S[:, S_ATT], "pitch": S[:, S_ATT + 1]}
    for key, series in ours.items():
        if key not in curves:
            continue
        pc = curves[key]
        keep = pc[:, 0] <= t[-1] + 1e-9
        mine = np.interp(pc[keep, 0], t, series)
        out[f"rms_{key}"] = float(np.sqrt(np.mean((mine - pc[keep, 1]) ** 2)))
    arms = S[-1, STATE["arms"]]
    out["final_arm_offset"] = float(np.max(np.abs(arms - math.pi / 4)))
    thrust = log["command"][1:, A_THRUST]           # row 0 is the hover placeholder at reset
    out["thrust"] = [float(thrust.min()), float(thrust.max())]
    if "thrust" in curves:
        out["paper_thrust"] = [float(curves["thrust"][:, 1].min()),
                               float(curves["thrust"][:, 1].max())]
    return out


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


def plot_run(run: dict[str, Any], path: Path, comparison: dict[str, Any] | None = None) -> None:
    """The paper's figures for one run, as panels of one PNG, with the paper's own curves of the
    scenario (:func:`paper_curves`, black, dashed) drawn over ours: 3-D path and top view, roll
    and pitch, thrust, distance to each entrance, r_front / r_rear, and the honest clearance
    (which the paper does not plot); the last panel lists :func:`paper_comparison`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log, sc, s = run["log"], run["scenario"], run["summary"]
    S, t, C = log["state"], log["t"], log["command"]
    px, py, pz = (S[:, S_POS + i] for i in range(3))
    paper = paper_curves(s["scenario"])
    cmp_ = comparison if comparison is not None else paper_comparison(run)
    ref = {"color": "k", "ls": "--", "lw": 1.0}
    fig = plt.figure(figsize=(20, 9))
    fig.suptitle(f"{s['scenario']} - {s['formulation']} formulation ({s['solver']}): passed "
                 f"{s['passed']}/{s['entrances']}, wall contact {s['wall_contact']}, "
                 f"min clearance {s['min_clearance'] * 100:.1f} cm  (black dashed: the paper)")
    ax = fig.add_subplot(2, 4, 1, projection="3d")
    ax.plot(px, py, pz, "b-", label="ours")
    pp = paper["path"]
    ax.plot(pp[:, 0], pp[:, 1], pp[:, 2], label="paper", **ref)
    for e in sc.entrances:
        y, z = _opening_outline(e)
        ax.plot(np.full_like(y, e.center[0]), y, z, "r-")
    g = np.asarray(sc.goals)
    ax.scatter(g[:, 0], g[:, 1], g[:, 2], c="g", marker="*", s=80, label="goals")
    ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.set_zlabel("z [m]")
    ax.set_title("3-D path and entrances"), ax.legend(loc="upper left", fontsize=8)
    ax = fig.add_subplot(2, 4, 2)
    ax.plot(px, py, "b-")
    ax.plot(pp[:, 0], pp[:, 1], **ref)
    for e in sc.entrances:
        half = 0.5 * e.opening_width
        for lo, hi in ((e.center[1] + half, e.center[1] + 2.0), (e.center[1] - 2.0,
                                                                  e.center[1] - half)):
            ax.fill_between([e.x_front, e.x_back], lo, hi, color="0.4")
    ax.plot(g[:, 0], g[:, 1], "g*", ms=10)
    ax.set_ylim(py.min() - 0.8, py.max() + 0.8)
    ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]")
    ax.set_title("top view (wall cut at z of centre)")
    ax = fig.add_subplot(2, 4, 3)
    ax.plot(t, S[:, S_ATT], "C0", label="roll phi")
    ax.plot(t, S[:, S_ATT + 1], "C1", label="pitch theta")
    for key, col in (("roll", "C0"), ("pitch", "C1")):
        if key in paper:
            ax.plot(paper[key][:, 0], paper[key][:, 1], color=col, ls="--", lw=1.0,
                    label=f"paper {key}")
    ax.set_xlabel("t [s]"), ax.set_ylabel("rad"), ax.legend(fontsize=8)
    ax.set_title("roll, pitch" + ("" if "roll" in paper else " (the paper plots them only "
                                                             "for the spherical run)"),
                 fontsize=10)
    ax = fig.add_subplot(2, 4, 4)
    ax.plot(t[1:], C[1:, A_THRUST], "b-", label="ours (command)")
    if "thrust" in paper:
        ax.plot(paper["thrust"][:, 0], paper["thrust"][:, 1], label="paper", **ref)
    ax.set_xlabel("t [s]"), ax.set_ylabel("T [m/s^2]"), ax.legend(fontsize=8)
    ax.set_title("thrust")
    ax = fig.add_subplot(2, 4, 5)
    for i, d in enumerate(run["dists"]):
        ax.plot(t, d, f"C{i}", label=f"entrance {i + 1}")
        pd = paper.get(f"distance_{i + 1}")
        if pd is not None:
            ax.plot(pd[:, 0], pd[:, 1], color=f"C{i}", ls="--", lw=1.0,
                    label=f"paper, entrance {i + 1}")
    ax.set_xlabel("t [s]"), ax.set_ylabel("m"), ax.legend(fontsize=8)
    ax.set_title("distance of the centre to the entrance centres")
    ax = fig.add_subplot(2, 4, 6)
    ax.plot(t, log["width_front"], "C0", label="r_front")
    ax.plot(t, log["width_rear"], "C1", lw=0.8, label="r_rear")
    ax.plot(paper["r_front"][:, 0], paper["r_front"][:, 1], label="paper r_front", **ref)
    ax.plot(paper["r_rear"][:, 0], paper["r_rear"][:, 1], color="0.5", ls=":", lw=1.0,
            label="paper r_rear")
    for i, e in enumerate(sc.entrances):
        ax.axhline(e.opening_width, color=f"C{i + 2}", ls=":", label=f"opening {i + 1}")
    ax.set_xlabel("t [s]"), ax.set_ylabel("m"), ax.legend(fontsize=8), ax.set_title("vehicle width")
    ax = fig.add_subplot(2, 4, 7)
    ax.plot(t, log["clearance"])
    ax.axhline(0.0, color="r", lw=0.8)
    ax.set_ylim(-0.05, 0.3)
    ax.set_xlabel("t [s]"), ax.set_ylabel("m"), ax.set_title("clearance to the walls (honest)")
    ax = fig.add_subplot(2, 4, 8)
    ax.axis("off")
    ax.text(0.0, 1.0, comparison_text(cmp_), va="top", family="monospace", fontsize=9,
            transform=ax.transAxes)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)


def comparison_text(c: dict[str, Any]) -> str:
    """:func:`paper_comparison` as a few lines of text (ours / the paper's)."""
    lines = ["ours / paper"]
    for k, e in enumerate(c["closest"]):
        lines.append(f"entrance {k + 1}: closest {e['t']:.2f} / {e['paper_t']:.2f} s, "
                     f"{e['d']:.3f} / {e['paper_d']:.2f} m")
        lines.append(f"  final distance {e['final']:.3f} / {e['paper_final']:.2f} m")
    lines.append(f"width RMS vs paper: front {c['rms_r_front']:.3f} m, rear "
                 f"{c['rms_r_rear']:.3f} m (to {c['span']:.2f} s)")
    if "rms_roll" in c:
        lines.append(f"roll / pitch RMS vs paper: {c['rms_roll']:.3f} / {c['rms_pitch']:.3f} rad")
    th = f"thrust {c['thrust'][0]:.2f}-{c['thrust'][1]:.2f}"
    if "paper_thrust" in c:
        th += f" / {c['paper_thrust'][0]:.2f}-{c['paper_thrust'][1]:.2f}"
    lines.append(th + " m/s^2")
    lines.append(f"final arms: {c['final_arm_offset']:.3f} rad from X")
    return "\n".join(lines)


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


# The reproduction's targets against the paper's curves (docs/paper/summary.md): closest
# approaches within 0.3 s of the paper's in the passable scenarios, front-width RMS within 0.05 m,
# impassable stops 0.30-0.32 m from the entrance centre with the arms in X.
TARGETS = {"closest_s": 0.3, "rms_r_front": 0.05, "stop": (0.30, 0.32), "stop_arms_x": 0.01}


def paper_targets(row: dict[str, Any]) -> dict[str, tuple[float, str, bool]]:
    """The targets of one summary row (with its ``"paper"`` comparison): name -> (measured value,
    target, met). Passable scenarios: each entrance's closest-approach time error and the
    front-width RMS; impassable ones: the final distance to the entrance centre and the arms'
    departure from X there."""
    c = row["paper"]
    out: dict[str, tuple[float, str, bool]] = {}
    if row["scenario"].startswith("impassable"):
        lo, hi = TARGETS["stop"]
        d = c["closest"][0]["final"]
        # at the resolution of the paper's figure (0.01 m)
        out["stop distance [m]"] = (d, f"{lo:.2f}-{hi:.2f}", lo <= round(d, 2) <= hi)
        arms = c["final_arm_offset"]
        out["arms from X at the stop [rad]"] = (arms, f"<= {TARGETS['stop_arms_x']}",
                                                arms <= TARGETS["stop_arms_x"])
        return out
    for k, e in enumerate(c["closest"]):
        err = abs(e["t"] - e["paper_t"])
        out[f"entrance {k + 1} closest approach error [s]"] = (
            err, f"<= {TARGETS['closest_s']}", err <= TARGETS["closest_s"] + 1e-9)
    rms = c["rms_r_front"]
    out["r_front RMS [m]"] = (rms, f"<= {TARGETS['rms_r_front']}", rms <= TARGETS["rms_r_front"])
    return out


def comparison_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of every row's :func:`paper_comparison` (ours / the paper's)."""
    out = ["| scenario | formulation | solver | closest approach [s] | min distance [m] | final "
           "distance [m] | r_front / r_rear RMS [m] | roll / pitch RMS [rad] | thrust [m/s^2] "
           "| targets met |", "|" + "---|" * 10]
    for r in rows:
        c = r["paper"]
        cl = ", ".join(f"{e['t']:.2f} / {e['paper_t']:.2f}" for e in c["closest"])
        dm = ", ".join(f"{e['d']:.3f} / {e['paper_d']:.2f}" for e in c["closest"])
        fin = ", ".join(f"{e['final']:.3f} / {e['paper_final']:.2f}" for e in c["closest"])
        att = (f"{c['rms_roll']:.3f} / {c['rms_pitch']:.3f}" if "rms_roll" in c else "-")
        th = f"{c['thrust'][0]:.2f}-{c['thrust'][1]:.2f}"
        if "paper_thrust" in c:
            th += f" / {c['paper_thrust'][0]:.2f}-{c['paper_thrust'][1]:.2f}"
        met = paper_targets(r)
        out.append(f"| {r['scenario']} | {r['formulation']} | {r['solver']} | {cl} | {dm} | "
                   f"{fin} | {c['rms_r_front']:.3f} / {c['rms_r_rear']:.3f} | {att} | {th} | "
                   f"{sum(m[2] for m in met.values())}/{len(met)} |")
    out.append("")
    out.append("ours / the paper's (its digitised curves, `morph_gym/nmpc/paper_curves`); closest "
               "approach: time and distance of the minimum of the centre's distance to each "
               "entrance centre; RMS over the paper's samples (every 0.05 s) up to the end of our "
               "run; thrust: the commanded range (the paper plots it for the spherical run only); "
               "targets: `morph_gym.nmpc.paper.TARGETS`")
    return "\n".join(out)


def targets_table(rows: list[dict[str, Any]]) -> str:
    """Markdown table of :func:`paper_targets` for the paper formulation's rows (the exact
    expert, with its own margins and hold point, is not meant to match the paper): measured
    value, target, met or missed."""
    out = ["| scenario | formulation | solver | target | measured | met |", "|" + "---|" * 6]
    for r in (r for r in rows if r["formulation"] == "paper"):
        for name, (value, target, met) in paper_targets(r).items():
            out.append(f"| {r['scenario']} | {r['formulation']} | {r['solver']} | {name} "
                       f"{target} | {value:.3f} | {'met' if met else '**missed**'} |")
    return "\n".join(out)


def _write_table(out: Path | None, stem: str, text: str, rows: list) -> None:
    """Print a Markdown table and, with an ``out`` folder, save it with its rows as
    ``stem.md`` / ``stem.json``."""
    print(text)
    if out is None:
        return
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / f"{stem}.md", text + "\n")
    write_json(out / f"{stem}.json", rows, indent=1, default=float)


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
    ap.add_argument("--out", default=None,
                    help="write the tables (and figures) here, e.g. docs/paper (default: print "
                         "the tables only)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--random", type=positive_int, default=None, metavar="N",
                    help="instead: compare the formulations on N (>= 1) seeded random episodes")
    ap.add_argument("--seed", type=non_negative_int, default=0,
                    help="first seed of --random (>= 0)")
    args = ap.parse_args(argv)
    from morph_gym.nmpc import NMPCPolicy

    out = None if args.out is None else Path(args.out)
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
            r["paper"] = paper_comparison(run)
            rows.append(r)
            print(f"[paper] {form} {name}: passed {r['passed']}/{r['entrances']}, success "
                  f"{r['success']}, wall contact {r['wall_contact']}, failed {r['failed']}, "
                  f"min clearance {r['min_clearance']:.4f} m", file=sys.stderr, flush=True)
            if out is not None and not args.no_figures:
                plot_run(run, out / f"{form}_{name}.png", r["paper"])
    env.close()
    from morph_gym.system import machine_description

    cmd = "morph-gym paper " + " ".join(argv if argv is not None else sys.argv[1:])
    text = "\n\n".join([
        f"Made by `{cmd.strip()}` on {machine_description()}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        "Against the paper's curves:", comparison_table(rows),
        "Targets (why the missed ones are missed: docs/nmpc.md, \"The paper's figures\"):",
        targets_table(rows),
        "Judged by the env's collision check:", table(rows)])
    _write_table(out, "summary", text, rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
