"""Entrances and scenarios: plain, validated data, the same in Python, YAML and JSON.

An *entrance* is an opening in a wall: the wall is the slab of ``thickness`` about ``center``,
infinite in its plane, normal to world x unless turned by ``orientation`` (``yaw`` about z, then
``pitch`` about the wall's horizontal axis, ``roll`` of the opening about the normal; radians,
default 0, :func:`morph_gym.polygon.wall_frame`). The opening is a circular hole (``cylinder``,
radius), a rectangle (``rectangle``, width along the wall's horizontal axis, height along its
vertical one) or a simple polygon (``polygon``, ``vertices: [[y, z], ...]`` relative to the centre
in the wall's own plane, convex or not; the area is at least 1e-6 m^2, every coordinate within
10 m of the centre), centred at ``center`` (within 1 km of the origin). A polygon is described by
its own bounding box: vertices given about another point are re-expressed about the box's
centre, which becomes ``center`` (the same opening in the world), so the opening's size, the
observation's offsets and the pass point are the box's. ``orientation: null`` (or leaving it
out) is no rotation, the same as ``{}``. A *scenario* is a start state, the goals, and the
entrances, passed in order::

    start: [0.0, 0.5, 1.0]     # or {position: [...], velocity: [...], arms: [4 angles]}
    goals: [[3.0, 0.0, 1.0], [5.0, 0.5, 1.5]]
    entrances:
      - {type: cylinder,  center: [2.0, 0.0, 1.0], radius: 0.15, thickness: 0.1}
      - {type: rectangle, center: [4.0, 0.0, 1.0], width: 0.3, height: 0.5, thickness: 0.1}
      - {type: polygon, center: [6.0, 0.0, 1.2], thickness: 0.1, orientation: {yaw: 0.3},
         vertices: [[-0.3, -0.2], [0.3, -0.2], [0.3, 0.0], [0.0, 0.0], [0.0, 0.3], [-0.3, 0.3]]}

Goal ``i`` is the waypoint behind entrance ``i`` (it must lie behind that wall) and is retired once
that entrance is passed; goals after the last entrance are visited in order; the last goal is the
final one.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence

import numpy as np
from numba import njit

from morph_gym.config import load_file
from morph_gym.arms import max_reach
from morph_gym.dynamics import vehicle_param_vector
from morph_gym.kernel_cache import drop_stale_kernel_cache
from morph_gym.layout import POLYGON_VERTICES
from morph_gym.params import (MIN_WALL_THICKNESS, SHAPES, Limits, Openings, Randomization,
                              VehicleParams, finite_number)
from morph_gym.passability import (CIRCLE_SIDES, N_WITNESS, W_RATIO, clip_polygon,
                                   opening_polygon, search_opening)
from morph_gym.polygon import opening_problem, polygon_problem, wall_frame

__all__ = ["Entrance", "Start", "Scenario", "PAPER_SCENARIOS", "paper_scenario", "resolve_scenario",
           "sample_scenario", "sample_into", "scenario_from_arrays", "randomization_vector",
           "draws_per_scenario", "opening_passable", "opening_ratio", "opening_ratio_kernel",
           "start_speed", "pack_entrances", "pack_goals", "ENTRANCE_TYPES",
           "E_TYPE", "E_X", "E_Y", "E_Z", "E_A", "E_B", "E_T", "E_PASSABLE", "E_GENERAL",
           "E_RATIO", "E_YAW", "E_PITCH", "E_ROLL", "E_FRAME", "E_NV", "E_VY", "E_VZ", "N_ECOLS",
           "CYLINDER", "RECTANGLE", "POLYGON", "MAX_VERTICES", "MAX_TILT", "sample_irregular_into",
           "openings_vector", "unit_shape", "search_row", "limit_vector", "opening_room",
           "slabs_meet"]

ENTRANCE_TYPES = ("cylinder", "rectangle", "polygon")
CYLINDER, RECTANGLE, POLYGON = 0, 1, 2
MAX_VERTICES = POLYGON_VERTICES   # vertices of a polygon opening
MAX_TILT = math.pi / 3     # |yaw| and |pitch| of a wall, at most 60 degrees
ORIENTATION_KEYS = ("yaw", "pitch", "roll")
# Columns of the packed entrance array read by the compiled kernels: type, centre, half sizes of the
# opening along its axes (the radius twice for a cylinder; a polygon's largest |y| and |z|), wall
# thickness, passable flag; then, for a tilted or polygon wall (E_GENERAL = 1): the clearance
# ratio found by the passability search, yaw, pitch, roll, the wall frame's columns n, u, v
# (world), the vertex count and the vertices' y and z (in the wall's plane, relative to the centre).
E_TYPE, E_X, E_Y, E_Z, E_A, E_B, E_T, E_PASSABLE = range(8)
E_GENERAL, E_RATIO, E_YAW, E_PITCH, E_ROLL = range(8, 13)
E_FRAME = 13                       # 9 entries: n (3), u (3), v (3)
E_NV = E_FRAME + 9
E_VY = E_NV + 1
E_VZ = E_VY + MAX_VERTICES
N_ECOLS = E_VZ + MAX_VERTICES
_ARM_LIMITS = (0.0, math.pi / 2)
# Bounds on an entrance's coordinates (m): a centre within MAX_CENTER of the origin, a polygon's
# vertices within MAX_VERTEX of its centre (the observation's vertex range); far beyond any flight
# box, and small enough that no geometric check overflows.
MAX_CENTER = 1e3
MAX_VERTEX = 10.0
# a polygon whose bounding box's centre is this close to its given centre (m) is kept as given
RECENTER_TOL = 1e-9


def _vec(where: str, v: Any, n: int = 3) -> tuple[float, ...]:
    if isinstance(v, (str, bytes)) or not isinstance(v, (Sequence, np.ndarray)) or len(v) != n:
        raise ValueError(f"{where}: expected {n} numbers, got {v!r}")
    return tuple(finite_number(f"{where}[{i}]", x) for i, x in enumerate(v))


def _keys(where: str, d: Mapping[str, Any], required: set[str], optional: set[str]) -> None:
    unknown = sorted(set(d) - required - optional)
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: unknown key (expected {sorted(required | optional)})")
    missing = sorted(required - set(d))
    if missing:
        raise ValueError(f"{where}.{missing[0]}: missing key")


def _orientation(where: str, d: Any) -> tuple[float, float, float]:
    """``(yaw, pitch, roll)`` from a mapping with some of those keys (missing ones are 0)."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{where}: expected a mapping with keys {list(ORIENTATION_KEYS)}, got {d!r}")
    unknown = sorted(set(d) - set(ORIENTATION_KEYS))
    if unknown:
        raise ValueError(f"{where}.{unknown[0]}: unknown key (expected some of "
                         f"{list(ORIENTATION_KEYS)})")
    out = []
    for k in ORIENTATION_KEYS:
        v = finite_number(f"{where}.{k}", d.get(k, 0.0))
        if k != "roll" and abs(v) > MAX_TILT + 1e-12:
            raise ValueError(f"{where}.{k}: |{k}| must be at most 60 degrees "
                             f"({MAX_TILT:.4f} rad), got {v}")
        out.append(v)
    return tuple(out)


