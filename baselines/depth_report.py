"""The sensor students on every tier, held out: evaluations, the ablations and their summary.

``python -m morph_gym_baselines.depth_report`` flies each sensor student
(:data:`STUDENTS`: the depth student, the asymmetric PPO from it, the depth student without frame
history, the depth student trained on clean frames, the ToF student and the blind one) on every tier (:data:`morph_gym.TIERS`), held-out
seeds 10000.., in two conditions:

- ``clean``: each tier's own config (the sensor noise is on only on the noisy tier);
- ``noise``: the student's sensor noise on in every tier (the condition the students were
  trained in, except the one trained on clean frames).

Each evaluation is saved as it completes (``docs/results/depth/runs/<condition>/<env id>/
<student>.json``, the benchmark's format; a re-run reuses what matches) and
``docs/results/depth/summary.json`` gathers them with the expert's figures on the same seeds
(``docs/results/suite.json``, ``docs/results/irregular/nmpc.json``) and the targets of
docs/depth_students.md. The tables of that page render from it (``doc_tables``).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import morph_gym
from morph_gym.evaluate import read_results
from morph_gym.files import write_json
from morph_gym.system import machine_description
from morph_gym_baselines.benchmark import (CONTROLLER_OVERRIDES, DEFAULT_MODELS, ControllerFailed,
                                           saved_evaluation)

__all__ = ["STUDENTS", "CONDITIONS", "OUT", "run", "summary", "main"]

STUDENTS = ("dagger_depth", "ppo_depth", "dagger_depth_nomemory", "dagger_depth_clean",
            "dagger_depth_aux", "dagger_depth_ema",
            "dagger_tof", "dagger_blind")
BLIND = "dagger_blind"
OUT = Path("docs/results/depth")
# condition -> the overrides it adds (the student's own sensor section's noise switched on)
CONDITIONS = ("clean", "noise")
KEYS = ("success_rate_passable", "success_rate_impassable", "collision_rate")
# the targets (docs/depth_students.md): passable success >= 90 % of the expert's, collisions
# <= the expert's + 3 points, safe stops >= 95 %
TARGET_SHARE, TARGET_COLLISION_POINTS, TARGET_SAFE = 0.90, 0.03, 0.95


def _condition_overrides(name: str, condition: str) -> dict[str, Any] | None:
    if condition == "clean":
        return None
    mode = CONTROLLER_OVERRIDES[name]["observation"]["mode"]
    return {"sensors": {mode: {"noise": {"enabled": True}}}}


def run(students: tuple[str, ...] = STUDENTS, conditions: tuple[str, ...] = CONDITIONS,
        episodes: int = 200, seed: int = 10_000, out: Path = OUT) -> list[str]:
    """Evaluate every student on every tier in every condition (saved, resumed); returns what
    was skipped or failed."""
    problems = []
    for condition in conditions:
        for name in students:
            if condition == "noise" and name == BLIND:
                continue                 # (it reads no sensor: its noise changes nothing)
            kind, model = DEFAULT_MODELS[name]
            for tier, env_id in morph_gym.TIERS.items():
                over = _condition_overrides(name, condition)
                try:
                    got = saved_evaluation(name, kind, model, env_id,
                                           {"overrides": over} if over else None, episodes, seed,
                                           True, out / "runs" / condition)
                except ControllerFailed as e:
                    problems.append(f"{name} on {tier} ({condition}): FAILED {e}")
                    continue
                if isinstance(got, str):
                    problems.append(f"{name} on {tier} ({condition}): {got}")
    return problems


def _expert(tier: str) -> dict[str, Any]:
    """The NMPC expert's held-out summary on ``tier`` (privileged observation, same seeds)."""
    if tier in morph_gym.WALL_TIERS:
        return read_results(f"docs/results/{tier}/nmpc.json")
    return read_results("docs/results/suite.json")["results"][tier]["nmpc"]


def summary(out: Path = OUT, students: tuple[str, ...] = STUDENTS,
            conditions: tuple[str, ...] = CONDITIONS) -> dict[str, Any]:
    """``summary.json``'s content from the saved evaluations under ``out/runs``:
    ``{condition: {student: {tier: row}}}`` with each row's rates, 95 % intervals, compute, the
    expert's rates and the target checks."""
    table: dict[str, Any] = {}
    for condition in conditions:
        for name in students:
            for tier, env_id in morph_gym.TIERS.items():
                path = out / "runs" / condition / env_id / f"{name}.json"
                if not path.is_file():
                    continue
                s = read_results(path)
                ex = _expert(tier)
                if ex["passable_episodes"] != s["passable_episodes"]:
                    raise ValueError(f"{path}: {s['passable_episodes']} passable episodes, the "
                                     f"expert's file {ex['passable_episodes']} (other seeds?)")
                share = (s["success_rate_passable"] / ex["success_rate_passable"]
                         if ex["success_rate_passable"] else float("nan"))
                row = {"episodes": s["episodes"], "passable": s["passable_episodes"],
                       "impassable": s["impassable_episodes"],
                       "student": {k: s[k] for k in (*KEYS, "compute_ms_mean", "compute_ms_p95",
                                                     "clearance_min")},
                       "student_ci95": {k: s[f"{k}_ci95"] for k in KEYS},
                       "expert": {k: ex[k] for k in KEYS},
                       "machine": s.get("machine"), "file": str(path),
                       "targets": {
                           "passable_success_vs_expert": share,
                           "met_passable": share >= TARGET_SHARE,
                           "met_collisions": s["collision_rate"]
                           <= ex["collision_rate"] + TARGET_COLLISION_POINTS,
                           "met_safe_stops": s["success_rate_impassable"] >= TARGET_SAFE}}
                table.setdefault(condition, {}).setdefault(name, {})[tier] = row
    return table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.depth_report",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--students", nargs="+", default=list(STUDENTS), choices=STUDENTS)
    ap.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS)
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--seed", type=int, default=10_000)
    ap.add_argument("--summary-only", action="store_true",
                    help="only gather the saved evaluations into summary.json")
    a = ap.parse_args(argv)
    problems = [] if a.summary_only else run(tuple(a.students), tuple(a.conditions), a.episodes,
                                              a.seed)
    for p in problems:
        print(f"depth_report: {p}")
    table = summary()
    write_json(OUT / "summary.json", {"seed": a.seed, "episodes": a.episodes,
                                      "command": "python -m morph_gym_baselines.depth_report",
                                      "machine": machine_description(), "results": table},
               indent=1)
    print(f"wrote {OUT / 'summary.json'}")
    return 1 if any("FAILED" in p for p in problems) else 0


if __name__ == "__main__":
    raise SystemExit(main())
