"""RL training throughput: ``python -m morph_gym_baselines.bench_rl``.

One run on this machine, end to end (rollouts plus updates), in env-steps per second:

- ``Pendulum-v1`` single-env steps/s through ``gym.make`` (the yardstick);
- the shipped ``configs/train/ppo.yaml`` as ``morph-gym train ppo --steps N`` in a subprocess,
  wall time including start-up (imports, kernel cache load, network set-up);
- SB3 PPO over the native vector env at several env counts (64x64 networks, one torch thread,
  ``n_steps`` chosen so every update sees the same number of transitions), timed in-process
  around ``learn``.

The target: ``morph-gym train ppo --steps 1000000`` with the shipped config at >= 1.5x
Pendulum-v1's single-env steps/s.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
__all__ = ["bench_pendulum", "bench_shipped", "bench_sb3_ppo", "main"]


def bench_pendulum(steps: int = 100_000) -> float:
    """Single-env steps/s of Pendulum-v1 (gym.make, random actions drawn beforehand)."""
    from morph_gym.bench import bench_single

    return bench_single("Pendulum-v1", steps)


def bench_shipped(steps: int, config: Path) -> dict[str, Any]:
    """``morph-gym train ppo --config CONFIG --steps N`` in a fresh process: wall seconds from
    launch to exit, and steps per wall second."""
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "morph_gym.cli", "train", "ppo", "--config", str(config),
               "--steps", str(steps), "--out", out, "--no-progress"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t0
        if proc.returncode:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
        run = json.loads((Path(out) / "run.json").read_text())
    shown = config.relative_to(ROOT) if config.is_relative_to(ROOT) else config
    return {"command": f"morph-gym train ppo --config {shown} --steps {steps}",
            "steps": int(run["total_timesteps"]), "wall_seconds": wall,
            "learn_seconds": float(run["seconds"]), "steps_per_s": run["total_timesteps"] / wall}


def bench_sb3_ppo(n_envs: int, steps: int, batch_transitions: int = 16_384,
                  net: int = 64) -> dict[str, Any]:
    """SB3 PPO over the native vector env: ``learn`` for ``steps`` env-steps, timed in-process."""
    import torch

    from morph_gym_baselines.rl import ALGOS, make_train_env

    torch.set_num_threads(1)
    n_steps = max(8, batch_transitions // n_envs)
    venv = make_train_env(n_envs, 0, {}, {"norm_obs": True, "norm_reward": True,
                                          "clip_obs": 10.0, "gamma": 0.99})
    model = ALGOS["ppo"]("MlpPolicy", venv, n_steps=n_steps,
                         batch_size=min(4096, n_steps * n_envs), n_epochs=5, seed=0, verbose=0,
                         device="cpu", policy_kwargs={"net_arch": {"pi": [net, net],
                                                                   "vf": [net, net]}})
    model.learn(total_timesteps=n_steps * n_envs)          # warm-up: first update's allocations
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    dt = time.perf_counter() - t0
    venv.close()
    return {"n_envs": n_envs, "n_steps": n_steps, "net": [net, net], "steps": steps,
            "seconds": dt, "steps_per_s": steps / dt}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.bench_rl",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=1_000_000,
                    help="env-steps of the shipped-config run")
    ap.add_argument("--sb3-steps", type=int, default=300_000, help="env-steps per SB3 run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 512, 1024])
    ap.add_argument("--config", type=Path, default=ROOT / "configs/train/ppo.yaml")
    ap.add_argument("--output", type=Path, help="write the results as JSON here")
    args = ap.parse_args(argv)
    if min([args.steps, args.sb3_steps, *args.sizes]) < 1:
        ap.error("--steps, --sb3-steps and --sizes must be positive")
    from morph_gym.system import machine_description

    print(f"machine: {machine_description()}")
    pend = bench_pendulum()
    print(f"Pendulum-v1 single env (gym.make): {pend:,.0f} steps/s")
    shipped = bench_shipped(args.steps, args.config)
    print(f"shipped config: {shipped['command']}: {shipped['steps_per_s']:,.0f} steps/s "
          f"({shipped['wall_seconds']:.1f} s wall, {shipped['learn_seconds']:.1f} s in learn)")
    rows = [bench_sb3_ppo(n, args.sb3_steps) for n in args.sizes]
    for r in rows:
        print(f"SB3 PPO {r['n_envs']:5d} envs, n_steps {r['n_steps']:4d}, 64x64: "
              f"{r['steps_per_s']:,.0f} steps/s")
    ratio = shipped["steps_per_s"] / pend
    print(f"target shipped config >= 1.5x Pendulum-v1: {'met' if ratio >= 1.5 else 'MISSED'} "
          f"({ratio:.2f}x)")
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        args.output.write_text(json.dumps({"machine": machine_description(),
                                           "pendulum_steps_per_s": pend, "shipped": shipped,
                                           "sb3_ppo": rows, "ratio": ratio}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