def _vertices(where: str, v: Any) -> tuple[tuple[tuple[float, float], ...], tuple[float, float]]:
    """The vertices of a simple polygon, checked (``ValueError`` naming ``where``), made relative
    to the centre of their own bounding box, and that centre's offset ``(dy, dz)`` from the
    given centre (zero for a polygon already centred on its box): the opening's size is its
    bounding box, whatever centre it was given."""
    if isinstance(v, (str, bytes)) or not isinstance(v, (Sequence, np.ndarray)):
        raise ValueError(f"{where}: expected a list of [y, z] pairs, got {v!r}")
    if not 3 <= len(v) <= MAX_VERTICES:
        raise ValueError(f"{where}: a polygon needs 3 to {MAX_VERTICES} vertices, got {len(v)}")
    pts = tuple(_vec(f"{where}[{i}]", q, 2) for i, q in enumerate(v))
    for i, q in enumerate(pts):
        if max(abs(q[0]), abs(q[1])) > MAX_VERTEX:
            raise ValueError(f"{where}[{i}]: {list(q)} is farther than {MAX_VERTEX} m from the "
                             "centre (vertices are relative to the centre)")
    arr = np.asarray(pts, dtype=float)
    why = polygon_problem(arr[:, 0].copy(), arr[:, 1].copy())
    if why is not None:
        raise ValueError(f"{where}: {why}")
    mid = 0.5 * (arr.min(axis=0) + arr.max(axis=0))
    if np.abs(mid).max() > RECENTER_TOL:
        arr = arr - mid
        pts = tuple((float(q[0]), float(q[1])) for q in arr)
    else:                          # centred to rounding: kept as given (a fixed point)
        mid = np.zeros(2)
    why = opening_problem(arr[:, 0].copy(), arr[:, 1].copy())
    if why is not None:
        raise ValueError(f"{where}: {why}")
    return pts, (float(mid[0]), float(mid[1]))


@dataclass(frozen=True)
class Entrance:
    """One opening in a wall (see the module docstring)."""

    type: Literal["cylinder", "rectangle", "polygon"]
    center: tuple[float, float, float]
    thickness: float
    radius: float | None = None
    width: float | None = None
    height: float | None = None
    vertices: tuple[tuple[float, float], ...] | None = None
    orientation: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def kind(self) -> int:
        """The packed type code (CYLINDER, RECTANGLE, POLYGON)."""
        return ENTRANCE_TYPES.index(self.type)

    @property
    def general(self) -> bool:
        """A polygon or a turned wall: checked and labelled by the general code paths (upright
        cylinders and rectangles keep their closed forms)."""
        return self.type == "polygon" or any(a != 0.0 for a in self.orientation)

    @property
    def frame(self) -> np.ndarray:
        """The wall's rotation (3 x 3; columns: normal n, the opening's axes u and v)."""
        out = np.empty((3, 3))
        wall_frame(*self.orientation, out)
        return out

    @property
    def normal(self) -> np.ndarray:
        """The wall's unit normal (world; +x when upright)."""
        return self.frame[:, 0]

    @property
    def half_sizes(self) -> tuple[float, float]:
        """Half extents of the opening along its axes u, v (a polygon's largest |y| and |z|)."""
        if self.type == "cylinder":
            return self.radius, self.radius
        if self.type == "rectangle":
            return 0.5 * self.width, 0.5 * self.height
        v = np.abs(np.asarray(self.vertices))
        return float(v[:, 0].max()), float(v[:, 1].max())

    @property
    def opening_width(self) -> float:
        """Span of the opening along its horizontal axis (m; a polygon's twice largest |y|)."""
        return 2.0 * self.half_sizes[0]

    @property
    def opening_height(self) -> float:
        """Span of the opening along its vertical axis (m; a polygon's twice largest |z|)."""
        return 2.0 * self.half_sizes[1]

    @property
    def x_front(self) -> float:
        """World x where the wall's front face crosses the line through the centre along world
        x (for a turned wall: the face plane ``n . (p - c) = -t/2`` at y, z of the centre)."""
        return self.center[0] - 0.5 * self.thickness / self.normal[0]

    @property
    def x_back(self) -> float:
        """World x where the wall's back face crosses the line through the centre along world
        x (for a turned wall: the face plane ``n . (p - c) = +t/2`` at y, z of the centre)."""
        return self.center[0] + 0.5 * self.thickness / self.normal[0]

    def depth(self, point: Sequence[float]) -> float:
        """Signed distance of ``point`` from the wall's mid-plane along its normal (negative in
        front of the wall)."""
        return float(np.dot(self.normal, np.asarray(point, dtype=float) - np.asarray(self.center)))

    def polygon(self) -> np.ndarray:
        """The opening's outline in its own plane ``(k, 2)``: a polygon's vertices, a rectangle's
        corners, a circle's inscribed regular polygon (what the passability search uses)."""
        row = np.zeros(N_ECOLS)
        _pack_geometry(self, row)
        py, pz = np.empty(max(MAX_VERTICES, CIRCLE_SIDES)), np.empty(max(MAX_VERTICES, CIRCLE_SIDES))
        k = opening_polygon(int(row[E_TYPE]), row[E_A], row[E_B], row[E_VY:E_VY + MAX_VERTICES],
                            row[E_VZ:E_VZ + MAX_VERTICES], int(row[E_NV]), py, pz)
        return np.stack([py[:k], pz[:k]], axis=1)

    def search(self, vehicle: VehicleParams, limits: Limits) -> np.ndarray:
        """The passability search's witness (:mod:`morph_gym.passability`, ``W_*`` entries)."""
        return _search_cached(self, vehicle, limits).copy()

    def clearance_ratio(self, vehicle: VehicleParams, limits: Limits | None = None) -> float:
        """The opening's size over what the best reachable configuration needs: > 1 exactly when
        :meth:`passable`. Upright cylinders and rectangles: the closed form of
        :func:`opening_ratio` (H configuration, level); tilted or polygon openings: the
        passability search (needs ``limits``: servo range, roll and pitch bounds)."""
        if self.general:
            if limits is None:
                raise ValueError("limits: the passability search of a tilted or polygon opening "
                                 "needs the actuator limits (servo range, roll and pitch bounds)")
            return float(_search_cached(self, vehicle, limits)[W_RATIO])
        return opening_ratio(self.kind, 0.5 * self.opening_width, 0.5 * self.opening_height,
                             0.5 * vehicle.body_width, 0.5 * vehicle.body_height,
                             vehicle.prop_radius)

    def passable(self, vehicle: VehicleParams, limits: Limits | None = None) -> bool:
        """Whether a reachable configuration fits through the opening.

        Upright rectangle: the H span (body width plus propellers) and the body height must fit.
        Upright circle: the body's cross-section corners must fit too, so the threshold is the
        half diagonal of the 0.25 x 0.15 m section (0.146 m), stricter than the paper's 0.125 m
        radius. Tilted or polygon openings: the passability search finds a configuration with a
        clearance ratio above 1 (:mod:`morph_gym.passability`; needs ``limits``).
        """
        if self.general:
            return self.clearance_ratio(vehicle, limits) > 1.0
        return opening_passable(self.kind, 0.5 * self.opening_width, 0.5 * self.opening_height,
                                0.5 * vehicle.body_width, 0.5 * vehicle.body_height,
                                vehicle.prop_radius)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "entrance") -> "Entrance":
        if not isinstance(d, Mapping):
            raise ValueError(f"{where}: expected a mapping, got {d!r}")
        kind = d.get("type")
        if kind not in ENTRANCE_TYPES:
            raise ValueError(f"{where}.type: unknown entrance type {kind!r} "
                             f"(expected one of {list(ENTRANCE_TYPES)})")
        optional = {"thickness", "orientation"}
        if kind == "cylinder":
            _keys(where, d, {"type", "center", "radius"}, optional)
        elif kind == "rectangle":
            _keys(where, d, {"type", "center", "width", "height"}, optional)
        else:
            _keys(where, d, {"type", "center", "vertices"}, optional)
        center = _vec(f"{where}.center", d["center"])
        if max(abs(c) for c in center) > MAX_CENTER:
            raise ValueError(f"{where}.center: {list(center)} is farther than {MAX_CENTER:g} m "
                             "from the origin")
        thickness = finite_number(f"{where}.thickness", d.get("thickness", 0.1))
        if thickness < MIN_WALL_THICKNESS:
            raise ValueError(f"{where}.thickness: must be at least {MIN_WALL_THICKNESS} m (the "
                             f"collision check's thinnest wall), got {thickness}")
        sizes: dict[str, Any] = {}
        for k in ("radius", "width", "height"):
            if k in d:
                sizes[k] = finite_number(f"{where}.{k}", d[k])
                if sizes[k] <= 0:
                    raise ValueError(f"{where}.{k}: must be positive, got {sizes[k]}")
                # the opening's half extents within MAX_VERTEX, as a polygon's vertices
                top = MAX_VERTEX if k == "radius" else 2.0 * MAX_VERTEX
                if sizes[k] > top:
                    raise ValueError(f"{where}.{k}: at most {top:g} m, got {sizes[k]:g}")
        raw = d.get("orientation")
        orientation = _orientation(f"{where}.orientation", {} if raw is None else raw)
        if kind == "polygon":
            sizes["vertices"], (dy, dz) = _vertices(f"{where}.vertices", d["vertices"])
            if dy or dz:               # the centre of the opening's bounding box, in the world
                frame = np.empty((3, 3))
                wall_frame(*orientation, frame)
                c = np.asarray(center) + dy * frame[:, 1] + dz * frame[:, 2]
                center = tuple(float(x) for x in c)
        return cls(type=kind, center=center, thickness=thickness, orientation=orientation,
                   **sizes)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"type": self.type, "center": list(self.center)}
        if self.type == "cylinder":
            d["radius"] = self.radius
        elif self.type == "rectangle":
            d["width"], d["height"] = self.width, self.height
        else:
            d["vertices"] = [list(v) for v in self.vertices]
        d["thickness"] = self.thickness
        if any(a != 0.0 for a in self.orientation):
            d["orientation"] = dict(zip(ORIENTATION_KEYS, self.orientation))
        return d


