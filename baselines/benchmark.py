"""``morph-gym benchmark``: every controller on the same held-out episodes, one table.

Each controller is evaluated with :func:`morph_gym.evaluate.evaluate` on episodes seeded
``seed .. seed + episodes - 1`` (default 10000..10499; every training run uses seeds below 10000).
Writes ``docs/results/benchmark.md``, ``benchmark.json``, ``benchmark.csv`` and ``benchmark.png``.
Controllers whose checkpoint is missing are listed as skipped, never silently dropped.

``--suite`` runs every controller on every task tier (:data:`morph_gym.TIERS`) on the same
held-out seeds and writes ``suite.md`` (a table per tier with 95 % intervals), ``suite.json`` and
``suite.png`` (success and collision rate against the clearance ratio of each episode's
tightest opening, binned, with 95 % intervals). Shards merge as in the single-tier benchmark:
``--results NAME@TIER=FILE[,FILE...]`` reuses ``morph-gym evaluate --output`` runs.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Any


import morph_gym
from morph_gym.evaluate import (check_output_path, evaluate, make_env, make_policy, merge_results,
                                read_results, wilson, write_results)
from morph_gym.core import config_hash
from morph_gym.rollout import EpisodeResult
from morph_gym.system import machine_description, pin_torch_threads
from morph_gym.files import atomic_path, write_json, write_text

__all__ = ["DEFAULT_MODELS", "SUITE_CONTROLLERS", "CONTROLLER_OVERRIDES", "controller_env_kwargs",
           "RATIO_BINS", "SAVED_RUNS", "run_benchmark", "run_suite", "run_key",
           "saved_evaluation", "ControllerFailed", "compute_ratio", "write_report", "ratio_bins",
           "SEED_GROUPS", "seed_spread", "spread_cell",
           "write_suite_report", "main"]

# what the tables' three rates count (both reports print it)
OUTCOMES = ("Success on passable episodes: every entrance passed and the final goal reached "
            "without collision. Safe stop: no collision and held in front of the impassable wall "
            "at the end (an episode is impassable when any of its entrances is). Collision: wall "
            "contact (the exact geometric check), ground contact or leaving the flight box, over "
            "all episodes.")

# controller -> (policy kind, checkpoint); None: needs none
DEFAULT_MODELS: dict[str, tuple[str, str | None]] = {
    "nmpc": ("nmpc", None),
    # the expert for the rigid-body vehicle: it plans from its state predicted over the
    # commands in flight (configs/nmpc/rigid_body.yaml; docs/model.md, the rigid-body model)
    "nmpc_rigid": ("nmpc", "configs/nmpc/rigid_body.yaml"),
    "dagger": ("dagger", "checkpoints/dagger"),
    "dagger_seed1": ("dagger", "checkpoints/dagger_seed1"),
    "dagger_seed2": ("dagger", "checkpoints/dagger_seed2"),
    "dagger_12net": ("dagger", "checkpoints/dagger_12net"),
    "dagger_3net": ("dagger", "checkpoints/dagger_3net"),
    "bc": ("bc", "checkpoints/bc"),
    "ppo": ("ppo", "checkpoints/ppo"),
    "ppo_seed1": ("ppo", "checkpoints/ppo_seed1"),
    "ppo_seed2": ("ppo", "checkpoints/ppo_seed2"),
    "ppo_from_dagger": ("ppo", "checkpoints/ppo_from_dagger"),
    "ppo_tiers": ("ppo", "checkpoints/ppo_tiers"),
    "ppo_tiers_seed1": ("ppo", "checkpoints/ppo_tiers_seed1"),
    "ppo_tiers_seed2": ("ppo", "checkpoints/ppo_tiers_seed2"),
    "ppo_irregular": ("ppo", "checkpoints/ppo_irregular"),       # (the irregular tier's vector)
    "sac": ("sac", "checkpoints/sac"),
    "sac_prior": ("sac", "checkpoints/sac_prior"),
    "sac_prior_ln": ("sac", "checkpoints/sac_prior_ln"),
    "sac_seed1": ("sac", "checkpoints/sac_seed1"),
    "sac_seed2": ("sac", "checkpoints/sac_seed2"),
    # SAC with 5-step returns (configs/train/sac_nstep.yaml), its three seeds
    "sac_nstep": ("sac", "checkpoints/sac_nstep"),
    "sac_nstep_seed1": ("sac", "checkpoints/sac_nstep_seed1"),
    "sac_nstep_seed2": ("sac", "checkpoints/sac_nstep_seed2"),
    "td3": ("td3", "checkpoints/td3"),
    "td3_seed1": ("td3", "checkpoints/td3_seed1"),
    "td3_seed2": ("td3", "checkpoints/td3_seed2"),
    "dagger_tiers": ("dagger", "checkpoints/dagger_tiers"),
    "dagger_tiers_single": ("dagger", "checkpoints/dagger_tiers_single"),
    # the all-tier student corrected on the rigid body (configs/train/dagger_tiers_rigid.yaml)
    "dagger_tiers_rigid": ("dagger", "checkpoints/dagger_tiers_rigid"),
    # the same with a memory of its recent observations (dagger_tiers_rigid_history.yaml)
    "dagger_tiers_rigid_history": ("dagger", "checkpoints/dagger_tiers_rigid_history"),
    "bc_tiers": ("bc", "checkpoints/bc_tiers"),
    "dagger_depth": ("dagger", "checkpoints/dagger_depth"),
    "dagger_depth_nomemory": ("dagger", "checkpoints/dagger_depth_nomemory"),
    "dagger_depth_clean": ("dagger", "checkpoints/dagger_depth_clean"),
    "dagger_depth_aux": ("dagger", "checkpoints/dagger_depth_aux"),
    "dagger_depth_ema": ("dagger", "checkpoints/dagger_depth_ema"),
    "dagger_tof": ("dagger", "checkpoints/dagger_tof"),
    "dagger_blind": ("dagger", "checkpoints/dagger_blind"),
    "ppo_depth": ("ppo", "checkpoints/ppo_depth"),
    "random": ("random", None),
}

# the observation a controller flies from, merged over the task's overrides: the sensor students
# read the onboard sensors (docs/depth_students.md; the blind one only obs["state"], from the
# cheaper ToF mode); every other controller the privileged vector
CONTROLLER_OVERRIDES: dict[str, dict[str, Any]] = {
    "dagger_depth": {"observation": {"mode": "depth"}},
    "dagger_depth_nomemory": {"observation": {"mode": "depth"}},
    "dagger_depth_clean": {"observation": {"mode": "depth"}},
    "dagger_depth_aux": {"observation": {"mode": "depth"}},
    "dagger_depth_ema": {"observation": {"mode": "depth"}},
    "ppo_depth": {"observation": {"mode": "depth"}},
    "dagger_tof": {"observation": {"mode": "tof"}},
    "dagger_blind": {"observation": {"mode": "tof"}},
}

# the suite's default controllers: the tracked checkpoints (missing ones are listed as skipped)
SUITE_CONTROLLERS = ("nmpc", "dagger", "dagger_tiers", "dagger_tiers_single", "bc", "bc_tiers",
                     "ppo", "ppo_from_dagger", "ppo_tiers", "ppo_tiers_seed1", "ppo_tiers_seed2",
                     "sac", "sac_nstep", "sac_nstep_seed1", "sac_nstep_seed2", "sac_prior",
                     "sac_prior_ln", "td3", "dagger_depth", "ppo_depth",
                     "dagger_tof", "dagger_blind", "random")

# a controller trained with several seeds: the published (chosen) seed's name -> the others'. The
# suite evaluates each seed and shows the spread over all of them beside the chosen seed's row
# (the other seeds get no rows of their own).
SEED_GROUPS: dict[str, tuple[str, ...]] = {"ppo_tiers": ("ppo_tiers_seed1", "ppo_tiers_seed2"),
                                           "sac_nstep": ("sac_nstep_seed1", "sac_nstep_seed2")}

# the folder (under --out) holding each controller's evaluation as it completes, per env id
SAVED_RUNS = "benchmark_runs"

# clearance-ratio bin edges of the suite's figure: below 1 is impassable (success = safe stop)
RATIO_BINS = (0.0, 1.0, 1.1, 1.2, 1.35, 1.6, 2.0, 2.5, math.inf)


class ControllerFailed(Exception):
    """A controller that was there but broke while it was loaded or flown (its checkpoint is
    corrupt, it acted with NaN, ...): reported by name while the others finish."""


def _evaluate_controller(kind: str, model: str | None, env_id: str,
                         env_kwargs: dict[str, Any] | None, episodes: int, seed: int,
                         progress: bool) -> tuple[dict[str, Any], list[EpisodeResult]] | str:
    """One controller's evaluation on ``make_env(env_id, **env_kwargs)``: (summary with wall
    time, model, machine and the policy's stats, episodes), or why it was skipped (no
    checkpoint, a policy kind that is not installed). Anything else that goes wrong, loading (a
    corrupt checkpoint, one for another task) or flying (an action with NaN), raises
    :class:`ControllerFailed` with the error."""
    if model is not None and not Path(model).exists():
        return f"no checkpoint at {model}"
    env = make_env(env_id, **(env_kwargs or {}))
    try:
        try:
            policy = make_policy(kind, env, model)
        except ImportError as e:                   # the policy's extra is not installed
            return str(e)
        t0 = time.time()
        summary, eps = evaluate(policy, episodes, seed, env=env, progress=progress)
    except Exception as e:        # a broken controller must not cost the others' evaluations
        raise ControllerFailed(f"{type(e).__name__}: {e}") from e
    finally:
        env.close()
    summary.update(wall_seconds=time.time() - t0, model=model, machine=machine_description())
    if hasattr(policy, "stats"):
        summary["policy_stats"] = policy.stats
    return summary, eps


def _model_digest(model: str | None) -> str | None:
    """SHA-256 of a checkpoint (its file, or every file of its folder, names included)."""
    if model is None:
        return None
    p = Path(model)
    files = sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(p) if p.is_dir() else f.name).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _env_fingerprint(env_id: str, env_kwargs: dict[str, Any]) -> int:
    """The resolved env config's :func:`morph_gym.core.config_hash`: a tier whose config file
    changed is another task, even under the same id and overrides."""
    env = make_env(env_id, **env_kwargs)
    try:
        return config_hash(env.unwrapped.cfg)
    finally:
        env.close()


def _nmpc_digest(model: str | None) -> str:
    """SHA-256 of the expert's resolved NMPC config (a file that ``extends`` another changes with
    it)."""
    from morph_gym.nmpc.config import load_nmpc_config   # noqa: PLC0415  (casadi: only here)

    text = json.dumps(load_nmpc_config(model if model else None).to_dict(), sort_keys=True,
                      default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def run_key(name: str, kind: str, model: str | None, env_id: str,
            env_kwargs: dict[str, Any] | None, episodes: int, seed: int) -> dict[str, Any]:
    """What makes a saved evaluation reusable: the controller, its checkpoint's content (the
    expert's: its resolved config), the task (id, overrides, time limit, the resolved config's
    fingerprint) and the episodes."""
    kw = env_kwargs or {}
    digest = (_nmpc_digest(model) if kind == "nmpc"
              else _model_digest(model) if model and Path(model).exists() else None)
    return {"controller": name, "policy": kind, "model": model, "model_sha256": digest,
            "env_id": env_id, "overrides": kw.get("overrides"),
            "env_config": _env_fingerprint(env_id, kw),
            "max_episode_steps": kw.get("max_episode_steps"), "seed": seed, "episodes": episodes}


def controller_env_kwargs(name: str, env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """``env_kwargs`` with controller ``name``'s own observation overrides
    (:data:`CONTROLLER_OVERRIDES`) merged into its ``overrides``."""
    def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
        # (not config.deep_merge's strict merge: the env's config load checks the keys)
        out = dict(base)
        for k, v in over.items():
            out[k] = merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) \
                else v
        return out

    kw = dict(env_kwargs or {})
    own = CONTROLLER_OVERRIDES.get(name)
    if own:
        kw["overrides"] = merge(kw.get("overrides") or {}, own)
    return kw


def saved_evaluation(name: str, kind: str, model: str | None, env_id: str,
                     env_kwargs: dict[str, Any] | None, episodes: int, seed: int,
                     progress: bool, save_dir: Path | None
                     ) -> tuple[dict[str, Any], list[EpisodeResult]] | str:
    """:func:`_evaluate_controller`, saved as an evaluation file under ``save_dir/env_id/`` as
    soon as it completes; a file saved by the same :func:`run_key` is reused instead (a re-run
    resumes where an interrupted one stopped). The controller flies with its own observation
    overrides (:func:`controller_env_kwargs`)."""
    env_kwargs = controller_env_kwargs(name, env_kwargs)
    key = run_key(name, kind, model, env_id, env_kwargs, episodes, seed)
    path = None if save_dir is None else save_dir / env_id / f"{name}.json"
    if path is not None and path.is_file():
        try:
            data = read_results(path)
            if data.get("run_key") == key:
                summary, eps = merge_results([path])
                summary = {k: v for k, v in data.items()
                           if k not in ("episode_results", "compute_hist")}
                print(f"benchmark: {name} on {env_id}: reusing {path}", file=sys.stderr)
                return summary, eps
        except (OSError, ValueError) as e:
            print(f"benchmark: {path} is unreadable ({e}); evaluating {name} again",
                  file=sys.stderr)
    out = _evaluate_controller(kind, model, env_id, env_kwargs, episodes, seed, progress)
    if path is not None and not isinstance(out, str):
        write_results(path, {**out[0], "run_key": key}, out[1])
    return out


def run_benchmark(controllers: dict[str, tuple[str, str | None]], episodes: int, seed: int,
                  env_kwargs: dict[str, Any] | None = None, env_id: str = "MorphEntrance-v0",
                  save_dir: Path | None = None) -> tuple[dict[str, Any], list[str], list[str]]:
    """Evaluate each controller on ``make_env(env_id, **env_kwargs)`` (saved and resumed under
    ``save_dir``, see :func:`saved_evaluation`); returns ({name: summary}, [skipped with
    reason], [failed with the error])."""
    results, skipped, failed = {}, [], []
    for name, (kind, model) in controllers.items():
        try:
            out = saved_evaluation(name, kind, model, env_id, env_kwargs, episodes, seed, True,
                                   save_dir)
        except ControllerFailed as e:
            failed.append(f"{name}: {e}")
            print(f"benchmark: {name} FAILED: {e}", file=sys.stderr)
            continue
        if isinstance(out, str):
            skipped.append(f"{name}: {out}")
        else:
            results[name] = out[0]
    return results, skipped, failed


def _rate(s: dict[str, Any], key: str) -> str:
    v, (lo, hi) = s[key], s[key + "_ci95"]
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{100 * v:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


# the tracked training records (progress.csv) of RL checkpoints that are rebuilt rather than
# tracked, so the benchmark's training column survives without the checkpoint
RUN_RECORDS: dict[str, str] = {f"{algo}_seed{k}": f"docs/results/rl_runs/{algo}_seed_{k}"
                                for algo in ("ppo", "sac", "td3") for k in (1, 2)}


def _training_budget(name: str, model: str | None) -> str:
    """Env-steps and wall-clock at which an RL run's validation curve (the ``progress.csv`` next
    to its checkpoint, else its :data:`RUN_RECORDS` entry) first reached 50 % and 90 % passable
    success; empty without a curve, "unreadable progress.csv" for one that cannot be parsed."""
    if not model:
        return ""
    from morph_gym_baselines.plots import steps_to_reach, validation_curve

    run = Path(model) if Path(model).is_dir() else Path(model).parent
    if not (run / "progress.csv").is_file() and name in RUN_RECORDS:
        run = Path(RUN_RECORDS[name])
    if not (run / "progress.csv").is_file():
        return ""
    try:
        curve = validation_curve(run)["timesteps"]
        if not curve:
            return ""
        cells = []
        for level in (0.5, 0.9):
            hit = steps_to_reach(run, level)
            cells.append("not reached" if hit is None else
                         "at the start" if hit[0] == curve[0] else
                         f"{hit[0] / 1e6:.1f}M steps, {hit[1] / 60:.0f} min")
    except (ValueError, KeyError, IndexError, TypeError, OSError, UnicodeDecodeError):
        return "unreadable progress.csv"
    return " / ".join(cells)


def compute_ratio(results: dict[str, Any], name: str, here: str | None = None) -> str:
    """How many times cheaper per action controller ``name`` is than the expert (``nmpc``) in
    a benchmark's ``results`` (the DAgger target is >= 100x): ``"269x cheaper"``, ``""`` for the
    expert itself, or ``"other machine"``, since only runs on one machine compare. ``here`` is
    the machine of a result that names none (this one by default)."""
    here = here or machine_description()
    ref = results.get("nmpc", {}).get("compute_ms_mean")
    s = results[name]
    if (s.get("machine") or here) != (results.get("nmpc", {}).get("machine") or here):
        return "other machine"
    return (f"{ref / s['compute_ms_mean']:.0f}x cheaper"
            if ref and name != "nmpc" and s["compute_ms_mean"] > 0 else "")


def write_report(results: dict[str, Any], skipped: list[str], out_dir: Path, command: str,
                 episodes: int, seed: int, env_id: str = "MorphEntrance-v0") -> Path:
    """Markdown table + JSON + CSV + a bar plot of the benchmark."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    # the machine the numbers were measured on: reused evaluations carry theirs
    here = machine_description()
    machines = sorted({s.get("machine") or here for s in results.values()}) or [here]
    machine = "; ".join(machines)
    header = ("| controller | success passable % [95% CI] | safe stop impassable % [95% CI] | "
              "collision % [95% CI] | clearance min / mean (m) | time to goal (s) | "
              "mean abs action change | compute ms mean / p95 | compute vs NMPC | "
              "training to 50 % / 90 % passable (validation) |")
    lines = [
        "# Benchmark: every controller on the same held-out episodes", "",
        f"{episodes} episodes of `{env_id}`, seeds {seed}..{seed + episodes - 1} "
        "(disjoint from every training seed). Machine: " + machine + ".", "",
        f"Command: `{command}`", "", header, "|" + "---|" * 10]
    rows = []
    for name, s in results.items():
        ratio = compute_ratio(results, name, here)
        ttg = "n/a" if math.isnan(s["time_to_goal_mean"]) else f"{s['time_to_goal_mean']:.2f}"
        lines.append(
            f"| {name} | {_rate(s, 'success_rate_passable')} | "
            f"{_rate(s, 'success_rate_impassable')} | {_rate(s, 'collision_rate')} | "
            f"{s['clearance_min']:.3f} / {s['clearance_mean']:.3f} | {ttg} | "
            f"{s['action_change_mean']:.3f} | {s['compute_ms_mean']:.3f} / "
            f"{s['compute_ms_p95']:.3f} | {ratio} | {_training_budget(name, s.get('model'))} |")
        rows.append({"controller": name, **{k: v for k, v in s.items()
                                              if not isinstance(v, (dict, list))}})
    if len(machines) > 1:
        lines += ["", "Measured on:", ""]
        for m in machines:
            names = [n for n, r in results.items() if (r.get("machine") or here) == m]
            lines.append(f"- {m}: {', '.join(names)}")
    if skipped:
        lines += ["", "Not evaluated:", ""] + [f"- {s}" for s in skipped]
    lines += ["", OUTCOMES, ""]
    md = out_dir / "benchmark.md"
    write_text(md, "\n".join(lines))
    write_json(out_dir / "benchmark.json",
               {"episodes": episodes, "seed": seed, "command": command, "machine": machine,
                "results": results, "skipped": skipped}, indent=2, default=float)
    if rows:
        with atomic_path(out_dir / "benchmark.csv") as tmp, open(tmp, "w", newline="") as fh:
            fields = list(dict.fromkeys(k for r in rows for k in r))
            w = csv.DictWriter(fh, fieldnames=fields, restval="")
            w.writeheader()
            w.writerows(rows)
        names = list(results)
        # horizontal bars: one row per controller stays readable for many controllers
        fig, axes = plt.subplots(1, 4, figsize=(16, 1.2 + 0.3 * len(names)), sharey=True)
        y = list(range(len(names)))
        for ax, key, title in zip(axes, ["success_rate_passable", "success_rate_impassable",
                                         "collision_rate"],
                                  ["success (passable)", "safe stop (impassable)", "collision"]):
            vals = [100 * results[n][key] if not math.isnan(results[n][key]) else 0 for n in names]
            err = [[100 * (results[n][key] - results[n][key + "_ci95"][0]) for n in names],
                   [100 * (results[n][key + "_ci95"][1] - results[n][key]) for n in names]]
            err = [[0.0 if math.isnan(e) else max(0.0, e) for e in row] for row in err]
            ax.barh(y, vals, xerr=err, capsize=2, color="#4c72b0")
            ax.set_xlim(0, 105)
            ax.set_title(title + " (%)")
            ax.grid(axis="x", alpha=0.3)
        axes[3].barh(y, [results[n]["compute_ms_mean"] for n in names], color="#dd8452")
        axes[3].set_xscale("log")
        axes[3].set_title("compute per action (ms, log)")
        axes[0].set_yticks(y, names)
        axes[0].invert_yaxis()
        fig.suptitle(f"{env_id}, {episodes} held-out episodes (95 % intervals)")
        fig.tight_layout()
        with atomic_path(out_dir / "benchmark.png") as tmp:
            fig.savefig(tmp, dpi=90)
        plt.close(fig)
    return md


