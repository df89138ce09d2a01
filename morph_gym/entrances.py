"""Entrances and scenarios: plain, validated data, the same in Python, YAML and JSON.

An *entrance* is an opening in a wall normal to world x: the wall occupies
``x in [xc - thickness/2, xc + thickness/2]`` and is infinite in y and z; the opening is a circular
hole (``cylinder``, radius) or a rectangle (``rectangle``, width along y, height along z) centred at
``center``. A *scenario* is a start state, the goals, and the entrances, passed in order of x::

    start: [0.0, 0.5, 1.0]     # or {position: [...], velocity: [...], arms: [4 angles]}
    goals: [[3.0, 0.0, 1.0], [5.0, 0.5, 1.5]]
    entrances:
      - {type: cylinder,  center: [2.0, 0.0, 1.0], radius: 0.15, thickness: 0.1}
      - {type: rectangle, center: [4.0, 0.0, 1.0], width: 0.3, height: 0.5, thickness: 0.1}

Goal ``i`` is the waypoint behind entrance ``i`` and is retired once that entrance is passed; goals
after the last entrance are visited in order; the last goal is the final one.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence

import numpy as np
from numba import njit

from morph_gym.config import load_file
from morph_gym.params import MIN_WALL_THICKNESS, Randomization, VehicleParams, finite_number

__all__ = ["Entrance", "Start", "Scenario", "PAPER_SCENARIOS", "paper_scenario", "resolve_scenario",
           "sample_scenario", "sample_into", "scenario_from_arrays", "randomization_vector",
           "draws_per_scenario", "opening_passable", "opening_ratio", "opening_ratio_kernel",
           "start_speed", "pack_entrances", "pack_goals", "ENTRANCE_TYPES",
           "E_TYPE", "E_X", "E_Y", "E_Z", "E_A", "E_B", "E_T", "E_PASSABLE", "N_ECOLS",
           "CYLINDER", "RECTANGLE"]

ENTRANCE_TYPES = ("cylinder", "rectangle")
CYLINDER, RECTANGLE = 0, 1
# Columns of the packed entrance array read by the compiled kernels: type, centre, half sizes of the
# opening along y and z (the radius twice for a cylinder), wall thickness, passable flag.
E_TYPE, E_X, E_Y, E_Z, E_A, E_B, E_T, E_PASSABLE = range(8)
N_ECOLS = 8
_ARM_LIMITS = (0.0, math.pi / 2)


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


@dataclass(frozen=True)
class Entrance:
    """One opening in a wall normal to x."""

    type: Literal["cylinder", "rectangle"]
    center: tuple[float, float, float]
    thickness: float
    radius: float | None = None
    width: float | None = None
    height: float | None = None

    @property
    def opening_width(self) -> float:
        """Span of the opening along y (m)."""
        return 2.0 * self.radius if self.type == "cylinder" else self.width

    @property
    def opening_height(self) -> float:
        """Span of the opening along z (m)."""
        return 2.0 * self.radius if self.type == "cylinder" else self.height

    @property
    def x_front(self) -> float:
        return self.center[0] - 0.5 * self.thickness

    @property
    def x_back(self) -> float:
        return self.center[0] + 0.5 * self.thickness

    def clearance_ratio(self, vehicle: VehicleParams) -> float:
        """The opening's size over what the vehicle's narrowest cross-section needs
        (:func:`opening_ratio`): > 1 exactly when :meth:`passable`."""
        return opening_ratio(CYLINDER if self.type == "cylinder" else RECTANGLE,
                             0.5 * self.opening_width, 0.5 * self.opening_height,
                             0.5 * vehicle.body_width, 0.5 * vehicle.body_height,
                             vehicle.prop_radius)

    def passable(self, vehicle: VehicleParams) -> bool:
        """Whether the vehicle's narrowest cross-section (H configuration, level) fits the opening.

        For a rectangle: the H span (body width plus propellers) and the body height must fit. For a
        circle the body's cross-section corners must fit too, so the threshold is the half diagonal
        of the 0.25 x 0.15 m section (0.146 m), stricter than the paper's 0.125 m radius.
        """
        return opening_passable(CYLINDER if self.type == "cylinder" else RECTANGLE,
                                0.5 * self.opening_width, 0.5 * self.opening_height,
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
        if kind == "cylinder":
            _keys(where, d, {"type", "center", "radius"}, {"thickness"})
        else:
            _keys(where, d, {"type", "center", "width", "height"}, {"thickness"})
        center = _vec(f"{where}.center", d["center"])
        thickness = finite_number(f"{where}.thickness", d.get("thickness", 0.1))
        if thickness < MIN_WALL_THICKNESS:
            raise ValueError(f"{where}.thickness: must be at least {MIN_WALL_THICKNESS} m (the "
                             f"collision check's thinnest wall), got {thickness}")
        sizes = {}
        for k in ("radius", "width", "height"):
            if k in d:
                sizes[k] = finite_number(f"{where}.{k}", d[k])
                if sizes[k] <= 0:
                    raise ValueError(f"{where}.{k}: must be positive, got {sizes[k]}")
        return cls(type=kind, center=center, thickness=thickness, **sizes)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"type": self.type, "center": list(self.center)}
        if self.type == "cylinder":
            d["radius"] = self.radius
        else:
            d["width"], d["height"] = self.width, self.height
        d["thickness"] = self.thickness
        return d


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
        """Raise ``ValueError`` naming the field if the scenario is not physically consistent."""
        for i in range(1, len(self.entrances)):
            a, b = self.entrances[i - 1], self.entrances[i]
            if b.x_front <= a.x_back:
                raise ValueError(f"entrances[{i}].center: wall overlaps or precedes the wall of "
                                 f"entrances[{i - 1}] (walls must be disjoint and in order of x)")
        for i, g in enumerate(self.goals):
            for j, e in enumerate(self.entrances):
                if e.x_front <= g[0] <= e.x_back:
                    raise ValueError(f"goals[{i}]: inside the wall of entrances[{j}]")
        if self.entrances and self.start.position[0] >= self.entrances[0].x_front:
            raise ValueError("start.position: must be in front of the first wall (smaller x)")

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

    def passable(self, vehicle: VehicleParams) -> bool:
        """Whether every entrance is passable (the final goal can be reached)."""
        return all(e.passable(vehicle) for e in self.entrances)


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


def draws_per_scenario(rand: Randomization) -> int:
    """How many uniforms one random scenario consumes (a fixed count, whatever is drawn; the
    start speed's draw comes last and only when it is on, so other scenarios keep their draws)."""
    return 3 + DRAWS_PER_ENTRANCE * rand.n_entrances[1] + (1 if rand.start_speed[1] > 0 else 0)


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
def sample_into(u, r, ents, goals, start):
    """Write a random scenario drawn from uniforms ``u`` into ``ents``/``goals``/``start``.

    ``r`` is a :func:`randomization_vector`; returns ``(n_entrances, n_goals)``. Difficulty ``d``:
    the passable openings' lower size bound moves from "X fits" (d = 0) to the configured one
    (d = 1), the impassable share and the lateral/vertical offsets scale with ``d``.
    """
    d = r[R_DIFF]
    span = r[R_NHI] - r[R_NLO] + 1.0
    n = int(r[R_NLO] + min(math.floor(u[0] * span), span - 1.0))
    start[0] = 0.0
    start[1] = _uniform(r, R_SLAT, u[1])
    start[2] = _uniform(r, R_SH, u[2])
    for row in range(ents.shape[0]):
        for c in range(ents.shape[1]):
            ents[row, c] = 0.0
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


def scenario_from_arrays(start: np.ndarray, ents: np.ndarray, n_ent: int, goals: np.ndarray,
                         n_goal: int, name: str = "random") -> Scenario:
    """Rebuild a validated :class:`Scenario` from packed arrays (``start``: p, v, 4 arms)."""
    entrances = []
    for e in ents[:n_ent]:
        c = [float(e[E_X]), float(e[E_Y]), float(e[E_Z])]
        if e[E_TYPE] == CYLINDER:
            entrances.append({"type": "cylinder", "center": c, "radius": float(e[E_A]),
                              "thickness": float(e[E_T])})
        else:
            entrances.append({"type": "rectangle", "center": c, "width": 2 * float(e[E_A]),
                              "height": 2 * float(e[E_B]), "thickness": float(e[E_T])})
    st = {"position": start[0:3].tolist(), "velocity": start[3:6].tolist(),
          "arms": start[6:10].tolist()}
    return Scenario.from_dict({"start": st, "goals": goals[:n_goal].tolist(),
                               "entrances": entrances}, name=name)


def sample_scenario(rng: np.random.Generator, rand: Randomization, vehicle: VehicleParams
                    ) -> Scenario:
    """Draw a random :class:`Scenario` from ``rand``'s ranges (see :func:`sample_into`)."""
    n_max = rand.n_entrances[1]
    ents = np.zeros((n_max, N_ECOLS))
    goals = np.zeros((n_max, 3))
    start = np.zeros(3)
    u = rng.random(draws_per_scenario(rand))
    n, ng = sample_into(u, randomization_vector(rand, vehicle), ents, goals, start)
    st = np.concatenate([start, np.zeros(3), np.full(4, math.pi / 4)])
    return scenario_from_arrays(st, ents, n, goals, ng)


def pack_entrances(sc: Scenario, vehicle: VehicleParams, out: np.ndarray) -> int:
    """Write ``sc``'s entrances into rows of ``out`` (E_max x 8); returns how many."""
    if len(sc.entrances) > out.shape[0]:
        raise ValueError(f"entrances: scenario has {len(sc.entrances)} entrances, the env holds at "
                         f"most {out.shape[0]} (raise max_entrances)")
    out[:] = 0.0
    for i, e in enumerate(sc.entrances):
        out[i, E_TYPE] = CYLINDER if e.type == "cylinder" else RECTANGLE
        out[i, E_X:E_Z + 1] = e.center
        out[i, E_A] = 0.5 * e.opening_width
        out[i, E_B] = 0.5 * e.opening_height
        out[i, E_T] = e.thickness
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