def _pack_geometry(e: Entrance, row: np.ndarray) -> None:
    """The geometry columns of one packed entrance row (not the passable flag or ratio)."""
    row[:] = 0.0
    row[E_TYPE] = e.kind
    row[E_X:E_Z + 1] = e.center
    row[E_A], row[E_B] = e.half_sizes
    row[E_T] = e.thickness
    row[E_YAW:E_ROLL + 1] = e.orientation
    row[E_FRAME:E_FRAME + 9] = e.frame.T.ravel()          # n, u, v
    if e.general:
        row[E_GENERAL] = 1.0
    if e.type == "polygon":
        v = np.asarray(e.vertices, dtype=float)
        row[E_NV] = len(v)
        row[E_VY:E_VY + len(v)] = v[:, 0]
        row[E_VZ:E_VZ + len(v)] = v[:, 1]


def _hull(pts: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of 2-D points, monotone chain."""
    pts = np.unique(np.round(pts, 12), axis=0)
    if len(pts) <= 2:
        return pts

    def half(seq):
        out: list[np.ndarray] = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out
    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def slabs_meet(a: Entrance, b: Entrance, low: Sequence[float], high: Sequence[float]) -> bool:
    """Whether the walls (slabs) of ``a`` and ``b`` share a point inside the box ``low .. high``:
    the box's image under ``p -> (n_a . p, n_b . p)`` is the hull of its corners' images, which
    must meet the rectangle of both slabs' bounds."""
    na, nb = a.normal, b.normal
    corners = np.array([[(low, high)[(m >> c) & 1][c] for c in range(3)] for m in range(8)])
    img = _hull(np.stack([corners @ na, corners @ nb], axis=1))
    fa, fb = float(na @ np.asarray(a.center)), float(nb @ np.asarray(b.center))
    ha, hb = 0.5 * a.thickness, 0.5 * b.thickness
    py, pz = img[:, 0].copy(), img[:, 1].copy()
    m = len(py)
    qy, qz = np.empty(m + 8), np.empty(m + 8)
    py, pz = np.resize(py, m + 8), np.resize(pz, m + 8)
    for ca, cb, c in ((1.0, 0.0, fa + ha), (-1.0, 0.0, ha - fa), (0.0, 1.0, fb + hb),
                      (0.0, -1.0, hb - fb)):
        m = clip_polygon(py, pz, m, ca, cb, c, qy, qz)
        if m == 0:
            return False
        py[:m], pz[:m] = qy[:m], qz[:m]
    return True


def limit_vector(limits: Limits) -> tuple[float, float, float, float]:
    """``(roll_max, pitch_max, arm_lo, arm_hi)``: the limits the passability search reads."""
    return (limits.roll_max, limits.pitch_max, limits.arm_range[0], limits.arm_range[1])


@lru_cache(maxsize=4096)
def _search_cached(e: Entrance, vehicle: VehicleParams, limits: Limits) -> np.ndarray:
    drop_stale_kernel_cache()
    row = np.zeros(N_ECOLS)
    _pack_geometry(e, row)
    out = np.zeros(N_WITNESS)
    search_row(row, vehicle_param_vector(vehicle), np.asarray(limit_vector(limits)), out)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class Start:
    """Initial state: position, velocity, servo angles (at rest in X by default)."""

    position: tuple[float, float, float]
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    arms: tuple[float, float, float, float] = (math.pi / 4,) * 4

    @classmethod
    def from_spec(cls, spec: Any, where: str = "start") -> "Start":
        if isinstance(spec, Mapping):
            _keys(where, spec, {"position"}, {"velocity", "arms"})
            pos = _vec(f"{where}.position", spec["position"])
            vel = _vec(f"{where}.velocity", spec.get("velocity", (0.0, 0.0, 0.0)))
            arms = _vec(f"{where}.arms", spec.get("arms", (math.pi / 4,) * 4), 4)
            for i, a in enumerate(arms):
                if not _ARM_LIMITS[0] <= a <= _ARM_LIMITS[1]:
                    raise ValueError(f"{where}.arms[{i}]: must be in [0, pi/2], got {a}")
            return cls(pos, vel, arms)
        return cls(_vec(where, spec))

    def to_dict(self) -> dict[str, Any]:
        return {"position": list(self.position), "velocity": list(self.velocity),
                "arms": list(self.arms)}


@dataclass(frozen=True)
class Scenario:
    """A start, goals and entrances; construct with :meth:`from_dict` to get validation."""

    start: Start
    goals: tuple[tuple[float, float, float], ...]
    entrances: tuple[Entrance, ...]
    name: str = ""

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], name: str = "") -> "Scenario":
        if not isinstance(d, Mapping):
            raise ValueError(f"scenario: expected a mapping, got {type(d).__name__}")
        _keys("scenario", d, {"start", "goals"}, {"entrances", "name"})
        start = Start.from_spec(d["start"])
        goals_raw = d["goals"]
        if isinstance(goals_raw, (str, bytes)) or not isinstance(goals_raw, Sequence) \
                or len(goals_raw) == 0:
            raise ValueError(f"goals: expected a non-empty list of points, got {goals_raw!r}")
        goals = tuple(_vec(f"goals[{i}]", g) for i, g in enumerate(goals_raw))
        ents_raw = d.get("entrances", []) or []
        if not isinstance(ents_raw, Sequence) or isinstance(ents_raw, (str, bytes)):
            raise ValueError(f"entrances: expected a list, got {ents_raw!r}")
        ents = tuple(Entrance.from_dict(e, f"entrances[{i}]") for i, e in enumerate(ents_raw))
        sc = cls(start, goals, ents, str(d.get("name", name) or name))
        sc.validate()
        return sc

    def validate(self) -> None:
        """Raise ``ValueError`` naming the field if the scenario is not physically consistent:
        walls in order and apart (a turned wall: each centre behind the previous slab and the
        previous centre in front of it, parallel slabs disjoint; whether turned slabs meet inside
        the flight box is checked by the simulator), no goal inside a wall, goal ``i`` behind the
        wall of entrance ``i``, the start in front of the first wall."""
        for i in range(1, len(self.entrances)):
            a, b = self.entrances[i - 1], self.entrances[i]
            if not (a.general or b.general):
                apart = b.x_front > a.x_back
            else:
                gap = 0.5 * (a.thickness + b.thickness)
                apart = a.depth(b.center) > gap and b.depth(a.center) < -gap
            if not apart:
                raise ValueError(f"entrances[{i}].center: wall overlaps or precedes the wall of "
                                 f"entrances[{i - 1}] (walls must be disjoint and in order of x)")
        for i, g in enumerate(self.goals):
            for j, e in enumerate(self.entrances):
                inside = e.x_front <= g[0] <= e.x_back if not e.general else \
                    abs(e.depth(g)) <= 0.5 * e.thickness
                if inside:
                    raise ValueError(f"goals[{i}]: inside the wall of entrances[{j}]")
        for i, (g, e) in enumerate(zip(self.goals, self.entrances)):
            behind = g[0] > e.x_back if not e.general else e.depth(g) > 0.5 * e.thickness
            if not behind:
                raise ValueError(f"goals[{i}]: {list(g)} is in front of the wall of "
                                 f"entrances[{i}] (goal {i} is the waypoint behind entrance {i})")
        if self.entrances:
            e = self.entrances[0]
            front = self.start.position[0] >= e.x_front if not e.general else \
                e.depth(self.start.position) >= -0.5 * e.thickness
            if front:
                raise ValueError("start.position: must be in front of the first wall (before its "
                                 "front face along " + ("world x)" if not e.general else
                                                        "the wall's normal)"))

    @classmethod
    def from_file(cls, path: str | Path) -> "Scenario":
        """A scenario from a YAML or JSON file (read safely; errors name the file)."""
        path = Path(path)
        data = load_file(path, "scenario")
        if not isinstance(data, Mapping):
            raise ValueError(f"scenario: {path} must hold a mapping, got {type(data).__name__}")
        try:
            return cls.from_dict(data, name=path.stem)
        except ValueError as e:
            raise ValueError(f"scenario {path}: {e}") from None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"start": self.start.to_dict(), "goals": [list(g) for g in self.goals],
                             "entrances": [e.to_dict() for e in self.entrances]}
        if self.name:
            d["name"] = self.name
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    def passable(self, vehicle: VehicleParams, limits: Limits | None = None) -> bool:
        """Whether every entrance is passable (the final goal can be reached)."""
        return all(e.passable(vehicle, limits) for e in self.entrances)


