"""Rendering: a top view (x-y) and a side view (x-z) of the walls, the openings, the vehicle with its
arms at their current angles, and the path so far; plus helpers to save episodes as GIF/MP4.

:class:`Renderer` draws ``rgb_array`` frames with numpy alone (the core package installs without
matplotlib or pygame). A frame (480 x 640 by default) holds, on the left, the top and side views
sharing one x axis at equal scale (1 m grid); on the right, the status (outcome, entrances passed,
clearance, distances to the goal and to the next opening's centre, the front and rear spans as bars
against the next opening's width, green when they fit) above a front view (y-z, looking along +x)
of the next wall with its circular or rectangular opening and the vehicle projected onto it. The
border turns red on a collision, ground contact or leaving the flight box, and green on success.
An episode's background (walls, openings, goals, axes) is drawn once and cached; each frame copies
it and draws the path, the vehicle and the status. In the sensor observation modes a panel on the
right shows what the agent sees: the depth image or the ToF zones (:func:`sensor_panel`), near
in warm colours, far in cool ones, invalid pixels black.

:func:`plot_scenario` draws the walls, goals, path and vehicle on given matplotlib axes (figures);
matplotlib is needed only there and for ``human`` mode's window (imported on first use).
:func:`save_animation` writes GIFs with Pillow and MP4s with imageio.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from morph_gym.arms import N_BOX_EDGES, N_POINTS, SEGMENTS, vehicle_points
from morph_gym.dynamics import vehicle_param_vector
from morph_gym.entrances import Entrance, Scenario
from morph_gym.params import EnvConfig

__all__ = ["Renderer", "save_animation", "plot_scenario", "record_episode", "COLORS", "in_opening",
           "wall_solid", "front_hole", "colorize_range", "sensor_panel"]

_WALL = "#555555"
_BODY = "#1f77b4"
_ARM = "#d62728"


def _rgb(hex_color: str) -> tuple[int, int, int]:
    h = hex_color.lstrip("#")
    return int(h[0:2], 16), int(h[2:4], 16), int(h[4:6], 16)


# RGB colours of the numpy frames (the walls, body and arms match plot_scenario's)
COLORS: dict[str, tuple[int, int, int]] = {
    "background": (255, 255, 255), "grid": (232, 232, 232), "axis": (60, 60, 60),
    "text": (30, 30, 30), "wall": _rgb(_WALL), "body": _rgb(_BODY), "arm": _rgb(_ARM),
    "path": _rgb("#ff7f0e"), "goal": _rgb("#2ca02c"), "start": (0, 0, 0),
    "ground": (222, 206, 170), "fits": _rgb("#2ca02c"), "too_wide": _rgb("#d62728"),
    "bar_bg": (225, 225, 225), "failure": (220, 30, 30), "success": (40, 160, 40),
}


def _segments(state: np.ndarray, pvec: np.ndarray) -> np.ndarray:
    """The vehicle's 16 segments ``[a_xyz, b_xyz]`` in the world."""
    pts = np.empty((N_POINTS, 3))
    vehicle_points(float(state[0]), float(state[1]), float(state[2]), float(state[6]),
                   float(state[7]), np.asarray(state[8:12], dtype=float), pvec, pts)
    return np.concatenate([pts[SEGMENTS[:, 0]], pts[SEGMENTS[:, 1]]], axis=1)


def _limits(sc: Scenario, cfg: EnvConfig) -> tuple[tuple[float, float], ...]:
    """The x, y and z ranges shown for a scenario (the same in the figures and the frames)."""
    lo, hi = cfg.sim.flight_box_low, cfg.sim.flight_box_high
    xs = [sc.start.position[0]] + [g[0] for g in sc.goals] + [e.center[0] for e in sc.entrances]
    xlim = (min(xs) - 0.7, max(xs) + 0.7)
    ylim = (min(lo[1], -1.5), max(hi[1], 1.5))
    ylim = (max(ylim[0], -2.5), min(ylim[1], 2.5))
    zlim = (0.0, min(hi[2], 3.0))
    return xlim, ylim, zlim


