"""``morph-gym train {ppo,sac,td3,bc,dagger} --config FILE [--seeds S ...] [--out DIR]
[--steps N] [--ray]``: one run directory per seed (``runs/ALGO/seed_S`` by default); ``--ray``
runs the seeds as Ray tasks ($RAY_ADDRESS, else a local instance), each writing its own run."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from morph_gym_baselines import IMITATION_KINDS as IMITATION, RL_KINDS as RL, load_training_config

__all__ = ["main", "train_one", "RL", "IMITATION"]


def train_one(algo: str, config: dict[str, Any], out: str | Path, seed: int,
              progress: bool = True) -> str:
    """Train one seed of ``algo`` into ``out``; returns the saved model's path."""
    if algo in RL:
        from morph_gym_baselines.rl import train
    else:
        from morph_gym_baselines.imitation import train
    return str(train(algo, config, Path(out), seed, progress=progress))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="morph-gym train", description=__doc__)
    ap.add_argument("algo", choices=RL + IMITATION)
    ap.add_argument("--config", type=Path, help="YAML (default: configs/train/ALGO.yaml)")
    ap.add_argument("--seed", type=int, default=None, help="one seed (default 0)")
    ap.add_argument("--seeds", type=int, nargs="+", help="several seeds, one run each")
    ap.add_argument("--out", type=Path,
                    help="run directory (one seed; default runs/ALGO/seed_S); with several "
                         "seeds, the parent of their seed_S folders (default runs/ALGO)")
    ap.add_argument("--steps", type=int, help="override total_timesteps (RL)")
    ap.add_argument("--ray", action="store_true", help="run the seeds as Ray tasks")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.seed is not None and args.seeds:
        ap.error("--seed and --seeds: give one of them")
    seeds = args.seeds or [0 if args.seed is None else args.seed]
    if min(seeds) < 0 or len(set(seeds)) != len(seeds):
        ap.error(f"--seeds: expected distinct seeds >= 0, got {seeds}")
    path = args.config or Path("configs/train") / f"{args.algo}.yaml"
    try:
        config = load_training_config(path)
    except ValueError as e:
        ap.error(str(e))
    if args.steps:
        if args.algo not in RL:
            ap.error("--steps: RL only (imitation budgets are in the config)")
        config["total_timesteps"] = args.steps
    if len(seeds) == 1:
        outs = [args.out or Path("runs") / args.algo / f"seed_{seeds[0]}"]
    else:
        outs = [(args.out or Path("runs") / args.algo) / f"seed_{s}" for s in seeds]
    jobs = [(args.algo, config, str(o), s, not args.no_progress and not args.ray)
            for o, s in zip(outs, seeds)]
    if args.ray:
        from morph_gym.distributed import map_ray

        models = map_ray(train_one, jobs, desc="train")
    else:
        models = []
        try:
            for job in jobs:
                models.append(train_one(*job))
        except KeyboardInterrupt as e:
            for m in models:
                print(f"saved {m}")
            print(f"train: interrupted. {e}" if str(e) else "train: interrupted",
                  file=sys.stderr)
            return 130
    for m in models:
        print(f"saved {m}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