def _paper(start, goals, entrances, name) -> dict[str, Any]:
    return {"start": start, "goals": goals, "entrances": entrances, "name": name}


_IMPASSABLE_WALL = [{"type": "cylinder", "center": [2.0, 0.0, 1.0], "radius": 0.10,
                     "thickness": 0.1}]
PAPER_SCENARIOS: dict[str, dict[str, Any]] = {
    "spherical": _paper(
        [0.0, 0.5, 1.0], [[3.0, 0.0, 1.0], [5.0, 0.5, 1.5]],
        [{"type": "cylinder", "center": [2.0, 0.0, 1.0], "radius": 0.15, "thickness": 0.1},
         {"type": "cylinder", "center": [4.0, 0.5, 1.5], "radius": 0.25, "thickness": 0.1}],
        "spherical"),
    "impassable-1": _paper([1.0, 0.0, 1.0], [[3.0, 0.0, 1.0]], _IMPASSABLE_WALL, "impassable-1"),
    "impassable-2": _paper([1.0, 0.5, 1.0], [[3.0, 0.0, 1.0]], _IMPASSABLE_WALL, "impassable-2"),
    "impassable-3": _paper([1.0, -0.5, 1.0], [[3.0, 0.0, 1.0]], _IMPASSABLE_WALL, "impassable-3"),
    "rectangular": _paper(
        [1.0, 0.0, 1.0], [[3.0, 0.5, 1.5], [5.0, 0.0, 1.0]],
        [{"type": "rectangle", "center": [2.0, 0.5, 1.5], "width": 0.4, "height": 0.5,
          "thickness": 0.1},
         {"type": "rectangle", "center": [4.0, 0.0, 1.0], "width": 0.3, "height": 0.5,
          "thickness": 0.1}],
        "rectangular"),
}
PAPER_SCENARIOS["impassable"] = PAPER_SCENARIOS["impassable-1"]


