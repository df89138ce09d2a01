"""RL training throughput: ``python -m morph_gym_baselines.bench_rl``.

One run on this machine, end to end (rollouts plus updates), in env-steps per second:

- ``Pendulum-v1`` single-env steps/s through ``gym.make`` (the yardstick);
- the shipped ``configs/train/ppo.yaml`` as ``morph-gym train ppo --steps N`` in a subprocess,
  wall time including start-up (imports, kernel cache load, network set-up); with
  ``--torch-threads N ...`` also the same config with each of those ``torch_threads``, the runs
  alternating ``--repeats`` times;
- SB3 PPO over the native vector env at several env counts (64x64 networks, one torch thread,
  ``n_steps`` chosen so every update sees the same number of transitions), timed in-process
  around ``learn``;
- with ``--rsl``: SB3 PPO and rsl-rl PPO (:mod:`morph_gym_baselines.rsl_adapter`) at the update
  sizes of ``configs/train/ppo.yaml`` (32 steps per env, minibatches of 8192, 4 epochs, 64x64),
  back to back and alternating, ``--repeats`` times at each of ``--compare-sizes``.

The target: ``morph-gym train ppo --steps 5000000`` with the shipped config at >= 2.5x
Pendulum-v1's single-env steps/s (:data:`TARGET`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any
from morph_gym.files import write_json

ROOT = Path(__file__).resolve().parents[1]
TARGET = 2.5        # the shipped config's end-to-end env-steps/s over Pendulum-v1's
__all__ = ["bench_pendulum", "bench_shipped", "bench_sb3_ppo", "bench_rsl_ppo", "compare_ppo",
           "main"]


def bench_pendulum(steps: int = 100_000) -> float:
    """Single-env steps/s of Pendulum-v1 (gym.make, random actions drawn beforehand)."""
    from morph_gym.bench import bench_single

    return bench_single("Pendulum-v1", steps)


def bench_shipped(steps: int, config: Path, torch_threads: int | None = None
                  ) -> dict[str, Any]:
    """``morph-gym train ppo --config CONFIG --steps N`` in a fresh process: wall seconds from
    launch to exit, and steps per wall second. ``torch_threads``: the same config with that
    ``torch_threads`` (a file that extends it)."""
    with tempfile.TemporaryDirectory() as out:
        run_config = Path(config).resolve()
        if torch_threads is not None:
            run_config = Path(out) / "config.yaml"
            run_config.write_text(f"extends: {Path(config).resolve()}\n"
                                  f"torch_threads: {int(torch_threads)}\n")
        cmd = [sys.executable, "-m", "morph_gym.cli", "train", "ppo", "--config", str(run_config),
               "--steps", str(steps), "--out", str(Path(out) / "run"), "--no-progress"]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t0
        if proc.returncode:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-2000:]}")
        run = json.loads((Path(out) / "run" / "run.json").read_text())
    config = Path(config).resolve()
    shown = config.relative_to(ROOT) if config.is_relative_to(ROOT) else config
    return {"command": f"morph-gym train ppo --config {shown} --steps {steps}"
                       + ("" if torch_threads is None else f" (torch_threads: {torch_threads})"),
            "torch_threads": torch_threads,
            "steps": int(run["total_timesteps"]), "wall_seconds": wall,
            "learn_seconds": float(run["seconds"]), "steps_per_s": run["total_timesteps"] / wall}


def bench_sb3_ppo(n_envs: int, steps: int, batch_transitions: int = 16_384,
                  net: int = 64, n_steps: int | None = None, batch_size: int = 4096,
                  n_epochs: int = 5) -> dict[str, Any]:
    """SB3 PPO over the native vector env: ``learn`` for ``steps`` env-steps, timed in-process
    (``n_steps`` defaults to ``batch_transitions // n_envs``, at least 8)."""
    import torch

    from morph_gym_baselines.rl import ALGOS, make_train_env

    torch.set_num_threads(1)
    n_steps = n_steps or max(8, batch_transitions // n_envs)
    venv = make_train_env(n_envs, 0, {}, {"norm_obs": True, "norm_reward": True,
                                          "clip_obs": 10.0, "gamma": 0.99})
    model = ALGOS["ppo"]("MlpPolicy", venv, n_steps=n_steps,
                         batch_size=min(batch_size, n_steps * n_envs), n_epochs=n_epochs, seed=0,
                         verbose=0, device="cpu",
                         policy_kwargs={"net_arch": {"pi": [net, net], "vf": [net, net]}})
    model.learn(total_timesteps=n_steps * n_envs)          # warm-up: first update's allocations
    start = model.num_timesteps
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    done = model.num_timesteps - start       # whole rollouts: can exceed ``steps``
    venv.close()
    return {"library": "sb3", "n_envs": n_envs, "n_steps": n_steps, "net": [net, net],
            "batch_size": min(batch_size, n_steps * n_envs), "n_epochs": n_epochs,
            "steps": done, "seconds": dt, "steps_per_s": done / dt, "cpu_seconds": cpu,
            "steps_per_cpu_s": done / cpu}


def bench_rsl_ppo(n_envs: int, steps: int, n_steps: int = 32, batch_size: int = 8192,
                  n_epochs: int = 4, net: int = 64) -> dict[str, Any]:
    """rsl-rl PPO (``OnPolicyRunner``, :mod:`morph_gym_baselines.rsl_adapter`) over the native
    vector env with the sizes of :func:`bench_sb3_ppo`: ``n_steps`` per env, minibatches of
    ``batch_size``, ``n_epochs``, ``net`` x ``net`` tanh networks, empirical observation and
    reward normalisation, TensorBoard logging into a temporary directory; whole iterations,
    timed in-process after one warm-up iteration."""
    import torch

    from morph_gym_baselines.rsl_adapter import MorphRslVecEnv, make_runner, runner_cfg

    torch.set_num_threads(1)
    if (n_envs * n_steps) % batch_size:
        raise ValueError(f"batch_size: {batch_size} does not divide {n_envs} x {n_steps}")
    cfg = runner_cfg({"num_steps_per_env": n_steps, "save_interval": 10 ** 9,
                      "algorithm": {"num_learning_epochs": n_epochs,
                                    "num_mini_batches": n_envs * n_steps // batch_size},
                      "actor": {"hidden_dims": [net, net]},
                      "critic": {"hidden_dims": [net, net]}})
    iterations = max(1, round(steps / (n_envs * n_steps)))
    env = MorphRslVecEnv(n_envs, seed=0, reward_gamma=0.99)
    with tempfile.TemporaryDirectory() as log_dir, open(Path(log_dir) / "console.log", "w") as fh:
        runner = make_runner(env, cfg, log_dir)
        with contextlib.redirect_stdout(fh):
            runner.learn(1)                                 # warm-up, as for SB3
            runner.logger.writer.close()                    # each learn() opens its own writer
            t0, c0 = time.perf_counter(), time.process_time()
            runner.learn(iterations)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            runner.logger.writer.close()
    env.close()
    done = iterations * n_envs * n_steps
    return {"library": "rsl_rl", "n_envs": n_envs, "n_steps": n_steps, "net": [net, net],
            "batch_size": batch_size, "n_epochs": n_epochs, "steps": done, "seconds": dt,
            "steps_per_s": done / dt, "cpu_seconds": cpu, "steps_per_cpu_s": done / cpu}


def rsl_available() -> bool:
    """Whether rsl-rl (the ``rsl`` extra) is installed."""
    import importlib.util

    return importlib.util.find_spec("rsl_rl") is not None


def compare_ppo(sizes: list[int], steps: int, repeats: int, n_steps: int = 32,
                batch_size: int = 8192, n_epochs: int = 4) -> list[dict[str, Any]]:
    """SB3 and rsl-rl PPO back to back at equal settings (default: those of
    ``configs/train/ppo.yaml``), ``repeats`` times per env count, alternating the libraries so a
    change in the machine's load hits both; each row one measurement."""
    rows = []
    for n in sizes:
        for r in range(repeats):
            for bench in (bench_sb3_ppo, bench_rsl_ppo):
                row = bench(n, steps, n_steps=n_steps, batch_size=batch_size, n_epochs=n_epochs)
                rows.append({**row, "repeat": r})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.bench_rl",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=1_000_000,
                    help="env-steps of the shipped-config run")
    ap.add_argument("--sb3-steps", type=int, default=300_000, help="env-steps per SB3 run")
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 512, 1024])
    ap.add_argument("--config", type=Path, default=ROOT / "configs/train/ppo.yaml")
    ap.add_argument("--rsl", action="store_true",
                    help="also SB3 against rsl-rl PPO at equal settings (needs the rsl extra)")
    ap.add_argument("--compare-sizes", type=int, nargs="+", default=[1024],
                    help="env counts of the SB3 / rsl-rl comparison")
    ap.add_argument("--repeats", type=int, default=2,
                    help="measurements per library and env count in the comparison")
    ap.add_argument("--compare-only", action="store_true",
                    help="only the SB3 / rsl-rl comparison (implies --rsl)")
    ap.add_argument("--torch-threads", type=int, nargs="+", default=None, metavar="N",
                    help="also run the shipped config with each of these torch_threads "
                         "(alternating with the config's own, --repeats times)")
    ap.add_argument("--output", type=Path, help="write the results as JSON here")
    args = ap.parse_args(argv)
    args.rsl = args.rsl or args.compare_only
    if min([args.steps, args.sb3_steps, *args.sizes, *args.compare_sizes, args.repeats,
            *(args.torch_threads or [])]) < 1:
        ap.error("--steps, --sb3-steps, --sizes, --compare-sizes, --repeats and --torch-threads "
                 "must be positive")
    if args.rsl and not rsl_available():
        ap.error("--rsl: rsl-rl is not installed (pip install morph-gym[rsl])")
    from morph_gym.system import machine_description

    print(f"machine: {machine_description()}")
    out: dict[str, Any] = {"machine": machine_description()}
    if not args.compare_only:
        pend = bench_pendulum()
        print(f"Pendulum-v1 single env (gym.make): {pend:,.0f} steps/s")
        shipped = bench_shipped(args.steps, args.config)
        print(f"shipped config: {shipped['command']}: {shipped['steps_per_s']:,.0f} steps/s "
              f"({shipped['wall_seconds']:.1f} s wall, {shipped['learn_seconds']:.1f} s in learn)")
        if args.torch_threads:
            threads = []
            for r in range(args.repeats):
                for n in [None, *args.torch_threads]:
                    row = shipped if (r == 0 and n is None) else bench_shipped(
                        args.steps, args.config, n)
                    threads.append({**row, "repeat": r})
                    print(f"  run {r + 1}: {row['command']}: {row['steps_per_s']:,.0f} steps/s "
                          f"({row['steps_per_s'] / pend:.2f}x Pendulum-v1)")
            out["torch_threads"] = threads
        rows = [bench_sb3_ppo(n, args.sb3_steps) for n in args.sizes]
        for r in rows:
            print(f"SB3 PPO {r['n_envs']:5d} envs, n_steps {r['n_steps']:4d}, 64x64: "
                  f"{r['steps_per_s']:,.0f} steps/s")
        out.update(pendulum_steps_per_s=pend, shipped=shipped, sb3_ppo=rows,
                   ratio=shipped["steps_per_s"] / pend)
    if args.rsl:
        compare = compare_ppo(args.compare_sizes, args.sb3_steps, args.repeats)
        for r in compare:
            print(f"{'SB3' if r['library'] == 'sb3' else 'rsl-rl':6s} PPO {r['n_envs']:5d} envs, "
                  f"n_steps {r['n_steps']}, minibatch {r['batch_size']}, {r['n_epochs']} epochs, "
                  f"64x64 (run {r['repeat'] + 1}): {r['steps_per_s']:,.0f} steps/s, "
                  f"{r['steps_per_cpu_s']:,.0f} per CPU-second")
        for n in args.compare_sizes:
            runs = {lib: [r for r in compare if r["n_envs"] == n and r["library"] == lib]
                    for lib in ("sb3", "rsl_rl")}
            wall, cpu = ((sum(r[k] for r in runs["rsl_rl"]) / sum(r[k] for r in runs["sb3"]))
                         for k in ("steps_per_s", "steps_per_cpu_s"))
            print(f"rsl-rl / SB3 at {n} envs ({args.repeats} runs each): {wall:.2f}x steps/s, "
                  f"{cpu:.2f}x steps per CPU-second")
        out["sb3_vs_rsl_ppo"] = compare
    if not args.compare_only:
        ratio = out["ratio"]
        print(f"target shipped config >= {TARGET:g}x Pendulum-v1: "
              f"{'met' if ratio >= TARGET else 'MISSED'} ({ratio:.2f}x)")
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        write_json(args.output, out, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
