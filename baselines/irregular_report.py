"""The irregular task's report: success against clearance ratio with 95 % intervals, the share of
episodes flown with asymmetric arms, and the opening only asymmetric arms pass
(docs/results/irregular/README.md).

    python -m morph_gym_baselines.irregular_report --episodes 200 --seed 10000 \\
        --out docs/results/irregular [--student dagger:checkpoints/dagger_irregular]

Per controller, every held-out episode ``seed + k`` of ``MorphEntranceIrregular-v0`` is flown
once (:func:`morph_gym.rollout.rollout`); its clearance ratio is the smallest of its openings'
(the passability search's, as ``info["clearance_ratio"]``), and it counts as *asymmetric* when, while
the vehicle is within ``NEAR`` m of an opening's centre, two servo angles differed by more than
``ASYMMETRY`` rad. ``asymmetric_only`` flies the constructed opening of
``tests/test_passability.py`` with the expert, records its widths and servo angles against time,
and checks that straight flights along the search's witness with X, H and every symmetric servo
angle of a grid collide while the witness's own configuration passes.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.arms import H_ANGLE, N_POINTS, X_ANGLE
from morph_gym.collision import sweep_clearance
from morph_gym.dynamics import vehicle_param_vector
from morph_gym.entrances import N_ECOLS, Entrance, Scenario, pack_entrances
from morph_gym.evaluate import make_policy, wilson
from morph_gym.params import EnvConfig
from morph_gym.passability import W_A, W_B, W_OFFSET, W_PITCH, W_ROLL
from morph_gym.rollout import rollout
from morph_gym.files import atomic_path, write_json

__all__ = ["fly_report", "ratio_table", "straight_clearance", "asymmetric_only", "ASYMMETRIC_T",
           "BINS", "NEAR", "ASYMMETRY"]

ENV_ID = "MorphEntranceIrregular-v0"
NEAR = 1.0                 # m from an opening's centre
ASYMMETRY = 0.2            # rad between two servo angles
BINS = ((0.0, 1.0), (1.0, 1.1), (1.1, 1.2), (1.2, 1.35), (1.35, 1.6), (1.6, math.inf))

# A wide T (bar 1.61 x 0.37 m over a 0.38 m stem) in a 0.30 m wall turned by 0.40 rad of yaw and
# 1.05 (60 degrees) of pitch: crossing level along the wall's normal (a dive), the shadows of the
# left arms spread sideways fall into the bar, those of the right arms into the stem. Only arms
# folded differently fit; the best symmetric configuration leaves a clearance ratio of 0.94.
ASYMMETRIC_T = {
    "type": "polygon", "center": [2.5, 0.0, 2.0], "thickness": 0.2965,
    "orientation": {"yaw": 0.3959, "pitch": 1.047},
    "vertices": [[-0.8039, 0.3613], [-0.8039, -0.0054], [-0.1881, -0.0054], [-0.1881, -0.3613],
                 [0.1881, -0.3613], [0.1881, -0.0054], [0.8039, -0.0054], [0.8039, 0.3613]]}


def fly_report(policy: Any, env: gym.Env, episodes: int, seed: int) -> list[dict[str, Any]]:
    """One row per episode: passable, success, collision, the smallest clearance ratio of its
    openings, and whether the arms were asymmetric near an opening."""
    rows = []
    base = env.unwrapped
    for k in range(episodes):
        ratios: list[float] = []
        asym = [False]

        def on_reset(obs, info, ratios=ratios):
            ratios.extend(e.clearance_ratio(base.cfg.vehicle, base.cfg.limits)
                          for e in base.scenario.entrances)

        def on_step(step, asym=asym):
            info = step.info
            arms = base.state[8:12]
            if info["distance_to_entrance"] < NEAR and np.ptp(arms) > ASYMMETRY:
                asym[0] = True

        r = rollout(env, policy, seed + k, on_reset=on_reset, on_step=on_step)
        rows.append({"seed": seed + k, "passable": bool(r.passable), "success": bool(r.success),
                     "collision": bool(r.collision), "ratio": float(min(ratios)),
                     "asymmetric": bool(asym[0])})
    return rows


def ratio_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Success (passable: reached the goal; impassable: safe stop) per clearance-ratio bin, with
    Wilson 95 % intervals; an episode's ratio is its smallest opening's."""
    out = []
    for lo, hi in BINS:
        sel = [r for r in rows if lo < r["ratio"] <= hi]
        k = sum(r["success"] for r in sel)
        ci = wilson(k, len(sel)) if sel else (math.nan, math.nan)
        out.append({"bin": [lo, hi], "episodes": len(sel), "success": k,
                    "rate": k / len(sel) if sel else math.nan, "ci95": list(ci),
                    "collisions": sum(r["collision"] for r in sel)})
    return out


