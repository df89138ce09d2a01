"""``morph-gym train {ppo,sac,td3,bc,dagger} --config FILE [--seed S] [--out DIR] [--steps N]``."""

from __future__ import annotations

import argparse
from pathlib import Path


__all__ = ["main", "RL", "IMITATION"]

from morph_gym_baselines import IMITATION_KINDS as IMITATION, RL_KINDS as RL, load_training_config


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="morph-gym train", description=__doc__)
    ap.add_argument("algo", choices=RL + IMITATION)
    ap.add_argument("--config", type=Path, help="YAML (default: configs/train/ALGO.yaml)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, help="run directory (default: runs/ALGO/seed_S)")
    ap.add_argument("--steps", type=int, help="override total_timesteps (RL)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    path = args.config or Path("configs/train") / f"{args.algo}.yaml"
    if not path.is_file():
        ap.error(f"--config: no such file {path}")
    try:
        config = load_training_config(path)
    except ValueError as e:
        ap.error(str(e))
    out = args.out or Path("runs") / args.algo / f"seed_{args.seed}"
    if args.algo in RL:
        from morph_gym_baselines.rl import train

        if args.steps:
            config["total_timesteps"] = args.steps
        model = train(args.algo, config, out, args.seed, progress=not args.no_progress)
    else:
        from morph_gym_baselines.imitation import train

        model = train(args.algo, config, out, args.seed, progress=not args.no_progress)
    print(f"saved {model}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
