"""The ``morph-gym`` command: ``demo``, ``bench``, ``evaluate``, ``paper``, ``train``, ``benchmark``,
``dataset``."""

from __future__ import annotations

import argparse
import json
import importlib
import sys
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from morph_gym.files import atomic_path
from morph_gym.layout import A_THRUST, ACTION_DIM, OBS

__all__ = ["main", "demo"]


class SmoothRandomPolicy:
    """Smoothed random actions around hover (pure random actions crash in a few steps), with a
    little height hold so the demo's paths stay in view."""

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.a = np.zeros(ACTION_DIM, np.float32)

    def reset(self) -> None:
        self.a[:] = 0.0

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        a = np.clip(0.9 * self.a + 0.1 * self.rng.uniform(-1, 1, ACTION_DIM), -1, 1)
        height_error = obs[OBS["goal_offset"]][2]
        a[A_THRUST] = 0.3 * a[A_THRUST] + 0.05 * np.clip(height_error, -1, 1)
        self.a = a.astype(np.float32)
        return self.a.copy(), None


def demo(episodes: int = 4, seed: int = 0, output: Path = Path("morph_gym_demo.png"),
         gif: Path | None = None, policy: str = "random", env_id: str = "MorphEntrance-v0",
         overrides: dict | None = None) -> Path:
    """Fly ``episodes`` episodes on random scenarios of ``env_id`` (with config ``overrides``)
    and save a picture of their paths; the GIF shows the first episode as the env renders it
    (in a sensor observation mode, with what the sensor sees).

    ``policy="random"`` flies :class:`SmoothRandomPolicy`; ``"nmpc"`` flies the expert (in a
    sensor mode it needs ``observation.privileged: true``).
    """
    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import morph_gym  # noqa: F401
    from morph_gym.render import plot_scenario, save_animation
    from morph_gym.rollout import rollout
    from morph_gym.system import progress

    env = gym.make(env_id, render_mode="rgb_array" if gif else None,
                   **({"overrides": overrides} if overrides else {}))
    if policy == "nmpc":
        from morph_gym.nmpc import NMPCPolicy

        pilot = NMPCPolicy(env)
    else:
        pilot = SmoothRandomPolicy(seed)
    fig, axes = plt.subplots(2, episodes, figsize=(4.2 * episodes, 5.5), squeeze=False)
    frames = []
    base = env.unwrapped
    for k in progress(range(episodes), desc="demo", unit="ep"):
        path, last = [], {}

        def record(step, first=(k == 0)):
            path.append(base.position)
            last.update(step.info)
            if gif and first and step.t % 2 == 1:     # every other step keeps it quick
                frames.append(env.render())

        result = rollout(env, pilot, seed + k, on_step=record)
        sc = base.scenario
        path.insert(0, np.asarray(sc.start.position, dtype=float))
        plot_scenario(axes[0, k], axes[1, k], sc, base.cfg, np.array(path), base.state)
        outcome = ("success" if result.success else "collision" if last["collision"]
                   else "crash" if last["failed"] else "timeout")
        kind = "/".join(e.type for e in sc.entrances)
        axes[0, k].set_title(f"seed {seed + k}: {kind}, "
                             f"{'passable' if result.passable else 'impassable'}"
                             f"\n{outcome} after {result.steps} steps", fontsize=9)
    fig.suptitle(f"morph-gym demo: {env_id}, {policy} policy (top: x-y, bottom: x-z)")
    fig.tight_layout()
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(output) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    if gif and frames:
        save_animation(frames, gif, fps=int(round(0.5 / base.cfg.sim.dt)))
    env.close()
    return output


# Commands of the core; installed packages add theirs through the ``morph_gym.commands``
# entry-point group (name -> a module's ``main(argv) -> int``).
CORE_COMMANDS = {
    "demo": ("morph_gym.cli:demo_main", "fly a few episodes and save a picture of them"),
    "bench": ("morph_gym.bench:main", "simulation throughput against Pendulum-v1"),
    "evaluate": ("morph_gym.evaluate:main", "evaluate a controller on seeded episodes"),
    "paper": ("morph_gym.nmpc.paper:main",
              "run the paper's scenarios with the NMPC expert and save the figures"),
}


def commands() -> dict[str, tuple[str, str]]:
    """Every ``morph-gym`` subcommand: name -> (``module:function``, one-line description)."""
    out = dict(CORE_COMMANDS)
    for ep in entry_points(group="morph_gym.commands"):
        if ep.name not in out:
            mod = ep.value.split(":")[0]
            out[ep.name] = (ep.value, f"(from {mod.split('.')[0]}) python -m {mod} --help")
    return out


def _run(target: str, what: str, argv: list[str]) -> int:
    module, func = target.split(":")
    try:
        mod = importlib.import_module(module)
    except ImportError as e:
        print(f"morph-gym {what}: not available ({e}); is its extra installed?", file=sys.stderr)
        return 2
    return int(getattr(mod, func)(argv) or 0)


def demo_main(argv: list[str]) -> int:
    """``morph-gym demo``: fly a few episodes and save a picture (and optionally a GIF)."""
    ap = argparse.ArgumentParser(prog="morph-gym demo", description=demo_main.__doc__)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", choices=["random", "nmpc"], default="random")
    ap.add_argument("--output", type=Path, default=Path("morph_gym_demo.png"))
    ap.add_argument("--gif", type=Path, help="also save the first episode as a GIF")
    ap.add_argument("--env-id", default="MorphEntrance-v0")
    ap.add_argument("--overrides", type=json.loads, default=None, metavar="JSON",
                    help="env config overrides, e.g. '{\"observation\": {\"mode\": \"depth\", "
                         "\"privileged\": true}}' (the GIF then shows the depth image)")
    a = ap.parse_args(argv)
    if a.episodes < 1:
        ap.error("--episodes must be >= 1")
    try:
        out = demo(a.episodes, a.seed, a.output, a.gif, a.policy, a.env_id, a.overrides)
    except ValueError as e:
        ap.error(str(e))
    print(f"saved {out}" + (f" and {a.gif}" if a.gif else ""))
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    table = commands()
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in table:
        print("usage: morph-gym {" + ",".join(table) + "} [options]\n")
        for k, (_, doc) in table.items():
            print(f"  {k:10s} {doc}")
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    return _run(table[argv[0]][0], argv[0], argv[1:])


if __name__ == "__main__":
    raise SystemExit(main())