def ratio_bins(episodes: list[EpisodeResult], edges: tuple[float, ...] = RATIO_BINS
               ) -> list[dict[str, Any]]:
    """Episodes binned by the clearance ratio of their tightest opening: per bin the count,
    the success rate (safe stop below ratio 1) and the collision rate with Wilson 95 % intervals.
    Episodes without a recorded ratio are left out."""
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = [r for r in episodes if lo <= r.clearance_ratio < hi]
        n, ks, kc = len(sel), sum(r.success for r in sel), sum(r.collision for r in sel)
        out.append({"lo": lo, "hi": hi, "episodes": n,
                    "success_rate": ks / n if n else math.nan,
                    "success_rate_ci95": list(wilson(ks, n)),
                    "collision_rate": kc / n if n else math.nan,
                    "collision_rate_ci95": list(wilson(kc, n))})
    return out


def run_suite(controllers: dict[str, tuple[str, str | None]], tiers: dict[str, str],
              episodes: int, seed: int, env_kwargs: dict[str, Any] | None = None,
              reused: dict[tuple[str, str], tuple[dict[str, Any], list[EpisodeResult]]] | None
              = None, save_dir: Path | None = None
              ) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, list]], list[str],
                         list[str]]:
    """Every controller on every tier (``{tier name: env id}``), reusing ``reused[(name, tier)]``
    = (summary, episodes) where given, each evaluation saved and resumed under ``save_dir``
    (:func:`saved_evaluation`); returns ({tier: {name: summary}}, {tier: {name: episodes}},
    [skipped with reason], [failed with the error])."""
    reused = reused or {}
    results: dict[str, dict[str, Any]] = {}
    episodes_of: dict[str, dict[str, list]] = {}
    skipped: list[str] = []
    failed: list[str] = []
    for tier, env_id in tiers.items():
        results[tier], episodes_of[tier] = {}, {}
        for name, (kind, model) in controllers.items():
            if (name, tier) in reused:
                summary, eps = reused[(name, tier)]
            else:
                try:
                    out = saved_evaluation(name, kind, model, env_id, env_kwargs, episodes, seed,
                                           False, save_dir)
                except ControllerFailed as e:
                    failed.append(f"{name} on {tier}: {e}")
                    print(f"benchmark: {name} on {tier} FAILED: {e}", file=sys.stderr)
                    continue
                if isinstance(out, str):
                    skipped.append(f"{name} on {tier}: {out}")
                    continue
                summary, eps = out
            results[tier][name] = summary
            episodes_of[tier][name] = eps
    return results, episodes_of, skipped, failed