def paper_scenario(name: str) -> Scenario:
    """One of the paper's scenarios: spherical, rectangular, impassable(-1/-2/-3)."""
    if name not in PAPER_SCENARIOS:
        raise ValueError(f"scenario: unknown paper scenario {name!r} "
                         f"(expected one of {sorted(PAPER_SCENARIOS)})")
    return Scenario.from_dict(PAPER_SCENARIOS[name], name=name)


def resolve_scenario(spec: Any) -> Scenario:
    """A :class:`Scenario` from a Scenario, a mapping, a YAML/JSON path or a paper scenario name."""
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, Mapping):
        return Scenario.from_dict(spec)
    if isinstance(spec, (str, Path)):
        s = str(spec)
        if s in PAPER_SCENARIOS:
            return paper_scenario(s)
        p = Path(s)
        if p.suffix in (".yaml", ".yml", ".json"):
            if not p.is_file():
                raise ValueError(f"scenario: no such file {p}")
            return Scenario.from_file(p)
        raise ValueError(f"scenario: {s!r} is neither a paper scenario "
                         f"({sorted(PAPER_SCENARIOS)}) nor a .yaml/.json file")
    raise ValueError(f"scenario: expected a mapping, a path or a name, got {type(spec).__name__}")


# Layout of the randomisation vector read by the compiled sampler.
(R_DIFF, R_NLO, R_NHI, R_CYL, R_IMP, R_RAD, R_IRAD, R_RW, R_IRW, R_RH, R_THICK, R_SLAT, R_SH,
 R_EDIST, R_ELAT, R_EH, R_GDIST, R_GLAT, R_GVERT, R_EASY, R_HW, R_HH, R_RP, R_RATIO,
 R_SPEED) = (0, 1, 2, 3, 4, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31, 33, 34, 35, 36,
             37, 39)
N_RAND = 41
DRAWS_PER_ENTRANCE = 11


def randomization_vector(rand: Randomization, vehicle: VehicleParams) -> np.ndarray:
    """Pack :class:`Randomization` (and the vehicle sizes the sampler needs) into a flat vector."""
    r = np.zeros(N_RAND)
    r[R_DIFF], r[R_NLO], r[R_NHI] = rand.difficulty, rand.n_entrances[0], rand.n_entrances[1]
    r[R_CYL], r[R_IMP] = rand.cylinder_share, rand.impassable_share
    pairs = ((R_RAD, rand.radius), (R_IRAD, rand.impassable_radius), (R_RW, rand.rect_width),
             (R_IRW, rand.impassable_rect_width), (R_RH, rand.rect_height),
             (R_THICK, rand.thickness), (R_SLAT, rand.start_lateral), (R_SH, rand.start_height),
             (R_EDIST, rand.entrance_distance), (R_ELAT, rand.entrance_lateral),
             (R_EH, rand.entrance_height), (R_GDIST, rand.goal_distance),
             (R_GLAT, rand.goal_lateral), (R_GVERT, rand.goal_vertical),
             (R_RATIO, rand.clearance_ratio), (R_SPEED, rand.start_speed))
    for k, (lo, hi) in pairs:
        r[k], r[k + 1] = lo, hi
    r[R_EASY] = 0.5 * vehicle.x_width + 0.05   # at difficulty 0 the X configuration fits
    r[R_HW], r[R_HH], r[R_RP] = 0.5 * vehicle.body_width, 0.5 * vehicle.body_height, \
        vehicle.prop_radius
    return r


def draws_per_scenario(rand: Randomization, openings: Openings | None = None) -> int:
    """How many uniforms one random scenario consumes (a fixed count, whatever is drawn; the
    start speed's draw comes last and only when it is on, so other scenarios keep their draws).
    With ``openings.enabled``: :func:`sample_irregular_into`'s count."""
    speed = 1 if rand.start_speed[1] > 0 else 0
    if openings is not None and openings.enabled:
        return DRAWS_IRREGULAR_SCENARIO + DRAWS_IRREGULAR * rand.n_entrances[1] + speed
    return 3 + DRAWS_PER_ENTRANCE * rand.n_entrances[1] + speed


def opening_passable(kind, half_y, half_z, hw, hh, rp):
    """Whether the H cross-section (half sizes ``hw`` x ``hh``, propeller radius ``rp``) fits an
    opening of half sizes ``half_y`` x ``half_z`` (``kind`` 0: cylinder of radius ``half_y``)."""
    if kind == CYLINDER:
        return half_y > max(math.sqrt(hw * hw + hh * hh), hw + rp)
    return half_y > hw + rp and half_z > max(hh, rp)


def opening_room(kind, half_y, half_z, hw, hh, rp):
    """How much the H cross-section could still grow on each side and fit the opening (m; > 0
    exactly when :func:`opening_passable`): the room a controller can spend on safety margin."""
    if kind == CYLINDER:
        return half_y - max(math.sqrt(hw * hw + hh * hh), hw + rp)
    return min(half_y - (hw + rp), half_z - max(hh, rp))


def opening_ratio(kind, half_y, half_z, hw, hh, rp):
    """The clearance ratio: the opening's size over what the H cross-section needs, on the
    tighter axis (1: a perfect fit; passable exactly when > 1, :func:`opening_passable`)."""
    if kind == CYLINDER:
        return half_y / max(math.sqrt(hw * hw + hh * hh), hw + rp)
    return min(half_y / (hw + rp), half_z / max(hh, rp))


_passable = njit(cache=True)(opening_passable)
opening_ratio_kernel = njit(cache=True)(opening_ratio)   # for the simulator kernels


@njit(cache=True)
def _uniform(r, k, u):
    return r[k] + (r[k + 1] - r[k]) * u


@njit(cache=True)
def _start_scenario(u, r, ents, start):
    """A scenario's entrance count (from ``u[0]``) and start (``u[1:3]``), every entrance row
    cleared; returns the count."""
    span = r[R_NHI] - r[R_NLO] + 1.0
    n = int(r[R_NLO] + min(math.floor(u[0] * span), span - 1.0))
    start[0] = 0.0
    start[1] = _uniform(r, R_SLAT, u[1])
    start[2] = _uniform(r, R_SH, u[2])
    for row in range(ents.shape[0]):
        for c in range(ents.shape[1]):
            ents[row, c] = 0.0
    return n