def straight_clearance(cfg: EnvConfig, entrance: dict[str, Any], witness: np.ndarray,
                       arms: np.ndarray, span: float = 1.2, steps: int = 48) -> float:
    """Least clearance (exact sweep) of a straight flight along the witness's direction, the
    centre crossing the wall's mid-plane at the witness's offset, at its attitude, with servo
    angles ``arms``."""
    e = Entrance.from_dict(entrance)
    sc = Scenario.from_dict({"start": (np.asarray(e.center) - 3 * e.normal).tolist(),
                             "goals": [(np.asarray(e.center) + 3 * e.normal).tolist()],
                             "entrances": [entrance]})
    ents = np.zeros((1, N_ECOLS))
    pack_entrances(sc, cfg.vehicle, ents, cfg.limits)
    f = e.frame
    d = f[:, 0] + witness[W_A] * f[:, 1] + witness[W_B] * f[:, 2]
    d /= np.linalg.norm(d)
    cross = np.asarray(e.center) + witness[W_OFFSET] * f[:, 1] + witness[W_OFFSET + 1] * f[:, 2]
    p = vehicle_param_vector(cfg.vehicle)
    out = np.empty(5)
    scratch = [np.empty((N_POINTS, 3)) for _ in range(3)]
    best = np.inf
    ss = np.linspace(-span, span, steps + 1)
    for sa, sb in zip(ss[:-1], ss[1:]):
        s0, s1 = np.zeros(12), np.zeros(12)
        for s, q in ((s0, sa), (s1, sb)):
            s[:3] = cross + q * d
            s[3:6] = d * (sb - sa) / cfg.sim.dt
            s[6], s[7] = witness[W_ROLL], witness[W_PITCH]
            s[8:] = arms
        sweep_clearance(s0, s1, s1[8:].copy(), cfg.sim.dt, p, ents, 1, cfg.limits.servo_rate,
                        cfg.sim.collision_tolerance, *scratch, out)
        best = min(best, out[0])
    return best