SPREAD_KEYS = ("success_rate_passable", "collision_rate")


def seed_spread(per: dict[str, Any], name: str) -> dict[str, Any] | None:
    """The spread of ``name``'s seeds (itself and its :data:`SEED_GROUPS` members present in
    ``per``, one tier's summaries): their count and, for each of :data:`SPREAD_KEYS`, the mean,
    min and max over them; None without other seeds."""
    names = [name] + [m for m in SEED_GROUPS.get(name, ()) if m in per]
    if len(names) < 2:
        return None
    out: dict[str, Any] = {"seeds": names}
    for key in SPREAD_KEYS:
        v = [float(per[n][key]) for n in names]
        out[key] = {"mean": sum(v) / len(v), "min": min(v), "max": max(v)}
    return out


def spread_cell(spread: dict[str, Any] | None) -> str:
    """A :func:`seed_spread` as a table cell (percent: ``N seeds: mean [min-max]`` of each of
    :data:`SPREAD_KEYS`); empty for None."""
    if spread is None:
        return ""
    cells = [f"{100 * s['mean']:.1f} [{100 * s['min']:.1f}-{100 * s['max']:.1f}]"
             for s in (spread[k] for k in SPREAD_KEYS)]
    return f"{len(spread['seeds'])} seeds: " + " / ".join(cells)