@njit(cache=True)
def sample_into(u, r, ents, goals, start):
    """Write a random scenario drawn from uniforms ``u`` into ``ents``/``goals``/``start``.

    ``r`` is a :func:`randomization_vector`; returns ``(n_entrances, n_goals)``. Difficulty ``d``:
    the passable openings' lower size bound moves from "X fits" (d = 0) to the configured one
    (d = 1), the impassable share and the lateral/vertical offsets scale with ``d``.
    """
    d = r[R_DIFF]
    n = _start_scenario(u, r, ents, start)
    x_prev = start[0]
    for k in range(n):
        v = u[3 + DRAWS_PER_ENTRANCE * k: 3 + DRAWS_PER_ENTRANCE * (k + 1)]
        impassable = v[0] < r[R_IMP] * d
        cylinder = v[1] < r[R_CYL]
        xc = x_prev + _uniform(r, R_EDIST, v[2])
        yc = start[1] + d * _uniform(r, R_ELAT, v[3])
        zc = _uniform(r, R_EH, v[4])
        t = _uniform(r, R_THICK, v[5])
        by_ratio = r[R_RATIO + 1] > 0.0 and not impassable
        if cylinder:
            base = R_IRAD if impassable else R_RAD
            lo, hi = r[base], r[base + 1]
            if by_ratio:        # the radius the drawn ratio gives
                need = max(math.sqrt(r[R_HW] ** 2 + r[R_HH] ** 2), r[R_HW] + r[R_RP])
                lo, hi = need * r[R_RATIO], need * r[R_RATIO + 1]
            elif not impassable:
                easy = max(lo, min(r[R_EASY], hi))
                lo = easy + (lo - easy) * d
            ha = lo + (hi - lo) * v[6]
            hb = ha
        else:
            base = R_IRW if impassable else R_RW
            lo, hi = r[base], r[base + 1]
            if by_ratio:        # the width the drawn ratio gives; the height no tighter
                need = 2.0 * (r[R_HW] + r[R_RP])
                lo, hi = need * r[R_RATIO], need * r[R_RATIO + 1]
            elif not impassable:
                easy = max(lo, min(2.0 * r[R_EASY], hi))
                lo = easy + (lo - easy) * d
            ha = 0.5 * (lo + (hi - lo) * v[6])
            hb = 0.5 * _uniform(r, R_RH, v[7])
            if by_ratio:
                hb = max(hb, ha / (r[R_HW] + r[R_RP]) * max(r[R_HH], r[R_RP]))
        ents[k, E_TYPE] = CYLINDER if cylinder else RECTANGLE
        ents[k, E_X], ents[k, E_Y], ents[k, E_Z] = xc, yc, zc
        ents[k, E_A], ents[k, E_B], ents[k, E_T] = ha, hb, t
        ok = _passable(ents[k, E_TYPE], ha, hb, r[R_HW], r[R_HH], r[R_RP])
        ents[k, E_PASSABLE] = 1.0 if ok else 0.0
        gx = xc + 0.5 * t + _uniform(r, R_GDIST, v[8])
        goals[k, 0] = gx
        goals[k, 1] = yc + d * _uniform(r, R_GLAT, v[9])
        goals[k, 2] = max(0.5, zc + d * _uniform(r, R_GVERT, v[10]))
        x_prev = gx
    for k in range(n, goals.shape[0]):
        goals[k, 0] = goals[k, 1] = goals[k, 2] = 0.0
    return n, n


@njit(cache=True)
def start_speed(u, r):
    """The start speed (m/s, along +x) of a scenario drawn from uniforms ``u``: 0 unless the
    range's upper bound is positive, then drawn from the scenario's last uniform."""
    if r[R_SPEED + 1] <= 0.0:
        return 0.0
    return _uniform(r, R_SPEED, u[u.shape[0] - 1])


@njit(cache=True)
def search_row(row, p, lim, out):
    """The passability search (:func:`morph_gym.passability.search_opening`) of one packed
    entrance row, vehicle parameters ``p`` and ``lim = (roll_max, pitch_max, arm_lo, arm_hi)``;
    the witness into ``out``, the clearance ratio returned."""
    frame = np.empty((3, 3))
    for c in range(3):
        for k in range(3):
            frame[k, c] = row[E_FRAME + 3 * c + k]
    py = np.empty(max(CIRCLE_SIDES, MAX_VERTICES))
    pz = np.empty(max(CIRCLE_SIDES, MAX_VERTICES))
    k = opening_polygon(int(row[E_TYPE]), row[E_A], row[E_B], row[E_VY:E_VY + MAX_VERTICES],
                        row[E_VZ:E_VZ + MAX_VERTICES], int(row[E_NV]), py, pz)
    return search_opening(py, pz, k, row[E_T], frame, p, lim[0], lim[1], lim[2], lim[3], out)


# Layout of the openings vector read by the irregular sampler.
(O_TILT, O_YAW, O_PITCH, O_ROLL, O_RATIO, O_IMP, O_EASY, O_NV, O_MAXH, O_SHAPES) = (
    0, 1, 3, 5, 7, 9, 11, 12, 14, 15)
N_OPEN = O_SHAPES + len(SHAPES)
SLOT, L_SHAPE, T_SHAPE, CROSS, U_SHAPE, STAR = range(len(SHAPES))
DRAWS_IRREGULAR_SCENARIO = 6
DRAWS_IRREGULAR = 36
_SHAPE_DRAWS = 4
_STAR_DRAWS = 2 * 10
CLEAR_AHEAD = 0.3          # m: starts and goals are this far beyond the vehicle's reach of a wall
GROUND_CLEAR = 0.4         # m: an irregular opening's lowest point at least this high


def openings_vector(o: Openings) -> np.ndarray:
    """Pack :class:`~morph_gym.params.Openings` into the flat vector of
    :func:`sample_irregular_into` (the shape weights as cumulative shares)."""
    v = np.zeros(N_OPEN)
    v[O_TILT] = o.tilt_share
    for k, rng in ((O_YAW, o.yaw), (O_PITCH, o.pitch), (O_ROLL, o.roll),
                   (O_RATIO, o.clearance_ratio), (O_IMP, o.impassable_ratio),
                   (O_NV, o.polygon_vertices)):
        v[k], v[k + 1] = rng
    v[O_EASY], v[O_MAXH] = o.easy_ratio, o.max_half_size
    w = np.array([o.shapes[k] for k in SHAPES], dtype=float)
    v[O_SHAPES:] = np.cumsum(w) / w.sum()
    return v