def asymmetric_only(out_dir: Path) -> dict[str, Any]:
    """The expert through ASYMMETRIC_T (figure of widths and servo angles against time) and the
    straight-flight checks of X, H and every symmetric grid angle."""
    from morph_gym.nmpc import NMPCPolicy

    e = Entrance.from_dict(ASYMMETRIC_T)
    c, n = np.asarray(e.center), e.normal
    sc = {"start": (c - 2.0 * n).tolist(), "goals": [(c + 1.6 * n).tolist()],
          "entrances": [ASYMMETRIC_T]}
    env = gym.make("MorphEntrance-v0", scenario=sc, overrides={"openings": {"observe": True}})
    cfg = env.unwrapped.cfg
    pol = NMPCPolicy(env, verbose=False)
    obs, info = env.reset(seed=0)
    t, arms, wf, wr, depth, clear = [], [], [], [], [], []
    for k in range(int(cfg.sim.max_episode_steps)):
        a, _ = pol.predict(obs)
        obs, _, term, trunc, info = env.step(a)
        t.append((k + 1) * cfg.sim.dt)
        arms.append(env.unwrapped.state[8:12].copy())
        wf.append(info["width_front"])
        wr.append(info["width_rear"])
        depth.append(e.depth(env.unwrapped.position))
        clear.append(info["clearance"])
        if term or trunc:
            break
    w = e.search(cfg.vehicle, cfg.limits)
    grid = np.linspace(0.0, math.pi / 2, 17)
    checks = {"witness": straight_clearance(cfg, ASYMMETRIC_T, w, w[6:10])}
    checks["X"] = straight_clearance(cfg, ASYMMETRIC_T, w, np.full(4, X_ANGLE))
    checks["H"] = straight_clearance(cfg, ASYMMETRIC_T, w, np.full(4, H_ANGLE))
    checks["symmetric_grid_max"] = max(straight_clearance(cfg, ASYMMETRIC_T, w, np.full(4, g))
                                       for g in grid)
    _figure(np.asarray(t), np.asarray(arms), np.asarray(wf), np.asarray(wr), np.asarray(depth),
            e, out_dir / "asymmetric_only.png")
    return {"success": bool(info["is_success"]), "collision": bool(info["collision"]),
            "min_clearance": float(min(clear)), "witness_ratio": float(w[0]),
            "witness_symmetric_ratio": float(w[1]), "witness_arms": [float(x) for x in w[6:10]],
            "straight_flight_min_clearance": {k: float(v) for k, v in checks.items()},
            "symmetric_grid": [float(g) for g in grid]}


def _figure(t, arms, wf, wr, depth, e, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for m in range(4):
        a1.plot(t, arms[:, m], label=f"arm {m + 1}")
    a1.axhline(X_ANGLE, color="0.6", ls=":", lw=0.8)
    a1.axhline(H_ANGLE, color="0.6", ls="--", lw=0.8)
    a1.set_ylabel("servo angle (rad)")
    a1.legend(ncol=4, fontsize=8)
    a2.plot(t, wf, label="front width")
    a2.plot(t, wr, label="rear width")
    a2.set_ylabel("width (m)")
    a2.set_xlabel("time (s)")
    inside = np.abs(depth) <= 0.5 * e.thickness
    for a in (a1, a2):
        if inside.any():
            a.axvspan(t[inside].min(), t[inside].max(), color="0.85", zorder=0)
    a2.legend(fontsize=8)
    a1.set_title("the T only asymmetric arms pass (grey: centre inside the wall)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.irregular_report",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=10000)
    ap.add_argument("--out", type=Path, default=Path("docs/results/irregular"))
    ap.add_argument("--student", action="append", default=[],
                    help="POLICY:MODEL, e.g. dagger:checkpoints/dagger_irregular (repeatable)")
    ap.add_argument("--no-expert", action="store_true")
    args = ap.parse_args(argv)
    env = gym.make(ENV_ID)
    report: dict[str, Any] = {"env_id": ENV_ID, "seed": args.seed, "episodes": args.episodes,
                              "near_m": NEAR, "asymmetry_rad": ASYMMETRY}
    runs = [] if args.no_expert else [("nmpc", None)]
    runs += [tuple(s.split(":", 1)) for s in args.student]
    for name, model in runs:
        rows = fly_report(make_policy(name, env, model), env, args.episodes, args.seed)
        pas = [r for r in rows if r["passable"]]
        report[name] = {"model": model, "table": ratio_table(rows),
                        "asymmetric_share": float(np.mean([r["asymmetric"] for r in rows])),
                        "asymmetric_share_passable": float(np.mean([r["asymmetric"]
                                                                    for r in pas])),
                        "episodes": rows}
        print(name, json.dumps({k: v for k, v in report[name].items() if k != "episodes"}))
    if not args.no_expert:
        report["asymmetric_only"] = asymmetric_only(args.out)
        print(json.dumps(report["asymmetric_only"]))
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "report.json", report, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