def in_opening(e: Entrance, eta: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """Whether points ``(eta, zeta)`` of the wall's plane (its own axes, from the centre) lie in
    the opening."""
    eta, zeta = np.asarray(eta, float), np.asarray(zeta, float)
    if e.type == "cylinder":
        return eta * eta + zeta * zeta <= e.radius ** 2
    if e.type == "rectangle":
        return (np.abs(eta) <= 0.5 * e.width) & (np.abs(zeta) <= 0.5 * e.height)
    # crossing number, one edge at a time over every point
    v = np.asarray(e.vertices, dtype=float)
    inside = np.zeros(np.broadcast(eta, zeta).shape, dtype=bool)
    for (ay, az), (by, bz) in zip(v, np.roll(v, -1, axis=0)):
        if az == bz:
            continue
        crosses = (az > zeta) != (bz > zeta)
        yc = ay + (zeta - az) * (by - ay) / (bz - az)
        inside ^= crosses & (eta < yc)
    return inside


def wall_solid(e: Entrance, x, y, z) -> np.ndarray:
    """Whether world points lie in the wall's solid (the slab outside the opening)."""
    q = np.stack(np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float),
                                     np.asarray(z, float)), axis=-1) - np.asarray(e.center)
    loc = q @ e.frame
    return (np.abs(loc[..., 0]) <= 0.5 * e.thickness) & ~in_opening(e, loc[..., 1], loc[..., 2])


def front_hole(e: Entrance, y, z) -> np.ndarray:
    """Whether the line along x through ``(y, z)`` meets the wall's mid-plane inside the opening
    (the front view, looking along +x)."""
    n = e.normal
    y, z = np.broadcast_arrays(np.asarray(y, float), np.asarray(z, float))
    dy, dz = y - e.center[1], z - e.center[2]
    dx = -(n[1] * dy + n[2] * dz) / n[0]
    q = np.stack([dx, dy, dz], axis=-1)
    loc = q @ e.frame
    return in_opening(e, loc[..., 1], loc[..., 2])


def _draw_walls(ax, sc: Scenario, lateral: int, lim: tuple[float, float],
                xlim: tuple[float, float]) -> None:
    """Walls as filled slabs with the opening cut out, in the x-y (lateral=1) or x-z (2) plane
    (a tilted or polygon wall: its section by the plane through the opening's centre)."""
    for e in sc.entrances:
        if e.general:
            xs = np.linspace(xlim[0], xlim[1], 600)
            vs = np.linspace(lim[0], lim[1], 400)
            X, V = np.meshgrid(xs, vs)
            other = np.full_like(X, e.center[3 - lateral])
            solid = wall_solid(e, X, V, other) if lateral == 1 else wall_solid(e, X, other, V)
            ax.contourf(X, V, solid.astype(float), levels=[0.5, 1.5], colors=[_WALL])
            continue
        half = 0.5 * (e.opening_width if lateral == 1 else e.opening_height)
        c = e.center[lateral]
        x0, x1 = e.x_front, e.x_back
        ax.fill_between([x0, x1], [lim[0]] * 2, [c - half] * 2, color=_WALL, lw=0)
        ax.fill_between([x0, x1], [c + half] * 2, [lim[1]] * 2, color=_WALL, lw=0)


def plot_scenario(ax_top, ax_side, sc: Scenario, cfg: EnvConfig, path: np.ndarray | None = None,
                  state: np.ndarray | None = None) -> None:
    """Draw a scenario (and optionally a path and the vehicle) on two matplotlib axes."""
    xlim, ylim, zlim = _limits(sc, cfg)
    for ax, lat, lim, lab in ((ax_top, 1, ylim, "y (m)"), (ax_side, 2, zlim, "z (m)")):
        _draw_walls(ax, sc, lat, lim, xlim)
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


# --- numpy raster primitives -------------------------------------------------------------------

# 3 x 5 bitmap glyphs, drawn at 2x: 6 x 10 pixels, 8 pixels per character
_GLYPH_ROWS = {
    "0": "111 101 101 101 111", "1": "010 110 010 010 111", "2": "111 001 111 100 111",
    "3": "111 001 111 001 111", "4": "101 101 111 001 001", "5": "111 100 111 001 111",
    "6": "111 100 111 101 111", "7": "111 001 001 001 001", "8": "111 101 111 101 111",
    "9": "111 101 111 001 111", "A": "010 101 111 101 101", "B": "110 101 110 101 110",
    "C": "011 100 100 100 011", "D": "110 101 101 101 110", "E": "111 100 110 100 111",
    "F": "111 100 110 100 100", "G": "011 100 101 101 011", "H": "101 101 111 101 101",
    "I": "111 010 010 010 111", "J": "001 001 001 101 010", "K": "101 101 110 101 101",
    "L": "100 100 100 100 111", "M": "101 111 111 101 101", "N": "110 101 101 101 101",
    "O": "010 101 101 101 010", "P": "110 101 110 100 100", "Q": "010 101 101 110 011",
    "R": "110 101 110 101 101", "S": "011 100 010 001 110", "T": "111 010 010 010 010",
    "U": "101 101 101 101 111", "V": "101 101 101 101 010", "W": "101 101 111 111 101",
    "X": "101 101 010 101 101", "Y": "101 101 010 010 010", "Z": "111 001 010 100 111",
    ".": "000 000 000 000 010", "-": "000 000 111 000 000", ":": "000 010 000 010 000",
    "/": "001 001 010 100 100", " ": "000 000 000 000 000", "%": "101 001 010 100 101",
    "=": "000 111 000 111 000", "+": "000 010 111 010 000", "(": "010 100 100 100 010",
    ")": "010 001 001 001 010", ">": "100 010 001 010 100", "<": "001 010 100 010 001",
}
_GLYPHS = {c: np.array([[b == "1" for b in row] + [False] for row in rows.split()], dtype=bool)
           for c, rows in _GLYPH_ROWS.items()}
