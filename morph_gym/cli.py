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

__all__ = ["main", "demo", "DEMO_POLICIES"]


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


# The demo's default controllers: the expert, the published all-tier student, random as the
# reference ("KIND" or "KIND:CHECKPOINT", kinds of morph_gym.evaluate's registry)
DEMO_POLICIES = ("nmpc", "dagger:checkpoints/dagger_tiers", "random")


def _demo_pilot(spec: str, env, seed: int):
    """``(label, policy)`` for a demo spec, or ``(label, reason)`` when it cannot fly here (its
    extra is not installed, its checkpoint is missing)."""
    from morph_gym.evaluate import make_policy

    kind, _, model = spec.partition(":")
    label = kind if not model else f"{kind} ({model})"
    if kind == "random":
        return "random", SmoothRandomPolicy(seed)
    if model and not Path(model).exists():
        return label, f"no checkpoint at {model}"
    try:
        return label, make_policy(kind, env, model or None)
    except ImportError as e:
        return label, str(e)


def demo(episodes: int = 4, seed: int = 0, output: Path = Path("morph_gym_demo.png"),
         gif: Path | None = None, policies: tuple[str, ...] | list[str] = DEMO_POLICIES,
         env_id: str = "MorphEntrance-v0", overrides: dict | None = None) -> Path:
    """Fly each controller of ``policies`` on the same ``episodes`` random scenarios of
    ``env_id`` (seeds ``seed ..``, with config ``overrides``), print their pass / safe-stop /
    collision table and save a picture of every path (a row pair per controller); the GIF shows
    the first episode of every controller as the env renders it (in a sensor observation mode,
    with what the sensor sees).

    A spec is ``"random"`` (smoothed random actions, the reference), ``"nmpc"`` (the expert; in
    a sensor mode it needs ``observation.privileged: true``) or ``"KIND:CHECKPOINT"`` (a trained
    policy); one that cannot fly here is listed and left out.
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
    base = env.unwrapped
    pilots, missing = [], []
    for spec in policies:
        label, pilot = _demo_pilot(spec, env, seed)
        (missing.append(f"{label}: {pilot}") if isinstance(pilot, str)
         else pilots.append((label, pilot)))
    if not pilots:
        raise ValueError(f"--policies: none can fly here ({'; '.join(missing)})")
    fig, axes = plt.subplots(2 * len(pilots), episodes,
                             figsize=(4.2 * episodes, 2.9 * 2 * len(pilots)), squeeze=False)
    frames, rows = [], []
    for p, (label, pilot) in enumerate(pilots):
        tally = {"passable": 0, "passed": 0, "impassable": 0, "stopped": 0, "collisions": 0}
        for k in progress(range(episodes), desc=f"demo {label}", unit="ep"):
            path, last = [], {}

            def record(step, first=(k == 0)):
                path.append(base.position)
                last.update(step.info)
                if gif and first and step.t % 2 == 1:     # every other step keeps it quick
                    frames.append(env.render())

            result = rollout(env, pilot, seed + k, on_step=record)
            sc = base.scenario
            path.insert(0, np.asarray(sc.start.position, dtype=float))
            top, side = axes[2 * p, k], axes[2 * p + 1, k]
            plot_scenario(top, side, sc, base.cfg, np.array(path), base.state)
            outcome = ("success" if result.success else "collision" if last["collision"]
                       else "crash" if last["failed"] else "timeout")
            kind = "/".join(e.type for e in sc.entrances)
            top.set_title(f"{label}, seed {seed + k}: {kind}, "
                          f"{'passable' if result.passable else 'impassable'}\n{outcome} after "
                          f"{result.steps} steps", fontsize=8)
            which = "passable" if result.passable else "impassable"
            tally[which] += 1
            tally["passed" if result.passable else "stopped"] += int(result.success)
            tally["collisions"] += int(result.collision)
        rows.append((label, tally))
    fig.suptitle(f"morph-gym demo: {env_id}, the same {episodes} episodes per controller "
                 "(each pair of rows: x-y above, x-z below)")
    fig.tight_layout(rect=(0, 0, 1, 0.98))
    with atomic_path(output) as tmp:
        fig.savefig(tmp, dpi=80)
    plt.close(fig)
    if gif and frames:
        save_animation(frames, gif, fps=int(round(0.5 / base.cfg.sim.dt)))
    env.close()
    print(f"{'controller':44s} {'passed':>9s} {'safe stops':>11s} {'collisions':>11s}")
    for label, t in rows:
        print(f"{label:44s} {t['passed']:>4d} of {t['passable']:<2d} {t['stopped']:>5d} of "
              f"{t['impassable']:<2d} {t['collisions']:>6d} of {episodes:<2d}")
    for m in missing:
        print(f"not flown: {m}")
    return Path(output)


# Commands of the core; installed packages add theirs through the ``morph_gym.commands``
# entry-point group (name -> a module's ``main(argv) -> int``).
CORE_COMMANDS = {
    "demo": ("morph_gym.cli:demo_main", "the expert, the student and random on the same "
                                        "episodes: a table, a picture, a GIF"),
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
    """``morph-gym demo``: the expert, the published student and random flying the same few
    episodes: their table, a picture of every path and optionally a GIF."""
    ap = argparse.ArgumentParser(prog="morph-gym demo", description=demo_main.__doc__)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policies", nargs="+", default=list(DEMO_POLICIES), metavar="SPEC",
                    help="controllers flown on the same episodes: random, nmpc or "
                         "KIND:CHECKPOINT (default: " + " ".join(DEMO_POLICIES) + ")")
    ap.add_argument("--policy", help="one controller only (the same SPECs)")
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
        out = demo(a.episodes, a.seed, a.output, a.gif,
                   [a.policy] if a.policy else a.policies, a.env_id, a.overrides)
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
