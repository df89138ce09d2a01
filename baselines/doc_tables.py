"""Tables in the README and docs, rendered from the results files they report.

A Markdown file holds a rendered table between ``<!-- table: NAME -->`` and ``<!-- /table -->``;
:data:`TABLES` maps each NAME to the function that renders it from the results files now.
``python -m morph_gym_baselines.doc_tables`` rewrites every such block in ``README.md`` and
``docs/**/*.md``; ``--check`` changes nothing and exits 1 naming each block that differs from
what its results files give (the test suite runs it), so no table is edited by hand.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Callable
from morph_gym.files import write_text

__all__ = ["TABLES", "ROOT", "render", "documents", "main"]

ROOT = Path(__file__).resolve().parent.parent        # the repository (an editable install)
_BLOCK = re.compile(r"(<!-- table: (?P<name>[\w.-]+) -->\n)(?P<body>.*?)(<!-- /table -->)", re.S)


def _json(rel: str) -> dict:
    """A results file of the repository, its metrics restored (``ValueError`` naming it if it is
    unreadable)."""
    from morph_gym.evaluate import read_results

    return read_results(ROOT / rel)


def _sensors_bench() -> str:
    from morph_gym.bench import sensor_markdown

    return sensor_markdown(_json("docs/results/sensors/bench.json"))


# the three rates every outcome cell shows, in this order: passable success / safe stops /
# collisions
RATES = ("success_rate_passable", "success_rate_impassable", "collision_rate")


def _machine(description: str, *fields: str) -> str:
    """The named ``fields`` (``cpu``, ``cores``, ``threads``) of a
    :func:`morph_gym.system.machine_description` string, joined as it joins them."""
    parts = dict(zip(("cpu", "cores", "threads"), description.split(", ")))
    return ", ".join(parts[f] for f in fields)


def _pct(x: float) -> str:
    """A rate in percent, one decimal; 0 and 100 without one."""
    v = f"{100.0 * x:.1f}"
    return v[:-2] if v in ("0.0", "100.0") else v


# the README's tier table: the suite's controllers it shows, and their column titles
README_SUITE_COLUMNS = {
    "nmpc": "NMPC expert",
    "dagger": "DAgger (`checkpoints/dagger`)",
    "dagger_tiers": "DAgger, all tiers (`checkpoints/dagger_tiers`, 4 networks averaged)",
    "bc": "BC (`checkpoints/bc`)",
    "ppo": "PPO (`checkpoints/ppo`)",
    "ppo_from_dagger": "PPO from DAgger (`checkpoints/ppo_from_dagger`)",
    "td3": "TD3 (`checkpoints/td3`)",
    "sac_nstep": "SAC, 5-step returns (`checkpoints/sac_nstep`, seed 0)",
}


# the README's headline table: (label, the benchmark's controllers of the row: the published
# one first, then its other seeds)
README_BENCHMARK = (
    ("NMPC expert (exact, RTI)", ("nmpc",)),
    ("DAgger (one 3x128 network, compiled forward pass; published seed 0)", ("dagger",)),
    ("the same recipe, seeds 1 / 2", ("dagger_seed1", "dagger_seed2")),
    ("DAgger (12-network 3x256 ensemble, `dagger_12net`)", ("dagger_12net",)),
    ("BC", ("bc",)),
    ("PPO from scratch (5e7 steps, 1024 envs; seed 0 published, chosen on validation / seeds 1, "
     "2)", ("ppo", "ppo_seed1", "ppo_seed2")),
    ("DAgger on every tier (`checkpoints/dagger_tiers`, four 3x128 networks averaged)",
     ("dagger_tiers",)),
    ("DAgger on every tier, one network (`checkpoints/dagger_tiers_single`, 3x128)",
     ("dagger_tiers_single",)),
    ("PPO from the single-network all-tier DAgger student (1e7 steps, "
     "`checkpoints/ppo_from_dagger`)", ("ppo_from_dagger",)),
    ("TD3 (3e6 steps, 64 envs; seed 0 published, chosen on validation / seeds 1, 2)",
     ("td3", "td3_seed1", "td3_seed2")),
    ("SAC (3e6 steps, 64 envs; seed 0 published / seeds 1, 2)", ("sac", "sac_seed1", "sac_seed2")),
    ("SAC with 5-step returns (`checkpoints/sac_nstep`; seed 0 published, chosen on validation / "
     "seeds 1, 2)", ("sac_nstep", "sac_nstep_seed1", "sac_nstep_seed2")))


def _readme_benchmark() -> str:
    """The README's headline rows of docs/results/benchmark.json: the rates of each row's
    controllers (seeds joined by ``/``), their compute per action and where it was measured."""
    from morph_gym_baselines.benchmark import compute_ratio

    res = _json("docs/results/benchmark.json")["results"]
    out = ["| controller | success passable | safe stop impassable | collisions | compute / "
           "action | measured on |", "|---|---:|---:|---:|---:|---|"]
    for label, names in README_BENCHMARK:
        rows = [res[n] for n in names if n in res]
        if not rows:
            continue
        rates = [" / ".join(_pct(r[k]) for r in rows) + " %" for k in RATES]
        ms = [r["compute_ms_mean"] for r in rows]
        if names == ("nmpc",):
            compute = (f"{ms[0]:.2f} ms (p99 {rows[0]['compute_ms_p99']:.1f}, max "
                       f"{rows[0]['compute_ms_max']:.1f})")
        elif len(rows) == 1:
            ratio = compute_ratio(res, names[0])
            compute = f"{ms[0]:.3g} ms" + (f": {ratio}" if ratio.endswith("cheaper") else "")
        else:
            compute = f"{min(ms):.3g}-{max(ms):.3g} ms"
        machines = sorted({_machine(r["machine"], "cpu", "threads") for r in rows})
        out.append(f"| {label} | " + " | ".join(rates) + f" | {compute} | {'; '.join(machines)} |")
    return "\n".join(out) + "\n"


def _suite_tiers() -> str:
    """Passable success / safe stops / collisions (%) of the README's controllers on every tier
    of ``docs/results/suite.json``."""
    suite = _json("docs/results/suite.json")
    names = [n for n in README_SUITE_COLUMNS
             if any(n in per for per in suite["results"].values())]
    out = ["| tier | " + " | ".join(README_SUITE_COLUMNS[n] for n in names) + " |",
           "|---|" + "---|" * len(names)]
    for tier, per in suite["results"].items():
        cells = [_rate_cell(per[n]) if n in per else "-" for n in names]
        out.append(f"| {tier} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _bench_sim() -> str:
    from morph_gym.bench import sim_markdown

    return sim_markdown(_json("docs/results/bench_sim.json"))


def _depth_heldout() -> str:
    """The depth student against the expert on every tier (docs/results/depth/summary.json)."""
    rows = _json("docs/results/depth/summary.json")["results"]["clean"]["dagger_depth"]
    # (no compute column: these evaluations ran beside training; the student's compute is
    # measured alone, docs/results/depth/compute.json)
    out = ["| tier | passable / impassable | success passable % [95 % CI] | safe stop impassable "
           "% [95 % CI] | collision % [95 % CI] |",
           "|---|---|---|---|---|"]
    for tier, r in rows.items():
        st, ci, ex = r["student"], r["student_ci95"], r["expert"]
        cells = [f"**{100 * st[k]:.1f}** [{100 * ci[k][0]:.1f}, {100 * ci[k][1]:.1f}] / "
                 f"{100 * ex[k]:.1f}" for k in RATES]
        out.append(f"| {tier} | {r['passable']} / {r['impassable']} | " + " | ".join(cells)
                   + " |")
    return "\n".join(out) + "\n"


DEPTH_NAMES = {"dagger_depth": "depth student", "ppo_depth": "asymmetric PPO (depth)",
               "dagger_depth_nomemory": "depth student, no frame history",
               "dagger_depth_clean": "depth student trained on clean frames",
               "dagger_depth_aux": "depth student with the auxiliary head",
               "dagger_depth_ema": "depth student with averaged weights",
               "dagger_tof": "ToF student", "dagger_blind": "blind student (state only)"}
# the students whose passable episodes' ends are broken down (depth-passable-outcomes)
DEPTH_OUTCOME_STUDENTS = ("dagger_depth", "ppo_depth", "dagger_depth_aux", "dagger_depth_ema")


def _depth_passable_outcomes() -> str:
    """How the depth students' passable episodes end, tier by tier, in the tiers' own configs
    (the per-episode results under docs/results/depth/runs/clean): through every opening, held
    in front of one without contact until the time limit, or in contact with the first or a
    later wall."""
    results = _json("docs/results/depth/summary.json")["results"]["clean"]
    out = ["| controller | tier | passable episodes | through every opening | stopped short, no "
           "contact | collided at the first wall | collided at a later wall |",
           "|---|---|---:|---:|---:|---:|---:|"]
    for name in DEPTH_OUTCOME_STUDENTS:
        for tier, row in results.get(name, {}).items():
            eps = [e for e in _json(row["file"])["episode_results"] if e["passable"]]
            n = len(eps)
            counts = (sum(e["success"] for e in eps),
                      sum(not e["success"] and not e["collision"] for e in eps),
                      sum(e["collision"] and e["entrances_passed"] == 0 for e in eps),
                      sum(e["collision"] and e["entrances_passed"] > 0 for e in eps))
            out.append(f"| {DEPTH_NAMES.get(name, name)} | {tier} | {n} | "
                       + " | ".join(f"{k} ({_pct(k / n) if n else '-'} %)" for k in counts)
                       + " |")
    return "\n".join(out) + "\n"


# the students whose episodes are binned by clearance ratio (depth-by-ratio)
DEPTH_RATIO_STUDENTS = ("dagger_depth", "dagger_depth_ema")


def _depth_by_ratio() -> str:
    """The depth students' held-out episodes on every tier (clean condition) binned by the
    clearance ratio of their tightest opening (the suite's ``RATIO_BINS``): per bin the
    success (a safe stop below 1) and collision rates and the episode count."""
    from morph_gym.rollout import EpisodeResult
    from morph_gym_baselines.benchmark import RATIO_BINS, ratio_bins

    results = _json("docs/results/depth/summary.json")["results"]["clean"]
    bins = list(zip(RATIO_BINS[:-1], RATIO_BINS[1:]))
    heads = [f"< {hi:g}" if lo == 0.0 else f">= {lo:g}" if hi == float("inf") else
             f"{lo:g}-{hi:g}" for lo, hi in bins]
    out = ["| controller | tier | " + " | ".join(heads) + " |",
           "|---|---|" + "---|" * len(bins)]
    for name in DEPTH_RATIO_STUDENTS:
        for tier, row in results.get(name, {}).items():
            eps = [EpisodeResult.from_json(e) for e in _json(row["file"])["episode_results"]]
            cells = [f"{_pct(b['success_rate'])} / {_pct(b['collision_rate'])} ({b['episodes']})"
                     if b["episodes"] else "-" for b in ratio_bins(eps)]
            out.append(f"| {DEPTH_NAMES.get(name, name)} | {tier} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


# the irregular tier's held-out evaluations (docs/results/irregular/): (label, file)
IRREGULAR_CONTROLLERS = (
    ("NMPC expert", "nmpc.json"),
    ("DAgger, `checkpoints/dagger_irregular` (imitation of the expert)", "dagger.json"),
    ("PPO from scratch, `checkpoints/ppo_irregular` (seed 0)", "ppo_irregular.json"))


def _irregular_rl() -> str:
    """The irregular tier's controllers, held out: passable success, safe stops and
    collisions with Wilson 95 % intervals (docs/results/irregular/*.json)."""
    out = ["| controller | passable success % [95 % CI] | safe stops % [95 % CI] | "
           "collisions % [95 % CI] |", "|---|---|---|---|"]
    for label, name in IRREGULAR_CONTROLLERS:
        r = _json(f"docs/results/irregular/{name}")
        out.append(f"| {label} | " + " | ".join(
            f"{_pct(r[k])} [{_pct(r[f'{k}_ci95'][0])}, {_pct(r[f'{k}_ci95'][1])}]"
            for k in RATES) + " |")
    return "\n".join(out) + "\n"


def _depth_ablations() -> str:
    """Every sensor student in every condition, tier by tier: passable success / safe stops /
    collisions (docs/results/depth/summary.json), the expert's row first."""
    results = _json("docs/results/depth/summary.json")["results"]
    first = next(iter(next(iter(results.values())).values()))
    tiers = list(first)
    out = ["| controller | sensor noise | " + " | ".join(tiers) + " |",
           "|---|---|" + "---|" * len(tiers)]
    cell = lambda r: " / ".join(f"{100 * r[k]:.0f}" for k in RATES)  # noqa: E731
    out.append("| NMPC expert (privileged) | - | "
               + " | ".join(cell(first[t]["expert"]) for t in tiers) + " |")
    for condition, label in (("clean", "tier's own"), ("noise", "on")):
        for name, rows in results.get(condition, {}).items():
            out.append(f"| {DEPTH_NAMES.get(name, name)} | {label} | "
                       + " | ".join(cell(rows[t]["student"]) if t in rows else "-"
                                    for t in tiers) + " |")
    return "\n".join(out) + "\n"


def _reward_study() -> str:
    """Returns of passing and of stopping before every wall (docs/results/reward_study.json)."""
    d = _json("docs/results/reward_study.json")
    alts = ["task", *d["alternatives"]]
    names = {"task": "task weights", **{k: ", ".join(f"{w} {v:g}" for w, v in ws.items())
                                        for k, ws in d["alternatives"].items()}}
    out = ["| behaviour | action noise | passable: success / collision % | impassable: safe stop "
           "/ collision % | " + " | ".join(f"G passable / impassable ({names[a]})" for a in alts)
           + " |", "|---|---|---|---|" + "---|" * len(alts)]
    for beh, rows in d["results"].items():
        for sigma, r in rows.items():
            t = r["task"]
            cells = [f"{100 * t['passable']['success']:.0f} / {100 * t['passable']['collision']:.0f}",
                     f"{100 * t['impassable']['success']:.0f} / "
                     f"{100 * t['impassable']['collision']:.0f}"]
            cells += [f"{r[a]['passable']['discounted_return']:.1f} / "
                      f"{r[a]['impassable']['discounted_return']:.1f}" for a in alts]
            out.append(f"| {beh} | {sigma} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _reward_shares() -> tuple[tuple[str, float], ...]:
    """The impassable shares the reward-mix table weighs the behaviours' returns with, each at
    full difficulty: the task's (configs/env/default.yaml) and the RL training configs' (the
    reward study's env, :data:`morph_gym_baselines.reward_study.TASK`)."""
    from morph_gym.params import load_config
    from morph_gym_baselines.reward_study import TASK

    return (("task", load_config().randomization.impassable_share),
            ("training", TASK["randomization"]["impassable_share"]))


def _reward_mix() -> str:
    """The expected discounted return of each behaviour of the reward study over a mix of
    passable and impassable openings, ``s * G_impassable + (1 - s) * G_passable`` at each
    impassable share ``s`` of :func:`_reward_shares` (task weights)."""
    d = _json("docs/results/reward_study.json")
    shares = _reward_shares()
    out = ["| behaviour | action noise | " + " | ".join(
        f"E[G], impassable share {s:g} ({name})" for name, s in shares) + " |",
           "|---|---|" + "---:|" * len(shares)]
    for beh, rows in d["results"].items():
        for sigma, r in rows.items():
            g = {k: r["task"][k]["discounted_return"] for k in ("passable", "impassable")}
            out.append(f"| {beh} | {sigma} | " + " | ".join(
                f"{s * g['impassable'] + (1 - s) * g['passable']:.1f}"
                for _, s in shares) + " |")
    return "\n".join(out) + "\n"


def _bench_rl() -> str:
    """End-to-end RL throughput (docs/results/bench_rl.json, ``python -m
    morph_gym_baselines.bench_rl``): the yardstick, every run of the shipped PPO config (each
    torch thread count) and SB3 PPO at several env counts."""
    d = _json("docs/results/bench_rl.json")
    pend = d["pendulum_steps_per_s"]
    out = [f"Machine: {d['machine']}.", "", "| what | env-steps/s | x Pendulum-v1 |",
           "|---|---:|---:|", f"| Pendulum-v1, one env through `gym.make` | {pend:,.0f} | 1.00 |"]
    for r in d.get("torch_threads") or [{**d["shipped"], "repeat": 0}]:
        threads = r.get("torch_threads") or "as in the config"
        out.append(f"| `{r['command'].split(' (')[0]}`, torch threads {threads}, run "
                   f"{r['repeat'] + 1} ({r['wall_seconds']:.0f} s wall) | "
                   f"{r['steps_per_s']:,.0f} | {r['steps_per_s'] / pend:.2f} |")
    for r in d["sb3_ppo"]:
        out.append(f"| SB3 PPO, {r['n_envs']} envs, n_steps {r['n_steps']}, "
                   f"{'x'.join(map(str, r['net']))}, {r['n_epochs']} epochs | "
                   f"{r['steps_per_s']:,.0f} | {r['steps_per_s'] / pend:.2f} |")
    return "\n".join(out) + "\n"


def _ppo_tiers() -> str:
    """PPO on the tier mix against PPO on the standard tier, held out (docs/results/suite.json):
    the published seed's passable success / safe stops / collisions, and the spread over its
    seeds (``SEED_GROUPS``)."""
    from morph_gym_baselines.benchmark import spread_cell

    suite = _json("docs/results/suite.json")
    out = ["| tier | ppo_tiers (seed 0) | ppo_tiers over its seeds: passable / collisions, mean "
           "[min-max] | ppo (standard tier only) |", "|---|---|---|---|"]
    for tier, per in suite["results"].items():
        if "ppo_tiers" not in per:
            continue
        spread = (suite.get("seed_spread") or {}).get(tier, {}).get("ppo_tiers")
        out.append(f"| {tier} | " + _rate_cell(per["ppo_tiers"])
                   + f" | {spread_cell(spread) or '-'} | "
                   + (_rate_cell(per["ppo"]) if "ppo" in per else "-")
                   + " |")
    return "\n".join(out) + "\n"


# the RL runs whose validation curves the time-to-90 % table reads: (label, run directory)
RL_RUNS = (
    *((f"PPO, standard tier, seed {k}", f"docs/results/rl_runs/ppo_seed_{k}") for k in range(3)),
    *((f"SAC, standard tier, seed {k}", f"docs/results/rl_runs/sac_seed_{k}") for k in range(3)),
    *((f"TD3, standard tier, seed {k}", f"docs/results/rl_runs/td3_seed_{k}") for k in range(3)),
    ("PPO, tier mix, seed 0", "checkpoints/ppo_tiers"),
    ("PPO, tier mix, seed 1", "checkpoints/ppo_tiers_seed1"),
    ("PPO, tier mix, seed 2", "checkpoints/ppo_tiers_seed2"),
    ("PPO, irregular tier, seed 0", "checkpoints/ppo_irregular"),
    ("SAC with the expert's data, tier mix, seed 0", "checkpoints/sac_prior"),
    ("the same with LayerNorm critics, seed 0", "checkpoints/sac_prior_ln"),
    *((f"SAC with 5-step returns, standard tier, seed {k}", f"docs/results/rl_runs/sac_nstep_seed_{k}")
      for k in range(4)),
    ("PPO from the DAgger student, standard tier", "docs/results/rl_runs/ppo_from_dagger"),
    ("asymmetric PPO from the depth student, tier mix", "checkpoints/ppo_depth"))
RL_TARGET = 0.9          # the validation passable success the table times


def _steps(n: float) -> str:
    """Env-steps as 42.0M, 750k or 1,024."""
    return (f"{n / 1e6:.1f}M" if n >= 1e6 else f"{n / 1e3:.0f}k" if n >= 1e4 else f"{n:,.0f}")


def _validations(rel: str) -> list[dict[str, str]]:
    """The validation rows of an RL run's ``progress.csv`` (``ValueError`` if it has none)."""
    import csv

    with (ROOT / rel / "progress.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r.get("eval/success_passable")]
    if not rows:
        raise ValueError(f"{rel}/progress.csv: no validation rows")
    return rows


def _rl_time_to_target() -> str:
    """Each RL run's first validation at >= :data:`RL_TARGET` passable success: its env-steps
    and the wall-clock since the run started (SB3's ``time/time_elapsed``), from the run's
    ``progress.csv``; with its best validation, its length and the machine of its
    ``run.json``."""
    out = [f"| run | validations | first at >= {100 * RL_TARGET:g} % passable: env-steps / "
           "wall-clock | best "
           "validation passable % (at env-steps) | run: env-steps / wall-clock | machine |",
           "|---|---:|---|---|---|---|"]
    for label, rel in RL_RUNS:
        d = ROOT / rel
        rows = _validations(rel)
        hit = next((r for r in rows if float(r["eval/success_passable"]) >= RL_TARGET), None)
        best = max(rows, key=lambda r: float(r["eval/success_passable"]))
        run = _json(f"{rel}/run.json") if (d / "run.json").is_file() else {}
        first = ("never" if hit is None else
                 f"{_steps(float(hit['eval/timesteps']))} / "
                 f"{float(hit['time/time_elapsed']) / 60:.1f} min")
        if not run:          # (a run stopped before it could write one)
            length = f"stopped at {_steps(float(rows[-1]['eval/timesteps']))} / -"
        else:
            stopped = run.get("interrupted_at_timesteps")
            length = (("" if stopped is None else "stopped at ")
                      + f"{_steps(float(stopped or run['total_timesteps']))} / "
                      f"{run['seconds'] / 60:.1f} min")
        machine = _machine(run["machine"], "cpu", "cores") if run else "-"
        top = float(best["eval/success_passable"])
        at = "at every one" if top == 0.0 else f"at {_steps(float(best['eval/timesteps']))}"
        out.append(f"| {label} | {len(rows)} | {first} | {_pct(top)} ({at}) | {length} | "
                   f"{machine} |")
    return "\n".join(out) + "\n"


# SAC from scratch on the standard tier: (label, the change against sac.yaml, the seeds' run
# directories)
SAC_SCRATCH = (
    ("SAC", "none (`configs/train/sac.yaml`)",
     tuple(f"docs/results/rl_runs/sac_seed_{k}" for k in range(3))),
    ("SAC, lower entropy target", "`target_entropy: -21` (`sac_low_entropy.yaml`)",
     ("docs/results/rl_runs/sac_low_entropy_seed_0",)),
    ("SAC, expert-state resets", "`start_states`, half the episodes "
     "(`sac_expert_resets.yaml`)", ("docs/results/rl_runs/sac_expert_resets_seed_0",)),
    ("SAC, the task's impassable share", "`impassable_share: 0.2` (`sac_task_share.yaml`)",
     tuple(f"docs/results/rl_runs/sac_task_share_seed_{k}" for k in range(2))),
    ("SAC at TD3's learning rate", "`learning_rate: 0.001` (`sac_lr.yaml`)",
     ("docs/results/rl_runs/sac_lr_seed_0",)),
    ("SAC, 5-step returns", "`n_steps: 5` (`sac_nstep.yaml`)",
     tuple(f"docs/results/rl_runs/sac_nstep_seed_{k}" for k in range(4))))


def _sac_from_scratch() -> str:
    """Each SAC-from-scratch run's validation curve (passable success, safe stops and
    collisions at every validation) from its ``progress.csv``."""
    keys = ("success_passable", "safe_stop", "collision")
    cell = lambda r: "/".join(f"{100 * float(r[f'eval/{k}']):.0f}" for k in keys)  # noqa: E731
    out = ["| run | change against sac.yaml | seed | passable / safe stops / collisions % at "
           "each validation (every 250k env-steps) | last validation at |",
           "|---|---|---:|---|---:|"]
    for label, change, runs in SAC_SCRATCH:
        for seed, rel in enumerate(runs):
            rows = _validations(rel)[1:]          # the first is the untrained policy's
            out.append(f"| {label} | {change} | {seed} | " + " · ".join(map(cell, rows))
                       + f" | {_steps(float(rows[-1]['eval/timesteps']))} |")
    return "\n".join(out) + "\n"


def _sac_noise() -> str:
    """The trained SAC policies' own noise on the states they visit
    (docs/results/policy_noise.json, ``python -m morph_gym_baselines.policy_noise``)."""
    d = _json("docs/results/policy_noise.json")
    out = ["| model | states | pre-tanh std: mean [quartiles] | std on the action: mean "
           "[quartiles] |", "|---|---:|---|---|"]
    for model, r in d["results"].items():
        cells = [f"{r[k]['mean']:.3f} [" + ", ".join(f"{q:.3f}" for q in r[k]["quartiles"])
                 + "]" for k in ("pre_tanh_std", "action_std")]
        out.append(f"| `{model}` | {r['states']:,} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


# the prior-data SAC runs of the suite, and their labels (sac-prior)
SAC_PRIOR = (("sac_prior", "SAC with the expert's data"),
             ("sac_prior_ln", "the same with LayerNorm critics"))


def _sac_prior() -> str:
    """The prior-data SAC runs held out on every tier of the suite (docs/results/suite.json):
    passable success / safe stops / collisions, beside the expert."""
    suite = _json("docs/results/suite.json")
    out = ["| tier | NMPC expert | " + " | ".join(label for _, label in SAC_PRIOR) + " |",
           "|---|---|" + "---|" * len(SAC_PRIOR)]
    for tier, per in suite["results"].items():
        out.append(f"| {tier} | {_rate_cell(per['nmpc'])} | "
                   + " | ".join(_rate_cell(per[n]) if n in per else "-" for n, _ in SAC_PRIOR)
                   + " |")
    return "\n".join(out) + "\n"


# the memory ablation's students: (label, checkpoint directory)
DEPTH_MEMORY = (("frame stack", "checkpoints/dagger_depth"),
                ("no frame history", "checkpoints/dagger_depth_nomemory"),
                ("frame stack", "checkpoints/dagger_depth_clean"),
                ("frame stack", "checkpoints/dagger_depth_aux"),
                ("frame stack", "checkpoints/dagger_depth_ema"))


def _depth_memory() -> str:
    """The depth students with and without frame history, and trained on noisy or clean
    frames, on the validation seeds (what chose between them): the per-iteration validation
    score over the run, and the kept iterate's score on 40 validation episodes of each tier
    (every run chose it by ``imitation reselect``)."""
    from morph_gym_baselines.imitation import validation_score

    out = ["| memory | frame lags | training frames | auxiliary head (loss weight) | weights kept "
           "by each fit | iterations | per-iteration validation score (10 episodes per "
           "tier, pooled; at most 2): mean [min, max] | kept iterate | its score on 40 validation "
           "episodes per tier (summed over the tiers; at most 10) |",
           "|---|---|---|---|---|---:|---|---:|---:|"]
    for label, path in DEPTH_MEMORY:
        meta = _json(f"{path}/dagger.json")
        r = meta["result"]
        rows = [row for row in r["iterations"] if row["iteration"] >= 1]
        v = [validation_score(row) for row in rows]
        lags = meta["config"]["network"]["depth"]["frame_lags"]
        kept = r["kept_iteration"]
        depth_noise = (((meta["config"].get("env") or {}).get("overrides") or {})
                       .get("sensors", {}).get("depth", {}).get("noise", {}).get("enabled"))
        frames = "clean" if depth_noise is False else "noisy"
        aux = float(meta["config"]["network"]["depth"].get("aux_weight", 0.0))
        ema = float(meta["config"]["training"].get("ema_decay", 0.0))
        out.append(f"| {label} | {', '.join(map(str, lags))} | {frames} | "
                   f"{f'yes ({aux:g})' if aux > 0 else 'no'} | "
                   f"{f'moving average (decay {ema:g})' if ema > 0 else 'the last step'} | "
                   f"{len(rows)} | "
                   f"{sum(v) / len(v):.2f} [{min(v):.2f}, {max(v):.2f}] | {kept} | "
                   f"{r['candidates_validation'][str(kept)]:.2f} |")
    return "\n".join(out) + "\n"


def _paper_random() -> str:
    """Both NMPC formulations on the paper runner's seeded random episodes."""
    from morph_gym.nmpc.paper import compare_table

    return compare_table(_json("docs/paper/random.json")) + "\n"


# the rigid-body expert's validation: latency_steps tried, the tiers it was chosen on
RIGID_LATENCIES = (0, 1, 2, 3)
RIGID_VALIDATION_TIERS = ("MorphEntrance-v0", "MorphEntranceTight-v0", "MorphEntranceNoisy-v0")
RIGID_VALIDATION = "docs/results/rigid_body/validation/nmpc_latency{L}_{env_id}.json"
# then its thrust adaptation: the gains tried at each of the two best latencies (gain 0: the
# latency table's runs)
RIGID_ADAPTATION = {3: ("0", "0.02", "0.05", "0.1", "0.2", "0.3", "0.5"),
                    2: ("0", "0.05", "0.1", "0.2")}
RIGID_ADAPTED = "docs/results/rigid_body/validation/nmpc_latency{L}_adapt{g}_{env_id}.json"


def _rate_cell(r: dict) -> str:
    return " / ".join(_pct(r[k]) for k in RATES)


def _validation_table(label: str, rows: list[tuple[str, list[str]]]) -> str:
    """One row per setting: its validation runs on :data:`RIGID_VALIDATION_TIERS` (passable
    success / safe stops / collisions, %), pooled, and the pooled validation score (the one
    DAgger keeps its iterates by) that chose among them."""
    from morph_gym_baselines.imitation import validation_score

    out = [f"| {label} | " + " | ".join(f"`{t}`" for t in RIGID_VALIDATION_TIERS)
           + " | pooled: passable / safe stops / collisions | pooled score |",
           "|---:|" + "---|" * (len(RIGID_VALIDATION_TIERS) + 1) + "---:|"]
    for setting, files in rows:
        runs = [_json(f) for f in files]
        npass = sum(r["passable_episodes"] for r in runs)
        nimp = sum(r["impassable_episodes"] for r in runs)
        pooled = {"success_rate_passable": sum(r["success_rate_passable"] * r["passable_episodes"]
                                               for r in runs) / npass,
                  "success_rate_impassable": sum(r["success_rate_impassable"]
                                                 * r["impassable_episodes"] for r in runs) / nimp,
                  "collision_rate": sum(r["collision_rate"] * r["episodes"] for r in runs)
                  / sum(r["episodes"] for r in runs)}
        out.append(f"| {setting} | " + " | ".join(_rate_cell(r) for r in runs) + f" | "
                   f"{_rate_cell(pooled)} | {validation_score(pooled):.3f} |")
    return "\n".join(out) + "\n"


def _rigid_latency() -> str:
    """The expert on the rigid body with each latency compensation, on the validation seeds."""
    return _validation_table("NMPC `latency_steps`", [
        (str(L), [RIGID_VALIDATION.format(L=L, env_id=t) for t in RIGID_VALIDATION_TIERS])
        for L in RIGID_LATENCIES])


def _rigid_adaptation() -> str:
    """The expert with each latency compensation and thrust-adaptation gain tried, on the
    validation seeds."""
    def files(L: int, g: str) -> list[str]:
        return [RIGID_VALIDATION.format(L=L, env_id=t) if g == "0" else
                RIGID_ADAPTED.format(L=L, g=g, env_id=t) for t in RIGID_VALIDATION_TIERS]

    return _validation_table("NMPC `latency_steps`, `thrust_adaptation`", [
        (f"{L}, {g}", files(L, g)) for L, gains in RIGID_ADAPTATION.items() for g in gains])


# the model-gap table's controllers (those of the rigid-body suite), in order
MODEL_GAP_CONTROLLERS = ("nmpc", "nmpc_rigid", "dagger", "dagger_tiers", "dagger_tiers_single",
                         "dagger_tiers_rigid", "dagger_tiers_rigid_history", "bc", "bc_tiers",
                         "ppo", "ppo_from_dagger", "ppo_tiers", "sac", "sac_prior", "td3",
                         "dagger_depth", "ppo_depth", "dagger_tof", "dagger_blind", "random")


def _model_gap() -> str:
    """Every controller on every tier on the paper model (docs/results/suite.json) and on the
    rigid body (docs/results/rigid_body/suite.json): passable success / safe stops / collisions
    (%), paper -> rigid body."""
    paper = _json("docs/results/suite.json")["results"]
    rigid = _json("docs/results/rigid_body/suite.json")["results"]
    tiers = list(rigid)
    out = ["| controller | " + " | ".join(tiers) + " |", "|---|" + "---|" * len(tiers)]
    for name in MODEL_GAP_CONTROLLERS:
        if not any(name in rigid[t] for t in tiers):
            continue
        cells = []
        for t in tiers:
            a = _rate_cell(paper[t][name]) if name in paper.get(t, {}) else "-"
            b = _rate_cell(rigid[t][name]) if name in rigid[t] else "-"
            cells.append(f"{a} → **{b}**")
        out.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _bench_dynamics() -> str:
    from morph_gym.bench import dynamics_markdown

    return dynamics_markdown(_json("docs/results/rigid_body/bench.json"))


# table name -> the function rendering it (Markdown, ending in a newline) from results files
TABLES: dict[str, Callable[[], str]] = {
    "sensors-bench": _sensors_bench,
    "suite-tiers": _suite_tiers,
    "readme-benchmark": _readme_benchmark,
    "paper-random": _paper_random,
    "bench-sim": _bench_sim,
    "bench-rl": _bench_rl,
    "depth-heldout": _depth_heldout,
    "depth-ablations": _depth_ablations,
    "depth-passable-outcomes": _depth_passable_outcomes,
    "depth-by-ratio": _depth_by_ratio,
    "depth-memory": _depth_memory,
    "ppo-tiers": _ppo_tiers,
    "sac-prior": _sac_prior,
    "sac-from-scratch": _sac_from_scratch,
    "sac-noise": _sac_noise,
    "irregular-rl": _irregular_rl,
    "rl-time-to-target": _rl_time_to_target,
    "reward-study": _reward_study,
    "reward-mix": _reward_mix,
    "rigid-latency": _rigid_latency,
    "rigid-adaptation": _rigid_adaptation,
    "model-gap": _model_gap,
    "bench-dynamics": _bench_dynamics,
}


def render(text: str, where: str = "") -> str:
    """``text`` with every table block re-rendered; ``ValueError`` for an unknown name."""
    def one(m: re.Match) -> str:
        name = m.group("name")
        if name not in TABLES:
            raise ValueError(f"{where}: unknown table {name!r} (known: {sorted(TABLES)})")
        return m.group(1) + TABLES[name]() + m.group(4)

    return _BLOCK.sub(one, text)


def documents(root: Path = ROOT) -> list[Path]:
    """The Markdown files that may hold tables: README.md and docs/**/*.md."""
    return [p for p in [root / "README.md", *sorted((root / "docs").rglob("*.md"))] if p.is_file()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.doc_tables",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true",
                    help="change nothing; exit 1 if a rendered table differs from its results")
    args = ap.parse_args(argv)
    stale = []
    for path in documents():
        old = path.read_text()
        new = render(old, str(path))
        if new != old:
            stale.append(path)
            if not args.check:
                write_text(path, new)
    for path in stale:
        print(f"{'stale' if args.check else 'rendered'}: {path.relative_to(ROOT)}",
              file=sys.stderr if args.check else sys.stdout)
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    raise SystemExit(main())