def write_suite_report(results: dict[str, dict[str, Any]],
                       episodes_of: dict[str, dict[str, list[EpisodeResult]]],
                       skipped: list[str], out_dir: Path, command: str, episodes: int, seed: int,
                       tiers: dict[str, str]) -> Path:
    """``suite.md`` (a table per tier), ``suite.json`` (summaries and clearance-ratio bins) and
    ``suite.png`` (success and collision rate against the clearance ratio, one line per
    controller, one column per tier)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    here = machine_description()
    machines = sorted({s.get("machine") or here for t in results.values() for s in t.values()})
    lines = ["# Benchmark suite: every controller on every task tier", "",
             f"{episodes} episodes of each tier, seeds {seed}..{seed + episodes - 1} (disjoint "
             "from every training and validation seed). Machine: "
             + "; ".join(machines or [here]) + ".", "", f"Command: `{command}`", ""]
    bins = {t: {n: ratio_bins(eps) for n, eps in per.items()} for t, per in episodes_of.items()}
    members = {m for group in SEED_GROUPS.values() for m in group}
    spreads = {t: {n: sp for n in per if n not in members
                   for sp in [seed_spread(per, n)] if sp is not None}
               for t, per in results.items()}
    for tier, per in results.items():
        if not per:
            continue
        any_s = next(iter(per.values()))
        lines += [f"## {tier} (`{tiers[tier]}`)", "",
                  f"{any_s['passable_episodes']} passable / {any_s['impassable_episodes']} "
                  "impassable episodes.", "",
                  "| controller | success passable % [95% CI] | safe stop impassable % [95% CI] "
                  "| collision % [95% CI] | clearance min (m) | compute ms / action | over seeds: "
                  "passable / collision %, mean [min-max] |",
                  "|---|---|---|---|---:|---:|---|"]
        for name, s in per.items():
            if name in members:
                continue
            lines.append(f"| {name} | {_rate(s, 'success_rate_passable')} | "
                         f"{_rate(s, 'success_rate_impassable')} | {_rate(s, 'collision_rate')} "
                         f"| {s['clearance_min']:.3f} | {s['compute_ms_mean']:.3f} | "
                         f"{spread_cell(spreads[tier].get(name))} |")
        lines.append("")
    if skipped:
        lines += ["Not evaluated:", ""] + [f"- {s}" for s in skipped] + [""]
    lines += [OUTCOMES + " suite.png bins the episodes by the clearance ratio of their tightest "
              "opening (room over what the H configuration needs; below 1 impassable, where "
              "success means a safe stop).", ""]
    md = out_dir / "suite.md"
    write_text(md, "\n".join(lines))
    write_json(out_dir / "suite.json",
               {"episodes": episodes, "seed": seed, "command": command,
                "machine": "; ".join(machines), "tiers": tiers, "results": results,
                "clearance_ratio_bins": bins, "seed_spread": spreads, "skipped": skipped},
               indent=1, default=float)
    shown = [t for t in results if results[t]]
    if shown:
        names = list(dict.fromkeys(n for t in shown for n in results[t] if n not in members))
        # (tab10 repeats after ten controllers; tab20 keeps up to twenty apart)
        cmap = plt.cm.tab10 if len(names) <= 10 else plt.cm.tab20
        colours = {n: cmap(k % cmap.N) for k, n in enumerate(names)}
        fig, axes = plt.subplots(2, len(shown), figsize=(3.6 * len(shown), 6.0), sharey=True,
                                 squeeze=False)
        labels = [f"<{RATIO_BINS[1]:g}" if lo == 0 else
                  (f">{lo:g}" if math.isinf(hi) else f"{lo:g}-{hi:g}")
                  for lo, hi in zip(RATIO_BINS[:-1], RATIO_BINS[1:])]
        for col, tier in enumerate(shown):
            for row, key in enumerate(("success_rate", "collision_rate")):
                ax = axes[row][col]
                for k, name in enumerate(n for n in results[tier] if n not in members):
                    b = [x for x in bins[tier][name] if x["episodes"]]
                    xs = [RATIO_BINS.index(x["lo"]) + 0.08 * (k - len(names) / 2) for x in b]
                    ys = [100 * x[key] for x in b]
                    err = [[max(0.0, y - 100 * x[key + "_ci95"][0]) for x, y in zip(b, ys)],
                           [max(0.0, 100 * x[key + "_ci95"][1] - y) for x, y in zip(b, ys)]]
                    sensor = name in CONTROLLER_OVERRIDES       # the sensor students dashed
                    ax.errorbar(xs, ys, yerr=err, marker="o", ms=3, capsize=2, lw=1,
                                ls="--" if sensor else "-",
                                color=colours[name], label=name)
                ax.set_xticks(range(len(labels)), labels, rotation=45, fontsize=7)
                ax.set_ylim(-3, 103)
                ax.grid(alpha=0.3)
                if row == 0:
                    ax.set_title(tier)
                else:
                    ax.set_xlabel("clearance ratio of the tightest opening")
                if col == 0:
                    ax.set_ylabel(("success (safe stop below 1)" if row == 0 else "collision")
                                  + " %")
        handles, leg = axes[0][0].get_legend_handles_labels()
        fig.legend(handles, leg, loc="upper center", bbox_to_anchor=(0.5, 1.0),
                   ncol=min(len(names), 10), fontsize=8)
        fig.suptitle(f"{episodes} held-out episodes per tier (95 % intervals)", y=0.915,
                     fontsize=9)
        fig.tight_layout(rect=(0, 0, 1, 0.89))
        with atomic_path(out_dir / "suite.png") as tmp:
            fig.savefig(tmp, dpi=90)
        plt.close(fig)
    return md


def _reused_results(items: list[str], seed: int, episodes: int, ap: argparse.ArgumentParser,
                    suite: bool, models: dict[str, Any], env_id: str,
                    env_kwargs: dict[str, Any]) -> dict[Any, tuple[dict[str, Any],
                                                                   list[EpisodeResult]]]:
    """``--results`` values: NAME=FILES (or NAME@TIER=FILES with ``--suite``), each FILES one
    or several evaluation files over disjoint seed ranges, merged. A file of another task (env
    id, overrides, time limit), other seeds or an unknown controller is refused; an unreadable
    one is an error naming it."""
    reused: dict[Any, tuple[dict[str, Any], list[EpisodeResult]]] = {}
    for item in items:
        key, _, paths = item.partition("=")
        files = [p for p in paths.split(",") if p]
        if not files:
            ap.error(f"--results: expected NAME=FILE[,FILE...], got {item!r}")
        name, _, tier = key.partition("@")
        if suite:
            if tier not in morph_gym.TIERS:
                ap.error(f"--results: with --suite expected NAME@TIER=FILE[,FILE...] with TIER "
                         f"in {sorted(morph_gym.TIERS)}, got {item!r}")
            key = (name, tier)
        if name not in models:
            ap.error(f"--results: unknown controller {name!r} (expected one of {sorted(models)})")
        eps: list[EpisodeResult] = []
        try:
            meta = read_results(files[0])
            if suite or len(files) > 1:       # the suite bins episodes: it needs them
                data, eps = merge_results(files)
        except (OSError, ValueError) as e:
            ap.error(f"--results: {paths}: {e}")
        if len(files) == 1:      # one run: its own summary (and machine) as it was written
            data = {k: v for k, v in meta.items() if k not in ("episode_results", "compute_hist")}
        # a run the benchmark saved (saved_evaluation) records its task in its run_key
        run = meta.get("run_key") or {}
        for k in ("seed", "env_id", "overrides", "max_episode_steps"):
            if k not in meta and k in run:
                meta[k] = run[k]
                data.setdefault(k, run[k])
        if data.get("seed") != seed or data.get("episodes") != episodes:
            ap.error(f"--results: {paths} has seed {data.get('seed')} / {data.get('episodes')} "
                     f"episodes, the benchmark {seed} / {episodes}")
        want = morph_gym.TIERS[tier] if suite else env_id
        got = {"env_id": meta.get("env_id") or "MorphEntrance-v0",     # older files: the default
               "overrides": meta.get("overrides"),
               "max_episode_steps": meta.get("max_episode_steps")}
        own = controller_env_kwargs(name, env_kwargs)
        for field, expected in (("env_id", want), ("overrides", own.get("overrides")),
                                ("max_episode_steps", env_kwargs.get("max_episode_steps"))):
            if got[field] != expected:
                ap.error(f"--results: {files[0]} was evaluated with {field} {got[field]!r}, "
                         f"the benchmark's is {expected!r}")
        if "env_config" in run and run["env_config"] != _env_fingerprint(want, own):
            ap.error(f"--results: {files[0]} was evaluated on another config of {want} (its "
                     f"fingerprint {run['env_config']}, today's "
                     f"{_env_fingerprint(want, own)}): the tier changed since")
        for k in ("machine", "policy", "model", "env_id"):
            if k in meta and k not in data:
                data[k] = meta[k]
        data["reused_from"] = files
        reused[key] = (data, eps)
    return reused


def _suite_tiers() -> list[str]:
    """The suite's default tiers: those of the standard observation (a wall tier, e.g.
    ``irregular``, runs with ``--tiers irregular`` and controllers of its own observation)."""
    return [t for t in morph_gym.TIERS if t not in morph_gym.WALL_TIERS]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="morph-gym benchmark", description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--seed", type=int, default=10_000)
    ap.add_argument("--controllers", nargs="+", default=None,
                    help="subset of " + ", ".join(DEFAULT_MODELS) + " (default: all; with "
                         "--suite: " + ", ".join(SUITE_CONTROLLERS) + ")")
    ap.add_argument("--suite", action="store_true",
                    help="every controller on every task tier: suite.md, suite.json, suite.png")
    ap.add_argument("--tiers", nargs="+", choices=list(morph_gym.TIERS), default=None,
                    help="with --suite: the tiers (default: all of the standard observation, "
                         "not the wall tiers)")
    ap.add_argument("--model", action="append", default=[], metavar="NAME=PATH",
                    help="override a checkpoint path, e.g. ppo=runs/ppo/seed_0")
    ap.add_argument("--results", action="append", default=[], metavar="NAME=FILE.json",
                    help="reuse `morph-gym evaluate --output` runs (several files over disjoint "
                         "seed ranges are merged) with the benchmark's seeds and episodes; with "
                         "--suite NAME@TIER=FILE[,FILE...]")
    ap.add_argument("--env-id", default="MorphEntrance-v0",
                    help="the task (a tier: " + ", ".join(morph_gym.TIERS.values()) + ")")
    ap.add_argument("--overrides", type=json.loads, default=None,
                    help="JSON merged over the env config exactly as gym.make(..., overrides=)")
    ap.add_argument("--max-episode-steps", type=int, default=None)
    ap.add_argument("--out", type=Path, default=Path("docs/results"))
    args = ap.parse_args(argv)
    if args.controllers is None:
        args.controllers = list(SUITE_CONTROLLERS if args.suite else DEFAULT_MODELS)
    if args.tiers and not args.suite:
        ap.error("--tiers: only with --suite")
    if args.suite and args.env_id != "MorphEntrance-v0":
        ap.error("--env-id: --suite runs every tier (choose them with --tiers)")
    env_kwargs = {"overrides": args.overrides, "max_episode_steps": args.max_episode_steps}
    try:                                                  # bad input fails before any work
        for env_id in ([morph_gym.TIERS[t] for t in args.tiers or _suite_tiers()]
                       if args.suite else [args.env_id]):
            make_env(env_id, **env_kwargs).close()
    except ValueError as e:
        ap.error(str(e))
    try:
        check_output_path(args.out / ("suite.md" if args.suite else "benchmark.md"))
    except ValueError as e:
        ap.error(str(e).replace("--output", "--out"))
    pin_torch_threads(1)
    models = dict(DEFAULT_MODELS)
    for item in args.model:
        name, _, path = item.partition("=")
        if name not in models or not path:
            ap.error(f"--model: expected NAME=PATH with NAME in {sorted(models)}, got {item!r}")
        models[name] = (models[name][0], path)
    unknown = [c for c in args.controllers if c not in models]
    if unknown:
        ap.error(f"--controllers: unknown {unknown}")
    reused = _reused_results(args.results, args.seed, args.episodes, ap, args.suite, models,
                             args.env_id, env_kwargs)
    command = "morph-gym benchmark " + " ".join(argv if argv is not None else [])
    save_dir = args.out / SAVED_RUNS
    try:
        if args.suite:
            tiers = {t: morph_gym.TIERS[t] for t in (args.tiers or _suite_tiers())}
            chosen = {c: models[c] for c in args.controllers}
            results, eps, skipped, failed = run_suite(chosen, tiers, args.episodes, args.seed,
                                                      env_kwargs, reused, save_dir)
            md = write_suite_report(results, eps, skipped + [f"FAILED {f}" for f in failed],
                                    args.out, command.strip(), args.episodes, args.seed, tiers)
        else:
            reused = {k: v[0] for k, v in reused.items()}
            chosen = {c: models[c] for c in args.controllers if c not in reused}
            results, skipped, failed = run_benchmark(chosen, args.episodes, args.seed,
                                                     env_kwargs, args.env_id, save_dir)
            results = {c: reused.get(c) or results.get(c) for c in args.controllers
                       if c in reused or c in results}
            md = write_report(results, skipped + [f"FAILED {f}" for f in failed], args.out,
                              command.strip(), args.episodes, args.seed, args.env_id)
    except KeyboardInterrupt:
        print(f"benchmark: interrupted; the evaluations that finished are saved under "
              f"{save_dir}: the same command resumes from them", file=sys.stderr)
        return 130
    print(md.read_text())
    for f in failed:
        print(f"benchmark: FAILED {f}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