_SCALE = 2
CHAR_W = 4 * _SCALE        # pixels per character (3 columns and a gap)
CHAR_H = 5 * _SCALE


def _text(img: np.ndarray, col: int, row: int, s: str, color) -> int:
    """Write ``s`` (upper-cased; characters outside the font become spaces) with its top-left
    corner at ``(row, col)``, clipped to the image; returns the width in pixels."""
    glyphs = [_GLYPHS.get(c, _GLYPHS[" "]) for c in s.upper()]
    if not glyphs:
        return 0
    mask = np.repeat(np.repeat(np.concatenate(glyphs, axis=1), _SCALE, 0), _SCALE, 1)
    h, w = mask.shape
    r0, c0 = max(row, 0), max(col, 0)
    r1, c1 = min(row + h, img.shape[0]), min(col + w, img.shape[1])
    if r1 > r0 and c1 > c0:
        img[r0:r1, c0:c1][mask[r0 - row:r1 - row, c0 - col:c1 - col]] = color
    return w


def _rect(img: np.ndarray, r0: float, r1: float, c0: float, c1: float, color,
          clip: tuple[int, int, int, int] | None = None) -> None:
    """Fill rows ``[r0, r1)`` and columns ``[c0, c1)`` (rounded, clipped to ``clip`` = ``(r0, r1, c0,
    c1)`` or the image)."""
    cr0, cr1, cc0, cc1 = clip if clip is not None else (0, img.shape[0], 0, img.shape[1])
    a, b = max(int(round(r0)), cr0), min(int(round(r1)), cr1)
    c, d = max(int(round(c0)), cc0), min(int(round(c1)), cc1)
    if b > a and d > c:
        img[a:b, c:d] = color


_STAMPS = {1: np.array([[0, 0]]), 2: np.array([[0, 0], [0, 1], [1, 0], [1, 1]]),
           3: np.array([[i, j] for i in (-1, 0, 1) for j in (-1, 0, 1) if abs(i) + abs(j) < 2])}


def _lines(img: np.ndarray, rows0: np.ndarray, cols0: np.ndarray, rows1: np.ndarray,
           cols1: np.ndarray, color, width: int, clip: tuple[int, int, int, int]) -> None:
    """Draw segments from ``(rows0, cols0)`` to ``(rows1, cols1)`` (float pixel coordinates), all at
    once: one sample per pixel along each, stamped ``width`` pixels wide, clipped to ``clip``."""
    r0, c0 = np.asarray(rows0, float).ravel(), np.asarray(cols0, float).ravel()
    dr, dc = np.asarray(rows1, float).ravel() - r0, np.asarray(cols1, float).ravel() - c0
    ok = np.isfinite(r0) & np.isfinite(c0) & np.isfinite(dr) & np.isfinite(dc)
    if not ok.all():
        r0, c0, dr, dc = r0[ok], c0[ok], dr[ok], dc[ok]
    if len(r0) == 0:
        return
    # a segment far outside the view (a vehicle that left the box) is capped, not sampled densely
    n = np.minimum(np.ceil(np.maximum(np.abs(dr), np.abs(dc))), 4096).astype(np.int64) + 1
    seg = np.repeat(np.arange(len(n)), n)
    t = (np.arange(len(seg)) - np.repeat(np.cumsum(n) - n, n)) / np.maximum(n - 1, 1)[seg]
    rr = np.rint(r0[seg] + dr[seg] * t).astype(np.int64)
    cc = np.rint(c0[seg] + dc[seg] * t).astype(np.int64)
    stamp = _STAMPS[width]
    rr = (rr[:, None] + stamp[:, 0]).ravel()
    cc = (cc[:, None] + stamp[:, 1]).ravel()
    a, b, c, d = clip
    keep = (rr >= a) & (rr < b) & (cc >= c) & (cc < d)
    img[rr[keep], cc[keep]] = color