@njit(cache=True)
def unit_shape(family, v, nv_draw, star, nv_range, py, pz):
    """The outline of a shape of ``family`` (SLOT .. STAR) about 1 m wide from the uniforms ``v``
    (4), ``nv_draw`` and ``star`` (20), centred on its bounding box; returns the vertex count."""
    if family == SLOT:
        ys = np.array([0.0, 1.0, 1.0, 0.0])
        zs = np.array([0.0, 0.0, 1.0, 1.0]) * (0.12 + 0.33 * v[0])
    elif family == L_SHAPE:
        h = 0.7 + 0.6 * v[0]
        a, b = 0.25 + 0.35 * v[1], h * (0.25 + 0.35 * v[2])
        ys = np.array([0.0, 1.0, 1.0, a, a, 0.0])
        zs = np.array([0.0, 0.0, b, b, h, h])
    elif family == T_SHAPE:
        h = 0.6 + 0.6 * v[0]
        b, a = 0.15 + 0.25 * v[1], 0.2 + 0.3 * v[2]
        y0 = (1.0 - a) * (0.2 + 0.6 * v[3])          # the stem anywhere under the bar
        ys = np.array([0.0, y0, y0, y0 + a, y0 + a, 1.0, 1.0, 0.0])
        zs = np.array([h - b, h - b, 0.0, 0.0, h - b, h - b, h, h])
    elif family == CROSS:
        h = 0.7 + 0.6 * v[0]
        b, a = h * (0.15 + 0.3 * v[1]), 0.15 + 0.3 * v[2]
        zb = (h - b) * (0.3 + 0.4 * v[3])              # the horizontal bar's height
        y0 = 0.5 * (1.0 - a)
        ys = np.array([y0, y0 + a, y0 + a, 1.0, 1.0, y0 + a, y0 + a, y0, y0, 0.0, 0.0, y0])
        zs = np.array([0.0, 0.0, zb, zb, zb + b, zb + b, h, h, zb + b, zb + b, zb, zb])
    elif family == U_SHAPE:
        h = 0.6 + 0.6 * v[0]
        a, b = 0.15 + 0.2 * v[1], h * (0.15 + 0.25 * v[2])
        ys = np.array([0.0, 1.0, 1.0, 1.0 - a, 1.0 - a, a, a, 0.0])
        zs = np.array([0.0, 0.0, h, h, b, b, h, h])
    else:
        # star-shaped about the centre: sorted jittered angles, random radii (convex or not)
        lo, hi = nv_range[0], nv_range[1]
        m = int(lo + min(math.floor(nv_draw * (hi - lo + 1.0)), hi - lo))
        ys = np.empty(m)
        zs = np.empty(m)
        for i in range(m):
            ang = 2.0 * math.pi * (i + 0.8 * (star[i] - 0.5)) / m
            rad = 0.5 * (0.35 + 0.65 * star[10 + i])
            ys[i], zs[i] = rad * math.cos(ang), rad * math.sin(ang)
    k = ys.shape[0]
    for i in range(k):
        py[i], pz[i] = ys[i], zs[i]
    ylo, yhi, zlo, zhi = py[0], py[0], pz[0], pz[0]
    for i in range(k):
        ylo, yhi = min(ylo, py[i]), max(yhi, py[i])
        zlo, zhi = min(zlo, pz[i]), max(zhi, pz[i])
    yc, zc = 0.5 * (ylo + yhi), 0.5 * (zlo + zhi)
    for i in range(k):
        py[i] -= yc
        pz[i] -= zc
    return k


@njit(cache=True)
def _depth(q, row):
    d = 0.0
    for c in range(3):
        d += row[E_FRAME + c] * (q[c] - row[E_X + c])
    return d


@njit(cache=True)
def _place_polygon(row, py, pz, k, scale):
    row[E_NV] = k
    ha, hb = 0.0, 0.0
    for i in range(MAX_VERTICES):
        row[E_VY + i] = py[i] * scale if i < k else 0.0
        row[E_VZ + i] = pz[i] * scale if i < k else 0.0
        if i < k:
            ha, hb = max(ha, abs(row[E_VY + i])), max(hb, abs(row[E_VZ + i]))
    row[E_A], row[E_B] = ha, hb


@njit(cache=True)
def sample_irregular_into(u, r, ro, p, lim, ents, goals, start):
    """Write a random scenario of irregular, tilted openings drawn from uniforms ``u`` into
    ``ents``/``goals``/``start`` (``r``: :func:`randomization_vector`, ``ro``:
    :func:`openings_vector`, ``p``: vehicle parameters, ``lim``: :func:`limit_vector`); returns
    ``(n_entrances, n_goals)``.

    Per scenario: the entrance count, the start, and for a share ``tilt_share * d`` of the
    scenarios a yaw and a pitch (times ``d``) shared by its walls, which are parallel. Per
    entrance: impassable with probability ``impassable_share * d``, a shape family by the weights,
    its proportions, a roll, the wall's centre and thickness as in :func:`sample_into` (moved
    along x until the previous point, the start or the previous goal, is ``CLEAR_AHEAD`` beyond
    the vehicle's reach in front of the slab), then the opening scaled with the passability
    search (the ratio scales with the opening) so that an impassable one's clearance ratio is
    drawn from ``impassable_ratio``, a passable one's ratio flying level from
    ``clearance_ratio`` (its lower bound moved towards ``easy_ratio`` as ``d`` falls; its
    clearance ratio, with roll and pitch, is at least that); a shape larger than
    ``max_half_size`` becomes a slot. The goal as in
    :func:`sample_into`, moved along x until it is as far behind the slab.
    """
    d = r[R_DIFF]
    n = _start_scenario(u, r, ents, start)
    tilted = u[3] < ro[O_TILT] * d
    yaw = d * _uniform(ro, O_YAW, u[4]) if tilted else 0.0
    pitch = d * _uniform(ro, O_PITCH, u[5]) if tilted else 0.0
    frame = np.empty((3, 3))
    py = np.empty(MAX_VERTICES)
    pz = np.empty(MAX_VERTICES)
    witness = np.empty(N_WITNESS)
    lim_level = np.empty(4)
    prev = np.empty(3)
    prev[0], prev[1], prev[2] = start[0], start[1], start[2]
    reach = max_reach(p)
    for k in range(n):
        v = u[DRAWS_IRREGULAR_SCENARIO + DRAWS_IRREGULAR * k:
              DRAWS_IRREGULAR_SCENARIO + DRAWS_IRREGULAR * (k + 1)]
        e = ents[k]
        impassable = v[0] < r[R_IMP] * d
        family = 0
        while family < len(SHAPES) - 1 and v[1] >= ro[O_SHAPES + family]:
            family += 1
        roll = _uniform(ro, O_ROLL, v[7])
        wall_frame(yaw, pitch, roll, frame)
        t = _uniform(r, R_THICK, v[11])
        e[E_TYPE] = POLYGON
        e[E_GENERAL] = 1.0
        e[E_X] = prev[0] + _uniform(r, R_EDIST, v[8])
        e[E_Y] = start[1] + d * _uniform(r, R_ELAT, v[9])
        e[E_Z] = _uniform(r, R_EH, v[10])
        e[E_T] = t
        e[E_YAW], e[E_PITCH], e[E_ROLL] = yaw, pitch, roll
        for c in range(3):
            for j in range(3):
                e[E_FRAME + 3 * c + j] = frame[j, c]
        need = 0.5 * t + reach + CLEAR_AHEAD
        dep = _depth(prev, e)
        if dep > -need:
            e[E_X] += (dep + need) / frame[0, 0]
        if impassable:
            target = _uniform(ro, O_IMP, v[6])
        else:
            lo, hi = ro[O_RATIO], ro[O_RATIO + 1]
            lo = ro[O_EASY] + (lo - ro[O_EASY]) * d
            target = lo + (max(hi, lo) - lo) * v[6]
        for attempt in range(2):
            kind = family if attempt == 0 else SLOT
            nv = unit_shape(kind, v[2:2 + _SHAPE_DRAWS], v[15], v[16:16 + _STAR_DRAWS],
                            ro[O_NV:O_NV + 2], py, pz)
            _place_polygon(e, py, pz, nv, 1.0)
            lam = search_row(e, p, lim, witness)
            # a passable opening leaves the target's room to the vehicle flying level (holding
            # a roll or pitch through a wall is hard to fly); an impassable one fits no
            # configuration at all
            ref = lam
            if not impassable:
                lim_level[0], lim_level[1] = 0.0, 0.0
                lim_level[2], lim_level[3] = lim[2], lim[3]
                ref = search_row(e, p, lim_level, witness)
            scale = target / ref if ref > 0.0 else 1.0
            if max(e[E_A], e[E_B]) * scale <= ro[O_MAXH]:
                break
        _place_polygon(e, py, pz, nv, scale)
        e[E_RATIO] = lam * scale
        e[E_PASSABLE] = 1.0 if e[E_RATIO] > 1.0 else 0.0
        # the opening's lowest point at least GROUND_CLEAR above the ground (the search knows
        # no ground), then the previous point in front of the slab again
        low = np.inf
        for i in range(nv):
            low = min(low, e[E_VY + i] * frame[2, 1] + e[E_VZ + i] * frame[2, 2])
        lift = GROUND_CLEAR + 0.5 * t - (e[E_Z] + low)
        if lift > 0.0:
            e[E_Z] += lift
            dep = _depth(prev, e)
            if dep > -need:
                e[E_X] += (dep + need) / frame[0, 0]
        goals[k, 0] = e[E_X] + 0.5 * t + _uniform(r, R_GDIST, v[12])
        goals[k, 1] = e[E_Y] + d * _uniform(r, R_GLAT, v[13])
        goals[k, 2] = max(0.5, e[E_Z] + d * _uniform(r, R_GVERT, v[14]))
        dep = _depth(goals[k], e)
        if dep < need:
            goals[k, 0] += (need - dep) / frame[0, 0]
        prev[0], prev[1], prev[2] = goals[k, 0], goals[k, 1], goals[k, 2]
    for k in range(n, goals.shape[0]):
        goals[k, 0] = goals[k, 1] = goals[k, 2] = 0.0
    return n, n


