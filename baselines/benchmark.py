"""``morph-gym benchmark``: every controller on the same held-out episodes, one table.

Each controller is evaluated with :func:`morph_gym.evaluate.evaluate` on episodes seeded
``seed .. seed + episodes - 1`` (default 10000..10499; every training run uses seeds below 10000).
Writes ``docs/results/benchmark.md``, ``benchmark.json``, ``benchmark.csv`` and ``benchmark.png``.
Controllers whose checkpoint is missing are listed as skipped, never silently dropped.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from pathlib import Path
from typing import Any


import morph_gym
from morph_gym.evaluate import evaluate, make_env, make_policy, merge_results
from morph_gym.system import machine_description, pin_torch_threads

__all__ = ["DEFAULT_MODELS", "run_benchmark", "write_report", "main"]

# controller -> (policy kind, checkpoint); None: needs none
DEFAULT_MODELS: dict[str, tuple[str, str | None]] = {
    "nmpc": ("nmpc", None),
    "dagger": ("dagger", "checkpoints/dagger"),
    "dagger_seed1": ("dagger", "checkpoints/dagger_seed1"),
    "dagger_seed2": ("dagger", "checkpoints/dagger_seed2"),
    "dagger_12net": ("dagger", "checkpoints/dagger_12net"),
    "dagger_3net": ("dagger", "checkpoints/dagger_3net"),
    "bc": ("bc", "checkpoints/bc"),
    "ppo": ("ppo", "checkpoints/ppo"),
    "ppo_seed1": ("ppo", "checkpoints/ppo_seed1"),
    "ppo_seed2": ("ppo", "checkpoints/ppo_seed2"),
    "ppo_penalty50": ("ppo", "checkpoints/ppo_penalty50"),
    "ppo_expert_resets": ("ppo", "checkpoints/ppo_expert_resets"),
    "ppo_expert_resets_seed1": ("ppo", "checkpoints/ppo_expert_resets_seed1"),
    "ppo_expert_resets_seed2": ("ppo", "checkpoints/ppo_expert_resets_seed2"),
    "sac": ("sac", "checkpoints/sac"),
    "sac_seed1": ("sac", "checkpoints/sac_seed1"),
    "td3": ("td3", "checkpoints/td3"),
    "td3_seed1": ("td3", "checkpoints/td3_seed1"),
    "td3_seed2": ("td3", "checkpoints/td3_seed2"),
    "random": ("random", None),
}


def run_benchmark(controllers: dict[str, tuple[str, str | None]], episodes: int, seed: int,
                  env_kwargs: dict[str, Any] | None = None, env_id: str = "MorphEntrance-v0"
                  ) -> tuple[dict[str, Any], list[str]]:
    """Evaluate each controller on ``make_env(env_id, **env_kwargs)``; returns
    ({name: summary}, [skipped with reason])."""
    results, skipped = {}, []
    for name, (kind, model) in controllers.items():
        if model is not None and not Path(model).exists():
            skipped.append(f"{name}: no checkpoint at {model}")
            continue
        env = make_env(env_id, **(env_kwargs or {}))
        try:
            policy = make_policy(kind, env, model)
        except (ImportError, ValueError) as e:
            skipped.append(f"{name}: {e}")
            continue
        t0 = time.time()
        summary, _ = evaluate(policy, episodes, seed, env=env)
        summary["wall_seconds"] = time.time() - t0
        summary["model"] = model
        if hasattr(policy, "stats"):
            summary["policy_stats"] = policy.stats
        results[name] = summary
        env.close()
    return results, skipped


def _rate(s: dict[str, Any], key: str) -> str:
    v, (lo, hi) = s[key], s[key + "_ci95"]
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{100 * v:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]"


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
              "mean abs action change | compute ms mean / p95 | compute vs NMPC |")
    lines = [
        "# Benchmark: every controller on the same held-out episodes", "",
        f"{episodes} episodes of `{env_id}`, seeds {seed}..{seed + episodes - 1} "
        "(disjoint from every training seed). Machine: " + machine + ".", "",
        f"Command: `{command}`", "", header, "|" + "---|" * 9]
    rows = []
    ref = results.get("nmpc", {}).get("compute_ms_mean")
    ref_machine = results.get("nmpc", {}).get("machine") or here
    for name, s in results.items():
        # how many times cheaper per action than the expert (the DAgger target is >= 100x),
        # only between runs on the same machine
        same = (s.get("machine") or here) == ref_machine
        ratio = (f"{ref / s['compute_ms_mean']:.0f}x cheaper" if ref and name != "nmpc" and same
                 and s["compute_ms_mean"] > 0 else "" if same else "other machine")
        ttg = "n/a" if math.isnan(s["time_to_goal_mean"]) else f"{s['time_to_goal_mean']:.2f}"
        lines.append(
            f"| {name} | {_rate(s, 'success_rate_passable')} | "
            f"{_rate(s, 'success_rate_impassable')} | {_rate(s, 'collision_rate')} | "
            f"{s['clearance_min']:.3f} / {s['clearance_mean']:.3f} | {ttg} | "
            f"{s['action_change_mean']:.3f} | {s['compute_ms_mean']:.3f} / "
            f"{s['compute_ms_p95']:.3f} | {ratio} |")
        rows.append({"controller": name, **{k: v for k, v in s.items()
                                              if not isinstance(v, (dict, list))}})
    if len(machines) > 1:
        lines += ["", "Measured on:", ""]
        for m in machines:
            names = [n for n, r in results.items() if (r.get("machine") or here) == m]
            lines.append(f"- {m}: {', '.join(names)}")
    if skipped:
        lines += ["", "Not evaluated:", ""] + [f"- {s}" for s in skipped]
    lines += ["", "Success on passable scenarios: every entrance passed and the final goal "
              "reached without collision. Safe stop: no collision and held in front of the "
              "impassable wall at the end. Collision: wall contact (the honest geometric check), "
              "ground contact or leaving the flight box, over all episodes.", ""]
    md = out_dir / "benchmark.md"
    md.write_text("\n".join(lines))
    (out_dir / "benchmark.json").write_text(json.dumps(
        {"episodes": episodes, "seed": seed, "command": command, "machine": machine,
         "results": results, "skipped": skipped}, indent=2, default=float))
    if rows:
        with open(out_dir / "benchmark.csv", "w", newline="") as fh:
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
        fig.savefig(out_dir / "benchmark.png", dpi=90)
        plt.close(fig)
    return md


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="morph-gym benchmark", description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--seed", type=int, default=10_000)
    ap.add_argument("--controllers", nargs="+", default=list(DEFAULT_MODELS),
                    help="subset of " + ", ".join(DEFAULT_MODELS))
    ap.add_argument("--model", action="append", default=[], metavar="NAME=PATH",
                    help="override a checkpoint path, e.g. ppo=runs/ppo/seed_0")
    ap.add_argument("--results", action="append", default=[], metavar="NAME=FILE.json",
                    help="reuse `morph-gym evaluate --output` runs (several files over disjoint "
                         "seed ranges are merged) with the benchmark's seeds and episodes")
    ap.add_argument("--env-id", default="MorphEntrance-v0",
                    help="the task (a tier: " + ", ".join(morph_gym.TIERS.values()) + ")")
    ap.add_argument("--overrides", type=json.loads, default=None,
                    help="JSON merged over the env config exactly as gym.make(..., overrides=)")
    ap.add_argument("--max-episode-steps", type=int, default=None)
    ap.add_argument("--out", type=Path, default=Path("docs/results"))
    args = ap.parse_args(argv)
    env_kwargs = {"overrides": args.overrides, "max_episode_steps": args.max_episode_steps}
    try:
        make_env(args.env_id, **env_kwargs).close()       # bad input fails before any work
    except ValueError as e:
        ap.error(str(e))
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
    reused: dict[str, Any] = {}
    for item in args.results:
        name, _, paths = item.partition("=")
        files = [p for p in paths.split(",") if p]
        if not files:
            ap.error(f"--results: expected NAME=FILE[,FILE...], got {item!r}")
        if len(files) > 1:
            try:
                data, _ = merge_results(files)
            except ValueError as e:
                ap.error(str(e))
        else:
            data = json.loads(Path(files[0]).read_text())
            data.pop("episode_results", None)
            data.pop("compute_hist", None)
        if data.get("seed") != args.seed or data.get("episodes") != args.episodes:
            ap.error(f"--results: {paths} has seed {data.get('seed')} / {data.get('episodes')} "
                     f"episodes, the benchmark {args.seed} / {args.episodes}")
        data["reused_from"] = files
        reused[name] = data
    chosen = {c: models[c] for c in args.controllers if c not in reused}
    results, skipped = run_benchmark(chosen, args.episodes, args.seed, env_kwargs, args.env_id)
    results = {c: reused.get(c) or results.get(c) for c in args.controllers
               if c in reused or c in results}
    command = "morph-gym benchmark " + " ".join(argv if argv is not None else [])
    md = write_report(results, skipped, args.out, command.strip(), args.episodes, args.seed,
                      args.env_id)
    print(md.read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