def _marker(img: np.ndarray, row: float, col: float, color, radius: int, star: bool,
            clip: tuple[int, int, int, int]) -> None:
    """A filled disc, or a star (a plus and a cross), of ``radius`` pixels."""
    k = np.arange(-radius, radius + 1)
    dr, dc = np.meshgrid(k, k, indexing="ij")
    if star:
        m = (np.abs(dr) + np.abs(dc) <= radius) & ((np.minimum(np.abs(dr), np.abs(dc)) <= 1)
                                                 | (np.abs(np.abs(dr) - np.abs(dc)) <= 1))
    else:
        m = dr * dr + dc * dc <= radius * radius
    rr = int(round(row)) + dr[m]
    cc = int(round(col)) + dc[m]
    a, b, c, d = clip
    keep = (rr >= a) & (rr < b) & (cc >= c) & (cc < d)
    img[rr[keep], cc[keep]] = color


class _View:
    """A panel: world ``(u, v)`` (horizontal, vertical; v up) to pixel ``(row, col)`` at ``scale``
    pixels per metre, and the panel's pixel box ``clip`` = ``(r0, r1, c0, c1)``."""

    def __init__(self, row0: int, col0: int, u0: float, v1: float, scale: float, height: int,
                 width: int):
        self.row0, self.col0, self.u0, self.v1, self.scale = row0, col0, u0, v1, scale
        self.clip = (row0, row0 + height, col0, col0 + width)

    def px(self, u, v) -> tuple[np.ndarray, np.ndarray]:
        """Pixel rows and columns (floats) of world points."""
        return (self.row0 + (self.v1 - np.asarray(v, float)) * self.scale,
                self.col0 + (np.asarray(u, float) - self.u0) * self.scale)

    def u_of(self, col) -> np.ndarray:
        return self.u0 + (np.asarray(col, float) + 0.5 - self.col0) / self.scale

    def v_of(self, row) -> np.ndarray:
        return self.v1 - (np.asarray(row, float) + 0.5 - self.row0) / self.scale


def _outcome(info: dict[str, Any]) -> tuple[str, str | None]:
    """The status word and the border colour (``None``: no border) of a frame."""
    if info.get("collision"):
        return "COLLISION", "failure"
    if info.get("ground_contact"):
        return "GROUND CONTACT", "failure"
    if info.get("out_of_bounds"):
        return "LEFT FLIGHT BOX", "failure"
    if info.get("is_success"):
        return "SUCCESS", "success"
    if info.get("held"):
        return "HELD BEFORE WALL", None
    return "FLYING", None


# the colour map of ranges, near -> far (a perceptually ordered ramp; invalid is black)
_RAMP = np.array([(252, 255, 164), (249, 142, 9), (188, 55, 84), (87, 16, 110), (20, 11, 53)],
                 dtype=float)


def colorize_range(values: np.ndarray, max_range: float) -> np.ndarray:
    """RGB ``(..., 3)`` uint8 of ranges in ``[0, max_range]`` (0.0, invalid, is black)."""
    v = np.asarray(values, dtype=float)
    t = np.clip(v / max_range, 0.0, 1.0) * (len(_RAMP) - 1)
    lo = np.minimum(t.astype(int), len(_RAMP) - 2)
    frac = (t - lo)[..., None]
    rgb = _RAMP[lo] * (1.0 - frac) + _RAMP[lo + 1] * frac
    rgb[v <= 0.0] = 0.0
    return rgb.astype(np.uint8)