def scenario_from_arrays(start: np.ndarray, ents: np.ndarray, n_ent: int, goals: np.ndarray,
                         n_goal: int, name: str = "random") -> Scenario:
    """Rebuild a validated :class:`Scenario` from packed arrays (``start``: p, v, 4 arms)."""
    entrances = []
    for e in ents[:n_ent]:
        c = [float(e[E_X]), float(e[E_Y]), float(e[E_Z])]
        if e[E_TYPE] == CYLINDER:
            d = {"type": "cylinder", "center": c, "radius": float(e[E_A]),
                 "thickness": float(e[E_T])}
        elif e[E_TYPE] == RECTANGLE:
            d = {"type": "rectangle", "center": c, "width": 2 * float(e[E_A]),
                 "height": 2 * float(e[E_B]), "thickness": float(e[E_T])}
        else:
            nv = int(e[E_NV])
            d = {"type": "polygon", "center": c, "thickness": float(e[E_T]),
                 "vertices": np.stack([e[E_VY:E_VY + nv], e[E_VZ:E_VZ + nv]], axis=1).tolist()}
        if e[E_GENERAL] != 0.0 and (e[E_YAW] != 0.0 or e[E_PITCH] != 0.0 or e[E_ROLL] != 0.0):
            d["orientation"] = {"yaw": float(e[E_YAW]), "pitch": float(e[E_PITCH]),
                                "roll": float(e[E_ROLL])}
        entrances.append(d)
    st = {"position": start[0:3].tolist(), "velocity": start[3:6].tolist(),
          "arms": start[6:10].tolist()}
    return Scenario.from_dict({"start": st, "goals": goals[:n_goal].tolist(),
                               "entrances": entrances}, name=name)


def sample_scenario(rng: np.random.Generator, rand: Randomization, vehicle: VehicleParams,
                    openings: Openings | None = None, limits: Limits | None = None) -> Scenario:
    """Draw a random :class:`Scenario` from ``rand``'s ranges (see :func:`sample_into`), or, with
    ``openings.enabled``, irregular and tilted openings (:func:`sample_irregular_into`, which
    needs ``limits``)."""
    n_max = rand.n_entrances[1]
    ents = np.zeros((n_max, N_ECOLS))
    goals = np.zeros((n_max, 3))
    start = np.zeros(3)
    u = rng.random(draws_per_scenario(rand, openings))
    r = randomization_vector(rand, vehicle)
    if openings is not None and openings.enabled:
        if limits is None:
            raise ValueError("limits: irregular openings are labelled by the passability search, "
                             "which needs the actuator limits")
        n, ng = sample_irregular_into(u, r, openings_vector(openings), vehicle_param_vector(vehicle),
                                      np.asarray(limit_vector(limits)), ents, goals, start)
    else:
        n, ng = sample_into(u, r, ents, goals, start)
    st = np.concatenate([start, np.zeros(3), np.full(4, math.pi / 4)])
    return scenario_from_arrays(st, ents, n, goals, ng)


def pack_entrances(sc: Scenario, vehicle: VehicleParams, out: np.ndarray,
                   limits: Limits | None = None) -> int:
    """Write ``sc``'s entrances into rows of ``out`` (E_max x N_ECOLS); returns how many. A tilted
    or polygon opening is labelled by the passability search, which needs ``limits``."""
    if len(sc.entrances) > out.shape[0]:
        raise ValueError(f"entrances: scenario has {len(sc.entrances)} entrances, the env holds at "
                         f"most {out.shape[0]} (raise max_entrances)")
    out[:] = 0.0
    for i, e in enumerate(sc.entrances):
        _pack_geometry(e, out[i])
        if e.general:
            out[i, E_RATIO] = e.clearance_ratio(vehicle, limits)
            out[i, E_PASSABLE] = 1.0 if out[i, E_RATIO] > 1.0 else 0.0
        else:
            out[i, E_PASSABLE] = 1.0 if e.passable(vehicle) else 0.0
    return len(sc.entrances)


def pack_goals(sc: Scenario, out: np.ndarray) -> int:
    """Write ``sc``'s goals into rows of ``out`` (G_max x 3); returns how many."""
    if len(sc.goals) > out.shape[0]:
        raise ValueError(f"goals: scenario has {len(sc.goals)} goals, the env holds at most "
                         f"{out.shape[0]} (raise max_goals)")
    out[:] = 0.0
    out[: len(sc.goals)] = sc.goals
    return len(sc.goals)
