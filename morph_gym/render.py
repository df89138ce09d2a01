"""Rendering: a top view (x-y) and a side view (x-z) of the walls, the openings, the vehicle with its
arms at their current angles, and the path so far; plus helpers to save episodes as GIF/MP4."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from morph_gym.arms import N_BOX_EDGES, N_POINTS, SEGMENTS, vehicle_points
from morph_gym.dynamics import vehicle_param_vector
from morph_gym.entrances import Scenario
from morph_gym.params import EnvConfig

__all__ = ["Renderer", "save_animation", "plot_scenario", "record_episode"]

_WALL = "#555555"
_BODY = "#1f77b4"
_ARM = "#d62728"


def _segments(state: np.ndarray, pvec: np.ndarray) -> np.ndarray:
    """The vehicle's 16 segments ``[a_xyz, b_xyz]`` in the world."""
    pts = np.empty((N_POINTS, 3))
    vehicle_points(float(state[0]), float(state[1]), float(state[2]), float(state[6]),
                   float(state[7]), np.asarray(state[8:12], dtype=float), pvec, pts)
    return np.concatenate([pts[SEGMENTS[:, 0]], pts[SEGMENTS[:, 1]]], axis=1)


def _draw_walls(ax, sc: Scenario, lateral: int, lim: tuple[float, float]) -> None:
    """Walls as filled slabs with the opening cut out, in the x-y (lateral=1) or x-z (2) plane."""
    for e in sc.entrances:
        half = 0.5 * (e.opening_width if lateral == 1 else e.opening_height)
        c = e.center[lateral]
        x0, x1 = e.x_front, e.x_back
        ax.fill_between([x0, x1], [lim[0]] * 2, [c - half] * 2, color=_WALL, lw=0)
        ax.fill_between([x0, x1], [c + half] * 2, [lim[1]] * 2, color=_WALL, lw=0)


def plot_scenario(ax_top, ax_side, sc: Scenario, cfg: EnvConfig, path: np.ndarray | None = None,
                  state: np.ndarray | None = None) -> None:
    """Draw a scenario (and optionally a path and the vehicle) on two matplotlib axes."""
    lo, hi = cfg.sim.flight_box_low, cfg.sim.flight_box_high
    xs = [sc.start.position[0]] + [g[0] for g in sc.goals] + [e.center[0] for e in sc.entrances]
    xlim = (min(xs) - 0.7, max(xs) + 0.7)
    ylim = (min(lo[1], -1.5), max(hi[1], 1.5))
    ylim = (max(ylim[0], -2.5), min(ylim[1], 2.5))
    zlim = (0.0, min(hi[2], 3.0))
    for ax, lat, lim, lab in ((ax_top, 1, ylim, "y (m)"), (ax_side, 2, zlim, "z (m)")):
        _draw_walls(ax, sc, lat, lim)
        for k, g in enumerate(sc.goals):
            ax.plot(g[0], g[lat], marker="*", ms=12, color="#2ca02c", zorder=5)
        ax.plot(sc.start.position[0], sc.start.position[lat], marker="o", color="k", ms=5)
        if path is not None and len(path) > 1:
            ax.plot(path[:, 0], path[:, lat], color="#ff7f0e", lw=1.5)
        ax.set_xlim(*xlim)
        ax.set_ylim(*lim)
        ax.set_aspect("equal")
        ax.set_ylabel(lab)
    ax_side.set_xlabel("x (m)")
    if state is not None:
        segs = _segments(state, vehicle_param_vector(cfg.vehicle))
        for ax, lat in ((ax_top, 1), (ax_side, 2)):
            for m in range(len(segs)):
                s = segs[m]
                arm = m >= N_BOX_EDGES
                ax.plot([s[0], s[3]], [s[lat], s[lat + 3]], color=_ARM if arm else _BODY,
                        lw=2.0 if arm else 1.0, solid_capstyle="round")


class Renderer:
    """Matplotlib renderer returning RGB frames (``human`` shows a window when one is available)."""

    def __init__(self, cfg: EnvConfig, human: bool = False, size: tuple[float, float] = (8, 6)):
        import matplotlib

        if not human:
            matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        self.cfg = cfg
        self.human = human
        self._plt = plt
        self.fig, (self.ax_top, self.ax_side) = plt.subplots(2, 1, figsize=size, dpi=80)
        if human:
            plt.ion()

    def draw(self, sc: Scenario | None, state: np.ndarray, path: np.ndarray,
             info: dict[str, Any] | None = None) -> np.ndarray:
        """Draw one frame and return it as an ``(H, W, 3)`` uint8 array."""
        self.ax_top.cla()
        self.ax_side.cla()
        if sc is not None:
            plot_scenario(self.ax_top, self.ax_side, sc, self.cfg, path, state)
        if info:
            self.ax_top.set_title(
                f"width front {info['width_front']:.2f} m  rear {info['width_rear']:.2f} m  "
                f"clearance {min(info['clearance'], 99):.3f} m  passed {info['entrances_passed']}",
                fontsize=9)
        self.fig.tight_layout()
        self.fig.canvas.draw()
        frame = np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()
        if self.human:
            self._plt.pause(0.001)
        return frame

    def close(self) -> None:
        self._plt.close(self.fig)


def save_animation(frames: Sequence[np.ndarray], path: str | Path, fps: int = 20) -> Path:
    """Save RGB frames as a GIF (Pillow) or, for ``.mp4``, through imageio-ffmpeg when installed."""
    path = Path(path)
    if not frames:
        raise ValueError("frames: nothing to save")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gif":
        from PIL import Image

        imgs = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
        imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=int(1000 / fps),
                     loop=0)
    elif path.suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError as e:  # pragma: no cover - optional
            raise ValueError("saving .mp4 needs `pip install imageio imageio-ffmpeg`") from e
        imageio.mimsave(path, list(frames), fps=fps)
    else:
        raise ValueError(f"path: expected a .gif or .mp4 file, got {path.suffix!r}")
    return path


def record_episode(env, policy, path: str | Path, seed: int | None = None, every: int = 1,
                   max_steps: int = 10_000) -> Path:
    """Fly one episode of ``env`` (made with ``render_mode="rgb_array"``) with ``policy`` (anything
    with ``predict(obs, deterministic=True)``) and save every ``every``-th frame as GIF/MP4."""
    if env.render_mode != "rgb_array":
        raise ValueError("env: make it with render_mode='rgb_array' to record an episode")
    if every < 1:
        raise ValueError(f"every: must be >= 1, got {every}")
    obs, _ = env.reset(seed=seed)
    if hasattr(policy, "reset"):
        policy.reset()
    frames = [env.render()]
    for t in range(max_steps):
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, term, trunc, _ = env.step(action)
        if (t + 1) % every == 0 or term or trunc:
            frames.append(env.render())
        if term or trunc:
            break
    dt = getattr(env.unwrapped, "cfg").sim.dt
    return save_animation(frames, path, fps=max(1, int(round(1.0 / (dt * every)))))