def sensor_panel(values: np.ndarray, title: str, max_range: float, height: int,
                 width: int = 272) -> np.ndarray:
    """A ``(height, width, 3)`` panel showing a sensor frame ``values`` (``(1, h, w)`` or
    ``(h, w)``) scaled up by a whole factor, titled, with its nearest valid value."""
    img = np.empty((height, width, 3), np.uint8)
    img[:] = COLORS["background"]
    v = np.asarray(values, dtype=float).reshape(np.shape(values)[-2:])
    h, w = v.shape
    k = max(1, min((width - 16) // w, (height - 4 * CHAR_H - 24) // h))
    big = np.repeat(np.repeat(colorize_range(v, max_range), k, axis=0), k, axis=1)
    r0, c0 = 2 * CHAR_H + 12, (width - w * k) // 2
    img[r0:r0 + h * k, c0:c0 + w * k] = big
    _text(img, c0, 8, title, COLORS["text"])
    valid = v[v > 0]
    near = f"NEAREST {valid.min():.2f} M" if valid.size else "NO RETURN"
    _text(img, c0, r0 + h * k + 8, near, COLORS["text"])
    # the colour ramp, 0 .. max_range
    bar = colorize_range(np.linspace(1e-6, max_range, w * k)[None, :].repeat(CHAR_H, 0), max_range)
    rb = r0 + h * k + CHAR_H + 16
    if rb + 2 * CHAR_H + 4 <= height:
        img[rb:rb + CHAR_H, c0:c0 + w * k] = bar
        _text(img, c0, rb + CHAR_H + 4, f"0 .. {max_range:g} M", COLORS["text"])
    return img


class Renderer:
    """Numpy renderer of ``(H, W, 3)`` uint8 frames (``size=(H, W)``, default 480 x 640); ``human``
    also shows each frame in a matplotlib window. Picklable: the cached background and the window
    are dropped from the pickle and rebuilt on the next frame."""

    def __init__(self, cfg: EnvConfig, human: bool = False, size: tuple[int, int] = (480, 640)):
        h, w = (int(v) for v in size)
        if h < 240 or w < 320:
            raise ValueError(f"size: expected (height, width) of at least (240, 320), got {size}")
        self.cfg = cfg
        self.human = human
        self.size = (h, w)
        self._pvec = vehicle_param_vector(cfg.vehicle)
        v = cfg.vehicle
        self._max_span = v.body_width + 2.0 * v.arm_length + 2.0 * v.prop_radius
        self._trail: list[np.ndarray] = []
        self._trail_key: tuple[Any, int] | None = None
        self._reset_caches()

    # --- state that is rebuilt rather than pickled ---
    def _reset_caches(self) -> None:
        self._sc: Scenario | None = None
        self._base: np.ndarray | None = None            # background without the front view
        self._static: dict[int, np.ndarray] = {}          # next entrance -> full background
        self._views: dict[str, _View] = {}
        self._fronts: dict[int, _View] = {}
        self._entrance_text: list[str] = []
        self._bar_max = 1.0
        self._k: int | None = None
        self._fig = self._im = self._plt = None

    def __getstate__(self) -> dict[str, Any]:
        keep = ("cfg", "human", "size", "_pvec", "_max_span", "_trail", "_trail_key")
        return {k: self.__dict__[k] for k in keep}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._reset_caches()

    # --- layout and background (once per scenario, and once per next entrance) ---
    def _layout(self, sc: Scenario) -> None:
        h, w = self.size
        right = w * 3 // 8
        (x0, x1), (y0, y1), (z0, z1) = _limits(sc, self.cfg)
        ml, mr, mt, mb, gap = 3 * CHAR_W + 4, 8, CHAR_H + 8, CHAR_H + 8, CHAR_H + 10
        aw, ah = w - right - ml - mr, h - mt - mb - gap
        s = min(aw / (x1 - x0), ah / ((y1 - y0) + (z1 - z0)))
        pw, ht, hs = int((x1 - x0) * s), int((y1 - y0) * s), int((z1 - z0) * s)
        c0 = ml + (aw - pw) // 2
        r0 = mt + (ah - ht - hs) // 2
        self._views = {"top": _View(r0, c0, x0, y1, s, ht, pw),
                       "side": _View(r0 + ht + gap, c0, x0, z1, s, hs, pw)}
        self._col_right = w - right + 8
        self._front_side = min(right - 16, h - 8 * (CHAR_H + 5) - 2 * CHAR_H - 16)

    def _draw_base(self, sc: Scenario) -> np.ndarray:
        """Background, grid, walls with their openings, start, goals, axes and titles."""
        h, w = self.size
        img = np.empty((h, w, 3), np.uint8)
        img[:] = COLORS["background"]
        (x0, x1), (y0, y1), (z0, z1) = _limits(sc, self.cfg)
        for name, lat, (v0, v1) in (("top", 1, (y0, y1)), ("side", 2, (z0, z1))):
            view = self._views[name]
            ra, rb, ca, cb = view.clip
            # 1 m grid
            for u in np.arange(np.ceil(x0), x1 + 1e-9):
                _, c = view.px(u, v1)
                _rect(img, ra, rb, c, c + 1, COLORS["grid"], view.clip)
            for v in np.arange(np.ceil(v0), v1 + 1e-9):
                r, _ = view.px(x0, v)
                _rect(img, r, r + 1, ca, cb, COLORS["grid"], view.clip)
                label = f"{v + 0.0:.0f}"
                _text(img, ca - len(label) * CHAR_W - 3, int(r) - CHAR_H // 2, label, COLORS["text"])
            # walls: the slab above and below (or left and right of) the opening; a tilted or
            # polygon wall as its section by the plane through the opening's centre
            for e in sc.entrances:
                if e.general:
                    rows = np.arange(ra, rb)
                    cols = np.arange(ca, cb)
                    X = view.u_of(cols)[None, :]
                    V = view.v_of(rows)[:, None]
                    other = np.full((len(rows), len(cols)), e.center[3 - lat])
                    solid = wall_solid(e, X, V, other) if lat == 1 else wall_solid(e, X, other, V)
                    img[ra:rb, ca:cb][solid] = COLORS["wall"]
                    continue
                half = 0.5 * (e.opening_width if lat == 1 else e.opening_height)
                c = e.center[lat]
                rf, cf = view.px(e.x_front, c - half)
                rt, ct = view.px(e.x_back, c + half)
                _rect(img, rf, rb, cf, ct, COLORS["wall"], view.clip)
                _rect(img, ra, rt, cf, ct, COLORS["wall"], view.clip)
            r, c = view.px(sc.start.position[0], sc.start.position[lat])
            _marker(img, r, c, COLORS["start"], 3, False, view.clip)
            for g in sc.goals:
                r, c = view.px(g[0], g[lat])
                _marker(img, r, c, COLORS["goal"], 6, True, view.clip)
            self._frame_box(img, view.clip)
            title = "TOP  X-Y" if name == "top" else "SIDE  X-Z"
            _text(img, ca, ra - CHAR_H - 4, title, COLORS["text"])
        side = self._views["side"]
        for u in np.arange(np.ceil(x0), x1 + 1e-9):
            _, c = side.px(u, z0)
            label = f"{u + 0.0:.0f}"
            _text(img, int(c) - len(label) * CHAR_W // 2 + 1, side.clip[1] + 4, label, COLORS["text"])
        _text(img, side.clip[3] - CHAR_W, side.clip[1] + 4, "X", COLORS["text"])
        # what the status shows about each entrance, and the bars' full scale
        v = self.cfg.vehicle
        lim = self.cfg.limits
        self._entrance_text = [
            (f"CYL D {e.opening_width:.2f}" if e.type == "cylinder"
             else f"RECT {e.opening_width:.2f}X{e.opening_height:.2f}" if e.type == "rectangle"
             else f"POLY {len(e.vertices)} {e.opening_width:.2f}X{e.opening_height:.2f}")
            + (" TILTED" if any(e.orientation[:2]) else "")
            + ("" if e.passable(v, lim) else " IMPASSABLE") for e in sc.entrances]
        self._bar_max = 1.1 * max([self._max_span] + [e.opening_width for e in sc.entrances])
        return img

    @staticmethod
    def _frame_box(img: np.ndarray, clip: tuple[int, int, int, int]) -> None:
        ra, rb, ca, cb = clip
        img[ra - 1, ca - 1:cb + 1] = COLORS["axis"]
        img[rb, ca - 1:cb + 1] = COLORS["axis"]
        img[ra - 1:rb + 1, ca - 1] = COLORS["axis"]
        img[ra - 1:rb + 1, cb] = COLORS["axis"]

    def _draw_front(self, sc: Scenario, k: int) -> np.ndarray:
        """The base with the front view (y-z, looking along +x) of entrance ``k`` (-1: none)."""
        img = self._base.copy()
        h, _ = self.size
        fs = self._front_side
        r0, c0 = h - fs - CHAR_H // 2 - 4, self._col_right
        if k < 0:
            view = _View(r0, c0, -1.0, 2.0, fs / 2.0, fs, fs)
            img[r0:r0 + fs, c0:c0 + fs] = COLORS["background"]
            _text(img, c0 + 4, r0 + fs // 2 - CHAR_H // 2, "NO WALL", COLORS["text"])
        else:
            e = sc.entrances[k]
            half = max(0.9, 0.75 * max(e.opening_width, e.opening_height) + 0.15)
            # horizontal axis -y: the wall as seen from the start, +y to the left
            view = _View(r0, c0, -e.center[1] - half, e.center[2] + half, fs / (2 * half), fs, fs)
            u = view.u_of(np.arange(c0, c0 + fs))[None, :]
            vv = view.v_of(np.arange(r0, r0 + fs))[:, None]
            dy, dz = -u - e.center[1], vv - e.center[2]
            if e.general:
                hole = front_hole(e, np.broadcast_to(-u, (fs, fs)), np.broadcast_to(vv, (fs, fs)))
            elif e.type == "cylinder":
                hole = dy * dy + dz * dz <= e.radius ** 2
            else:
                hole = (np.abs(dy) <= 0.5 * e.width) & (np.abs(dz) <= 0.5 * e.height)
            patch = np.empty((fs, fs, 3), np.uint8)
            patch[:] = COLORS["wall"]
            patch[hole] = COLORS["background"]
            patch[np.broadcast_to(vv < 0.0, hole.shape)] = COLORS["ground"]
            img[r0:r0 + fs, c0:c0 + fs] = patch
            rc, cc = view.px(-e.center[1], e.center[2])
            _rect(img, rc, rc + 1, cc - 4, cc + 5, COLORS["grid"], view.clip)
            _rect(img, rc - 4, rc + 5, cc, cc + 1, COLORS["grid"], view.clip)
        self._frame_box(img, view.clip)
        title = "FRONT  Y-Z" if k < 0 else f"FRONT  Y-Z  WALL {k + 1}"
        _text(img, c0, r0 - CHAR_H - 4, title, COLORS["text"])
        self._fronts[k] = view
        return img

    def _background(self, sc: Scenario, k: int) -> np.ndarray:
        if sc is not self._sc and sc != self._sc:
            self._sc, self._static, self._fronts = sc, {}, {}
            self._layout(sc)
            self._base = self._draw_base(sc)
        else:
            self._sc = sc       # an equal scenario: keep the cache, compare by identity next time
        bg = self._static.get(k)
        if bg is None:
            bg = self._static[k] = self._draw_front(sc, k)
        return bg

    # --- per frame ---
    def pixel(self, view: str, a: float, b: float) -> tuple[int, int]:
        """The ``(row, col)`` of a world point in the last frame's ``"top"`` (x, y), ``"side"``
        (x, z) or ``"front"`` (y, z) view, e.g. to check or annotate frames."""
        if view == "front":
            k = self._k
            if k is None or k not in self._fronts:
                raise ValueError("view: no frame drawn yet")
            r, c = self._fronts[k].px(-a, b)
        else:
            if view not in ("top", "side"):
                raise ValueError(f"view: expected 'top', 'side' or 'front', got {view!r}")
            if view not in self._views:
                raise ValueError("view: no frame drawn yet")
            r, c = self._views[view].px(a, b)
        return int(np.floor(r)), int(np.floor(c))

    def trail(self, sc: Scenario | None, position: np.ndarray, step: int) -> np.ndarray:
        """The positions seen at the frames of the current episode so far, ``position`` appended,
        for callers that do not record the path (the vector env): a new scenario object or a
        smaller ``step`` than the last call's starts a new trail."""
        key = self._trail_key
        if key is None or key[0] is not sc or step < key[1]:
            self._trail = []
        self._trail_key = (sc, int(step))
        self._trail.append(np.array(position[:3], dtype=float))
        return np.asarray(self._trail)

    def draw(self, sc: Scenario | None, state: np.ndarray, path: np.ndarray,
             info: dict[str, Any] | None = None,
             sensor: tuple[str, np.ndarray, float] | None = None) -> np.ndarray:
        """Draw one frame and return it as an ``(H, W, 3)`` uint8 array; with ``sensor``
        (``(title, values, max_range)``) the sensor's panel is appended on the right."""
        frame = self._compose(sc, state, path, info or {})
        if sensor is not None:
            panel = sensor_panel(sensor[1], sensor[0], sensor[2], self.size[0])
            frame = np.concatenate([frame, panel], axis=1)
        return self._show(frame)

    def _compose(self, sc: Scenario | None, state: np.ndarray, path: np.ndarray,
                 info: dict[str, Any]) -> np.ndarray:
        if sc is None:
            frame = np.empty(self.size + (3,), np.uint8)
            frame[:] = COLORS["background"]
            _text(frame, 8, 8, "NO SCENARIO: CALL RESET()", COLORS["text"])
            return frame
        n = len(sc.entrances)
        k = min(int(info.get("entrances_passed", 0)), n - 1) if n else -1
        frame = self._background(sc, k).copy()
        self._k = k
        views = [(self._views["top"], 1), (self._views["side"], 2)]
        path = np.asarray(path, dtype=float)
        if path.ndim == 2 and len(path) > 1:
            for view, lat in views:
                r, c = view.px(path[:, 0], path[:, lat])
                _lines(frame, r[:-1], c[:-1], r[1:], c[1:], COLORS["path"], 2, view.clip)
        segs = _segments(state, self._pvec)
        body, arms = segs[:N_BOX_EDGES], segs[N_BOX_EDGES:]
        panels = ((self._views["top"], 0, 1, 1.0), (self._views["side"], 0, 2, 1.0),
                  (self._fronts[k], 1, 2, -1.0))
        for view, hu, hv, sign in panels:
            for part, color, width in ((body, "body", 1), (arms, "arm", 2)):
                ra, ca = view.px(sign * part[:, hu], part[:, hv])
                rb, cb = view.px(sign * part[:, hu + 3], part[:, hv + 3])
                _lines(frame, ra, ca, rb, cb, COLORS[color], width, view.clip)
        if info:
            self._status(frame, info, k)
        return frame

    def _status(self, img: np.ndarray, info: dict[str, Any], k: int) -> None:
        """Outcome, progress, clearance, distances, and the spans as bars against the opening."""
        c0, line = self._col_right, CHAR_H + 5
        word, border = _outcome(info)
        _text(img, c0, 8, word, COLORS[border] if border else COLORS["text"])
        n = len(self._sc.entrances)
        dist_goal = float(info.get("distance_to_goal", np.inf))
        goal = f" GOAL {dist_goal:.2f}" if dist_goal < 100 else ""
        _text(img, c0, 8 + line, f"PASSED {info.get('entrances_passed', 0)}/{n}{goal}",
              COLORS["text"])
        clear = float(info.get("clearance", np.inf))
        _text(img, c0, 8 + 2 * line, f"CLEARANCE {clear:.3f}" if clear < 100 else "CLEARANCE -",
              COLORS["too_wide"] if clear < 0.0 else COLORS["text"])
        dist_wall = float(info.get("distance_to_entrance", np.inf))
        _text(img, c0, 8 + 3 * line,
              f"TO OPENING {dist_wall:.2f}" if k >= 0 and dist_wall < 100 else "TO OPENING -",
              COLORS["text"])
        opening = self._sc.entrances[k].opening_width if k >= 0 else None
        bar0, bar_len = c0 + 11 * CHAR_W, img.shape[1] - 8 - (c0 + 11 * CHAR_W)
        scale = bar_len / self._bar_max
        for j, (label, key) in enumerate((("FRONT", "width_front"), ("REAR", "width_rear"))):
            row = 8 + (4 + j) * line
            width = float(info.get(key, 0.0))
            _text(img, c0, row, f"{label:5s} {width:.2f}", COLORS["text"])
            _rect(img, row, row + CHAR_H, bar0, bar0 + bar_len, COLORS["bar_bg"])
            fits = opening is None or width < opening
            _rect(img, row, row + CHAR_H, bar0, bar0 + min(width, self._bar_max) * scale,
                  COLORS["fits"] if fits else COLORS["too_wide"])
            if opening is not None:
                c = bar0 + min(opening, self._bar_max) * scale
                _rect(img, row - 2, row + CHAR_H + 2, c - 1, c + 1, COLORS["axis"])
        _text(img, c0, 8 + 6 * line, self._entrance_text[k] if k >= 0 else "NO WALL AHEAD",
              COLORS["text"])
        if border:
            color = COLORS[border]
            img[:4], img[-4:], img[:, :4], img[:, -4:] = color, color, color, color

    def _show(self, frame: np.ndarray) -> np.ndarray:
        if self.human:
            if self._fig is None:
                import matplotlib.pyplot as plt

                h, w = self.size
                self._plt = plt
                self._fig = plt.figure(figsize=(w / 80, h / 80), dpi=80)
                ax = self._fig.add_axes((0, 0, 1, 1))
                ax.set_axis_off()
                self._im = ax.imshow(frame)
                plt.ion()
                plt.show(block=False)
            else:
                self._im.set_data(frame)
            self._plt.pause(0.001)
        return frame

    def close(self) -> None:
        """Close the ``human`` window (if open) and drop the cached background."""
        if self._fig is not None:
            self._plt.close(self._fig)
        self._reset_caches()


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
    from morph_gym.rollout import rollout

    frames: list[np.ndarray] = []

    def frame(step) -> None:
        if (step.t + 1) % every == 0 or step.terminated or step.truncated:
            frames.append(env.render())

    rollout(env, policy, seed, on_reset=lambda obs, info: frames.append(env.render()),
            on_step=frame, max_steps=max_steps)
    dt = getattr(env.unwrapped, "cfg").sim.dt
    return save_animation(frames, path, fps=max(1, int(round(1.0 / (dt * every)))))
