"""Configuration dataclasses: the one source of truth for every constant.

The numbers live in YAML (``configs/env/default.yaml``, shipped inside the package as
``morph_gym.configs``); these dataclasses give them names, types and validation. The simulator, the
environment and the NMPC expert all read the same :class:`EnvConfig` object.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from morph_gym.config import deep_merge, load_layered, packaged_config, resolve_config_file

__all__ = [
    "VehicleParams",
    "Limits",
    "SimParams",
    "RewardWeights",
    "Randomization",
    "Noise",
    "RIGID_BODY_SPREADS",
    "Openings",
    "ObservationParams",
    "DepthNoise",
    "DepthCamera",
    "TofNoise",
    "TofSensor",
    "Sensors",
    "OBSERVATION_MODES",
    "SHAPES",
    "EnvConfig",
    "load_config",
    "RigidBodyParams",
    "load_rigid_body",
    "Dynamics",
    "DYNAMICS_MODELS",
    "rigid_body_config_path",
    "default_config_path",
    "env_config_path",
    "finite_number",
    "MIN_WALL_THICKNESS",
    "GOAL_SEQUENCING",
]

# Thinnest wall the collision check accepts (m): more than twice sim.collision_tolerance, so no wall
# fits between two checked poses (docs/model.md, section 7).
MIN_WALL_THICKNESS = 5e-4
# Rules for moving from one goal to the next (sim.goal_sequencing; docs/model.md, section 8):
# "entrance": goal k is the target once k entrances are passed; "goal": goal k stays the target
# until the vehicle is within sim.goal_tolerance of it (the paper's sequential goals).
GOAL_SEQUENCING = ("entrance", "goal")
# The fastest random start (m/s along +x): the task is an approach to a wall a few metres ahead,
# flown at a few m/s; 10 m/s crosses the entrance distance in well under a second, beyond that a
# start cannot be controlled before the wall (and the observation clips speeds at 30 m/s).
MAX_START_SPEED = 10.0
# The largest observation noise (standard deviation, observation units: m, m/s, rad): 1 already
# buries the opening's size (tenths of a metre) and the attitude; far beyond it every entry would
# sit at its clipping bound.
MAX_OBSERVATION_STD = 1.0


def finite_number(name: str, value: Any) -> float:
    """``value`` as a finite float; ``ValueError`` naming ``name`` otherwise (booleans too)."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return v


def _vector(name: str, value: Any, n: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != n:
        raise ValueError(f"{name}: expected a list of {n} numbers, got {value!r}")
    return tuple(finite_number(f"{name}[{i}]", v) for i, v in enumerate(value))


def _range(name: str, value: Any, low: float = -math.inf) -> tuple[float, float]:
    lo, hi = _vector(name, value, 2)
    if lo > hi:
        raise ValueError(f"{name}: lower bound {lo} exceeds upper bound {hi}")
    if lo < low:
        raise ValueError(f"{name}: lower bound {lo} is below {low}")
    return lo, hi


class _Section:
    """Shared strict loading: every field required, unknown keys rejected, values validated."""

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "") -> "_Section":
        prefix = f"{where}." if where else ""
        if not isinstance(data, Mapping):
            raise ValueError(f"{where or cls.__name__}: expected a mapping, got {type(data).__name__}")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"{prefix}{unknown[0]}: unknown key (expected one of {sorted(names)})")
        missing = sorted(names - set(data))
        if missing:
            raise ValueError(f"{prefix}{missing[0]}: missing key")
        return cls(**{k: data[k] for k in names})._validated(prefix)

    def _validated(self, prefix: str):  # pragma: no cover - overridden
        return self

    def to_dict(self) -> dict[str, Any]:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple)
                         else v.to_dict() if isinstance(v, _Section) else v)
                for f in fields(self)}


def _positive(prefix: str, obj: Any, *names: str, allow_zero: bool = False) -> None:
    for n in names:
        v = finite_number(prefix + n, getattr(obj, n))
        if v < 0 or (v == 0 and not allow_zero):
            raise ValueError(f"{prefix}{n}: must be {'>= 0' if allow_zero else '> 0'}, got {v}")
        object.__setattr__(obj, n, v)


def _flag(prefix: str, obj: Any, *names: str) -> None:
    for n in names:
        if not isinstance(getattr(obj, n), (bool, np.bool_)):
            raise ValueError(f"{prefix}{n}: expected true or false, got {getattr(obj, n)!r}")
        object.__setattr__(obj, n, bool(getattr(obj, n)))


@dataclass(frozen=True)
class VehicleParams(_Section):
    """Physical parameters of the morphing quadrotor (docs/model.md, sections 3-5)."""

    gravity: float
    drag: tuple[float, float, float]
    tau_roll: float
    tau_pitch: float
    gain_roll: float
    gain_pitch: float
    body_length: float
    body_width: float
    body_height: float
    arm_length: float
    prop_radius: float

    def _validated(self, prefix: str) -> "VehicleParams":
        _positive(prefix, self, "gravity", "tau_roll", "tau_pitch", "gain_roll", "gain_pitch",
                  "body_length", "body_width", "body_height", "arm_length")
        _positive(prefix, self, "prop_radius", allow_zero=True)
        drag = _vector(prefix + "drag", self.drag, 3)
        if min(drag) < 0:
            raise ValueError(f"{prefix}drag: must be >= 0, got {drag}")
        object.__setattr__(self, "drag", drag)
        return self

    @property
    def half_width(self) -> float:
        """``w`` of the paper: half the body along the drawing's x (world y)."""
        return 0.5 * self.body_width

    @property
    def half_length(self) -> float:
        """``l`` of the paper: half the body along the drawing's y (world x, the front)."""
        return 0.5 * self.body_length

    @property
    def min_width(self) -> float:
        """Narrowest lateral span (H configuration), including the propeller radius."""
        return self.body_width + 2.0 * self.prop_radius

    @property
    def x_width(self) -> float:
        """Lateral span of the nominal X configuration (0.674 m for the paper's vehicle)."""
        return self.body_width + 2.0 * self.arm_length * math.cos(math.pi / 4) + 2.0 * self.prop_radius

    @property
    def reach(self) -> float:
        """Radius of a sphere about the centre that contains the vehicle in every configuration."""
        hw, hl, hh = self.half_width, self.half_length, 0.5 * self.body_height
        arm = math.hypot(hw + self.arm_length, hl + self.arm_length) + self.prop_radius
        return max(arm, math.sqrt(hw * hw + hl * hl + hh * hh))

    @property
    def front_extent(self) -> float:
        """Largest distance, along the direction of travel, of any vehicle point from the centre."""
        return self.half_length + self.arm_length + self.prop_radius


@dataclass(frozen=True)
class Limits(_Section):
    """Actuator limits applied by the environment (docs/model.md, section 3)."""

    thrust: tuple[float, float]
    roll_max: float
    pitch_max: float
    roll_step: float
    pitch_step: float
    arm_range: tuple[float, float]
    servo_rate: float

    def _validated(self, prefix: str) -> "Limits":
        object.__setattr__(self, "thrust", _range(prefix + "thrust", self.thrust, low=0.0))
        _positive(prefix, self, "roll_max", "pitch_max", "roll_step", "pitch_step", "servo_rate")
        lo, hi = _range(prefix + "arm_range", self.arm_range, low=0.0)
        if hi > math.pi / 2 + 1e-12:
            raise ValueError(f"{prefix}arm_range: upper bound {hi} exceeds pi/2")
        if not lo <= math.pi / 4 <= hi:
            raise ValueError(f"{prefix}arm_range: must contain pi/4 (the X configuration)")
        object.__setattr__(self, "arm_range", (lo, hi))
        return self


@dataclass(frozen=True)
class SimParams(_Section):
    """Simulation settings: control period, termination and the collision check's tolerance."""

    dt: float
    episode_seconds: float
    goal_tolerance: float
    flight_box_low: tuple[float, float, float]
    flight_box_high: tuple[float, float, float]
    stop_speed: float
    hold_distance: float
    hold_range: float
    collision_tolerance: float
    terminate_on_collision: bool
    goal_sequencing: str

    def _validated(self, prefix: str) -> "SimParams":
        if self.goal_sequencing not in GOAL_SEQUENCING:
            raise ValueError(f"{prefix}goal_sequencing: expected one of {list(GOAL_SEQUENCING)}, "
                             f"got {self.goal_sequencing!r}")
        _flag(prefix, self, "terminate_on_collision")
        _positive(prefix, self, "dt", "episode_seconds", "goal_tolerance", "stop_speed",
                  "hold_distance", "hold_range", "collision_tolerance")
        if self.collision_tolerance > 0.5 * MIN_WALL_THICKNESS:
            raise ValueError(f"{prefix}collision_tolerance: must be at most "
                             f"{0.5 * MIN_WALL_THICKNESS} m (half the thinnest wall allowed), got "
                             f"{self.collision_tolerance}")
        lo = _vector(prefix + "flight_box_low", self.flight_box_low, 3)
        hi = _vector(prefix + "flight_box_high", self.flight_box_high, 3)
        if any(a >= b for a, b in zip(lo, hi)):
            raise ValueError(f"{prefix}flight_box_low: must be below flight_box_high on every axis")
        object.__setattr__(self, "flight_box_low", lo)
        object.__setattr__(self, "flight_box_high", hi)
        return self

    @property
    def max_episode_steps(self) -> int:
        """The time limit in steps: ``episode_seconds / dt``, the one source for every env."""
        return max(1, int(round(self.episode_seconds / self.dt)))


@dataclass(frozen=True)
class RewardWeights(_Section):
    """Weights of the dense reward (documented in :mod:`morph_gym.env`)."""

    progress: float
    pass_bonus: float
    goal_bonus: float
    collision: float
    morph: float
    effort: float
    smooth: float
    hold: float

    def _validated(self, prefix: str) -> "RewardWeights":
        for f in fields(self):
            object.__setattr__(self, f.name, finite_number(prefix + f.name, getattr(self, f.name)))
        return self


@dataclass(frozen=True)
class Randomization(_Section):
    """Ranges from which ``MorphEntrance-v0`` draws a scenario at each reset."""

    difficulty: float
    n_entrances: tuple[int, int]
    cylinder_share: float
    impassable_share: float
    radius: tuple[float, float]
    impassable_radius: tuple[float, float]
    rect_width: tuple[float, float]
    impassable_rect_width: tuple[float, float]
    rect_height: tuple[float, float]
    thickness: tuple[float, float]
    start_lateral: tuple[float, float]
    start_height: tuple[float, float]
    entrance_distance: tuple[float, float]
    entrance_lateral: tuple[float, float]
    entrance_height: tuple[float, float]
    goal_distance: tuple[float, float]
    goal_lateral: tuple[float, float]
    goal_vertical: tuple[float, float]
    clearance_ratio: tuple[float, float]
    start_speed: tuple[float, float]

    def _validated(self, prefix: str) -> "Randomization":
        for n in ("difficulty", "cylinder_share", "impassable_share"):
            v = finite_number(prefix + n, getattr(self, n))
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{prefix}{n}: must be in [0, 1], got {v}")
            object.__setattr__(self, n, v)
        lo, hi = _range(prefix + "n_entrances", self.n_entrances, low=1)
        if lo != int(lo) or hi != int(hi):
            raise ValueError(f"{prefix}n_entrances: must be integers")
        object.__setattr__(self, "n_entrances", (int(lo), int(hi)))
        positive = ("radius", "impassable_radius", "rect_width", "impassable_rect_width",
                    "rect_height", "thickness", "entrance_distance", "goal_distance")
        for n in positive:
            r = _range(prefix + n, getattr(self, n))
            if r[0] <= 0:
                raise ValueError(f"{prefix}{n}: must be positive, got {r}")
            object.__setattr__(self, n, r)
        if self.thickness[0] < MIN_WALL_THICKNESS:
            raise ValueError(f"{prefix}thickness: walls must be at least {MIN_WALL_THICKNESS} m "
                             f"thick, got {self.thickness}")
        for n in ("start_lateral", "start_height", "entrance_lateral", "entrance_height",
                  "goal_lateral", "goal_vertical"):
            object.__setattr__(self, n, _range(prefix + n, getattr(self, n)))
        ratio = _range(prefix + "clearance_ratio", self.clearance_ratio, low=0.0)
        if ratio != (0.0, 0.0) and ratio[0] <= 1.0:
            raise ValueError(f"{prefix}clearance_ratio: passable openings need a ratio > 1, got "
                             f"{list(ratio)} ([0, 0] draws sizes from radius/rect_width instead)")
        object.__setattr__(self, "clearance_ratio", ratio)
        speed = _range(prefix + "start_speed", self.start_speed, low=0.0)
        if speed[1] > MAX_START_SPEED:
            raise ValueError(f"{prefix}start_speed: upper bound {speed[1]} m/s exceeds "
                             f"{MAX_START_SPEED} m/s")
        object.__setattr__(self, "start_speed", speed)
        return self


@dataclass(frozen=True)
class Noise(_Section):
    """Optional observation noise and per-episode parameter randomisation (off by default).

    Both models read ``observation_std``, ``tau_spread`` and ``servo_rate_spread``. The
    rigid-body spreads (:data:`RIGID_BODY_SPREADS`: the three masses, the inertia, the motor
    constant, the latency) exist only in ``dynamics.model: rigid_body``; the paper model (no
    masses, rotors or latency) draws nothing for them, and a paper config's dict leaves them out
    (:meth:`EnvConfig.to_dict`). A config may omit them (0: off)."""

    observation_std: float
    tau_spread: float
    servo_rate_spread: float
    mass_spread: float = 0.0
    inertia_spread: float = 0.0
    motor_constant_spread: float = 0.0
    latency_spread: int = 0

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "") -> "Noise":
        if isinstance(data, Mapping):
            data = {**{k: 0 if k == "latency_spread" else 0.0 for k in RIGID_BODY_SPREADS},
                    **data}
        return super().from_dict(data, where)

    def _validated(self, prefix: str) -> "Noise":
        _positive(prefix, self, "observation_std", "tau_spread", "servo_rate_spread",
                  "mass_spread", "inertia_spread", "motor_constant_spread", allow_zero=True)
        if self.observation_std > MAX_OBSERVATION_STD:
            raise ValueError(f"{prefix}observation_std: {self.observation_std} exceeds "
                             f"{MAX_OBSERVATION_STD} (observation units)")
        for n in ("tau_spread", "servo_rate_spread", "mass_spread", "inertia_spread",
                  "motor_constant_spread"):
            if getattr(self, n) >= 1.0:
                raise ValueError(f"{prefix}{n}: must be < 1, got {getattr(self, n)}")
        v = self.latency_spread
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{prefix}latency_spread: expected an integer >= 0 (control steps), "
                             f"got {v!r}")
        object.__setattr__(self, "latency_spread", int(v))
        return self


# The noise entries only the rigid-body model reads: each episode draws its body, arm and motor
# masses (each in m * [1 - s, 1 + s]), an inertia scale, a motor constant scale (k_f and k_m) and
# a latency in latency_steps +- latency_spread control steps (at least 0).
RIGID_BODY_SPREADS = ("mass_spread", "inertia_spread", "motor_constant_spread", "latency_spread")


SHAPES = ("slot", "L", "T", "cross", "U", "polygon")


@dataclass(frozen=True)
class Openings(_Section):
    """Irregular and tilted openings (``MorphEntranceIrregular-v0``; off in the default task).

    With ``enabled`` the sampler draws, instead of cylinders and rectangles, the opening shapes
    ``SHAPES`` with the relative weights ``shapes``, in walls turned by a yaw and a pitch drawn
    per scenario (the walls of a scenario are parallel) for a share ``tilt_share`` of the
    scenarios, each opening rolled, and scales every opening to a clearance ratio drawn from
    ``clearance_ratio`` (passable) or ``impassable_ratio`` (docs/model.md, section 6.3). With
    ``observe`` the observation also holds the next wall's frame and polygon
    (:data:`morph_gym.layout.OBS_WALL`).
    """

    enabled: bool
    observe: bool
    shapes: dict[str, float]
    tilt_share: float
    yaw: tuple[float, float]
    pitch: tuple[float, float]
    roll: tuple[float, float]
    clearance_ratio: tuple[float, float]
    impassable_ratio: tuple[float, float]
    easy_ratio: float
    polygon_vertices: tuple[int, int]
    max_half_size: float

    def _validated(self, prefix: str) -> "Openings":
        _flag(prefix, self, "enabled", "observe")
        if not isinstance(self.shapes, Mapping):
            raise ValueError(f"{prefix}shapes: expected a mapping of {list(SHAPES)} to weights")
        unknown = sorted(set(self.shapes) - set(SHAPES))
        if unknown:
            raise ValueError(f"{prefix}shapes.{unknown[0]}: unknown shape (expected {list(SHAPES)})")
        weights = {k: finite_number(f"{prefix}shapes.{k}", self.shapes.get(k, 0.0)) for k in SHAPES}
        if min(weights.values()) < 0 or sum(weights.values()) <= 0:
            raise ValueError(f"{prefix}shapes: weights must be >= 0 and not all 0, got {weights}")
        object.__setattr__(self, "shapes", weights)
        v = finite_number(prefix + "tilt_share", self.tilt_share)
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{prefix}tilt_share: must be in [0, 1], got {v}")
        object.__setattr__(self, "tilt_share", v)
        for n in ("yaw", "pitch"):
            r = _range(prefix + n, getattr(self, n))
            if max(abs(r[0]), abs(r[1])) > math.pi / 3 + 1e-12:
                raise ValueError(f"{prefix}{n}: walls turn by at most 60 degrees "
                                 f"({math.pi / 3:.4f} rad), got {list(r)}")
            object.__setattr__(self, n, r)
        object.__setattr__(self, "roll", _range(prefix + "roll", self.roll))
        ratio = _range(prefix + "clearance_ratio", self.clearance_ratio)
        if ratio[0] <= 1.0:
            raise ValueError(f"{prefix}clearance_ratio: passable openings need a ratio > 1, got "
                             f"{list(ratio)}")
        object.__setattr__(self, "clearance_ratio", ratio)
        imp = _range(prefix + "impassable_ratio", self.impassable_ratio)
        if imp[0] <= 0.0 or imp[1] >= 1.0:
            raise ValueError(f"{prefix}impassable_ratio: must lie in (0, 1), got {list(imp)}")
        object.__setattr__(self, "impassable_ratio", imp)
        easy = finite_number(prefix + "easy_ratio", self.easy_ratio)
        if easy < ratio[0]:
            raise ValueError(f"{prefix}easy_ratio: must be at least clearance_ratio[0] "
                             f"({ratio[0]}), got {easy}")
        object.__setattr__(self, "easy_ratio", easy)
        lo, hi = _range(prefix + "polygon_vertices", self.polygon_vertices)
        if lo != int(lo) or hi != int(hi) or lo < 3 or hi > 16:
            raise ValueError(f"{prefix}polygon_vertices: integers in [3, 16], got {[lo, hi]}")
        object.__setattr__(self, "polygon_vertices", (int(lo), int(hi)))
        _positive(prefix, self, "max_half_size")
        return self


# observation.mode: "privileged" is the flat vector with the opening's exact geometry (27 entries,
# 67 with openings.observe); "depth" and "tof" replace the geometry by an onboard sensor's frame
# (morph_gym.sensors) beside the proprioceptive state (layout.OBS_STATE).
OBSERVATION_MODES = ("privileged", "depth", "tof")


def _count(prefix: str, obj: Any, name: str, low: int) -> None:
    v = getattr(obj, name)
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < low:
        raise ValueError(f"{prefix}{name}: expected an integer >= {low}, got {v!r}")
    object.__setattr__(obj, name, int(v))


def _probability(prefix: str, obj: Any, *names: str) -> None:
    for n in names:
        v = finite_number(prefix + n, getattr(obj, n))
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{prefix}{n}: must be in [0, 1], got {v}")
        object.__setattr__(obj, n, v)


@dataclass(frozen=True)
class ObservationParams(_Section):
    """What the agent observes: ``mode`` (:data:`OBSERVATION_MODES`) and, with a sensor mode,
    whether the privileged vector is added under the key ``"privileged"`` (for teachers and
    critics; without it no key holds the opening's geometry)."""

    mode: str
    privileged: bool

    def _validated(self, prefix: str) -> "ObservationParams":
        if self.mode not in OBSERVATION_MODES:
            raise ValueError(f"{prefix}mode: expected one of {list(OBSERVATION_MODES)}, got "
                             f"{self.mode!r}")
        _flag(prefix, self, "privileged")
        return self


def _sensor_common(prefix: str, obj: Any, fov_name: str) -> None:
    """The fields every ray-cast sensor has: field of view, mount, ranges, rate, latency."""
    fov = finite_number(prefix + fov_name, getattr(obj, fov_name))
    if not 0.0 < fov < 180.0:
        raise ValueError(f"{prefix}{fov_name}: must lie in (0, 180) degrees, got {fov}")
    object.__setattr__(obj, fov_name, fov)
    object.__setattr__(obj, "position", _vector(prefix + "position", obj.position, 3))
    _positive(prefix, obj, "min_range", allow_zero=True)
    _positive(prefix, obj, "max_range", "rate_hz")
    if obj.min_range >= obj.max_range:
        raise ValueError(f"{prefix}min_range: {obj.min_range} must be below max_range "
                         f"{obj.max_range}")
    _count(prefix, obj, "latency_steps", 0)


@dataclass(frozen=True)
class DepthNoise(_Section):
    """Noise of a stereo depth camera (``sensors.depth.noise``; docs/sensors.md has the sources
    of the defaults): depth error ``std_coeff * z^2``, invalid pixels at depth discontinuities
    (a relative jump above ``edge_threshold`` to a 4-neighbour, invalid with probability
    ``edge_dropout``), random ``dropout``, quantisation to ``quantization`` metres (0: none)."""

    enabled: bool
    std_coeff: float
    edge_threshold: float
    edge_dropout: float
    dropout: float
    quantization: float

    def _validated(self, prefix: str) -> "DepthNoise":
        _flag(prefix, self, "enabled")
        _positive(prefix, self, "std_coeff", "edge_threshold", "quantization", allow_zero=True)
        _probability(prefix, self, "edge_dropout", "dropout")
        return self


@dataclass(frozen=True)
class DepthCamera(_Section):
    """A pinhole depth camera fixed to the body (``sensors.depth``; morph_gym.sensors.depth)."""

    width: int
    height: int
    hfov_deg: float
    position: tuple[float, float, float]
    min_range: float
    max_range: float
    rate_hz: float
    latency_steps: int
    noise: DepthNoise

    def _validated(self, prefix: str) -> "DepthCamera":
        _count(prefix, self, "width", 1)
        _count(prefix, self, "height", 1)
        _sensor_common(prefix, self, "hfov_deg")
        object.__setattr__(self, "noise", _sub(DepthNoise, self.noise, prefix + "noise"))
        return self


@dataclass(frozen=True)
class TofNoise(_Section):
    """Noise of a multi-zone time-of-flight sensor (``sensors.tof.noise``): range error
    ``range_std * range``, random ``dropout`` of a zone, quantisation to ``quantization`` m."""

    enabled: bool
    range_std: float
    dropout: float
    quantization: float

    def _validated(self, prefix: str) -> "TofNoise":
        _flag(prefix, self, "enabled")
        _positive(prefix, self, "range_std", "quantization", allow_zero=True)
        _probability(prefix, self, "dropout")
        return self


@dataclass(frozen=True)
class TofSensor(_Section):
    """A multi-zone time-of-flight sensor, ``zones x zones`` zones over a square field of view,
    each the nearest return of ``rays_per_zone^2`` rays (``sensors.tof``; morph_gym.sensors.tof)."""

    zones: int
    fov_deg: float
    rays_per_zone: int
    position: tuple[float, float, float]
    min_range: float
    max_range: float
    rate_hz: float
    latency_steps: int
    noise: TofNoise

    def _validated(self, prefix: str) -> "TofSensor":
        _count(prefix, self, "zones", 1)
        _count(prefix, self, "rays_per_zone", 1)
        _sensor_common(prefix, self, "fov_deg")
        object.__setattr__(self, "noise", _sub(TofNoise, self.noise, prefix + "noise"))
        return self


def _sub(cls: type[_Section], value: Any, where: str) -> _Section:
    return value if isinstance(value, cls) else cls.from_dict(value, where=where)


@dataclass(frozen=True)
class Sensors(_Section):
    """The onboard sensors the ``depth`` and ``tof`` observation modes read."""

    depth: DepthCamera
    tof: TofSensor

    def _validated(self, prefix: str) -> "Sensors":
        object.__setattr__(self, "depth", _sub(DepthCamera, self.depth, prefix + "depth"))
        object.__setattr__(self, "tof", _sub(TofSensor, self.tof, prefix + "tof"))
        return self


_SECTIONS: dict[str, type[_Section]] = {
    "vehicle": VehicleParams,
    "limits": Limits,
    "sim": SimParams,
    "reward": RewardWeights,
    "randomization": Randomization,
    "noise": Noise,
    "openings": Openings,
    "observation": ObservationParams,
    "sensors": Sensors,
}
# Sections a config may leave out, each with its default (``_OPTIONAL[k]()``).
_OPTIONAL: dict[str, Any] = {}


@dataclass(frozen=True)
class EnvConfig:
    """Everything the simulator, the env and the NMPC need, loaded from one YAML file."""

    vehicle: VehicleParams
    limits: Limits
    sim: SimParams
    reward: RewardWeights
    randomization: Randomization
    noise: Noise
    openings: Openings
    observation: ObservationParams
    sensors: Sensors
    dynamics: "Dynamics"
    source: str = field(default="", compare=False)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "") -> "EnvConfig":
        if not isinstance(data, Mapping):
            raise ValueError(f"config: expected a mapping, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_SECTIONS))
        if unknown:
            raise ValueError(f"{unknown[0]}: unknown config section (expected {sorted(_SECTIONS)})")
        missing = sorted(set(_SECTIONS) - set(data) - set(_OPTIONAL))
        if missing:
            raise ValueError(f"{missing[0]}: missing config section")
        sections = {k: t.from_dict(data[k], where=k) if k in data else _OPTIONAL[k]()
                    for k, t in _SECTIONS.items()}
        cfg = cls(**sections, source=source)
        cfg._check_ranges_in_flight_box()
        return cfg

    def _check_ranges_in_flight_box(self) -> None:
        """Random starts and entrances must lie in the flight box (above the ground)."""
        r, sim = self.randomization, self.sim
        z_lo, z_hi = sim.flight_box_low[2], sim.flight_box_high[2]
        for name in ("start_height", "entrance_height"):
            lo, hi = getattr(r, name)
            if lo <= max(z_lo, 0.0) or hi >= z_hi:
                raise ValueError(f"randomization.{name}: {[lo, hi]} must lie inside the flight "
                                 f"box's height range ({max(z_lo, 0.0)}, {z_hi})")
        y_lo, y_hi = sim.flight_box_low[1], sim.flight_box_high[1]
        lo, hi = r.start_lateral
        if lo <= y_lo or hi >= y_hi:
            raise ValueError(f"randomization.start_lateral: {[lo, hi]} must lie inside the "
                             f"flight box ({y_lo}, {y_hi})")

    def to_dict(self) -> dict[str, Any]:
        """Every section; an optional one (``dynamics``) only when it differs from its default,
        and the rigid-body noise entries (:data:`RIGID_BODY_SPREADS`) only with the rigid-body
        model, so a paper-model config's dict and fingerprint (``core.config_hash``) do not
        depend on parameters it never reads."""
        out = {k: getattr(self, k).to_dict() for k in _SECTIONS
               if k not in _OPTIONAL or getattr(self, k) != _OPTIONAL[k]()}
        if self.dynamics.model == "paper":
            for k in RIGID_BODY_SPREADS:
                del out["noise"][k]
        return out

    def replace(self, **overrides: Any) -> "EnvConfig":
        """A copy with nested overrides, e.g. ``cfg.replace(sim={"dt": 0.02})`` (strict deep
        merge: an unknown key raises naming its dotted path)."""
        full = {k: getattr(self, k).to_dict() for k in _SECTIONS}
        return EnvConfig.from_dict(deep_merge(full, overrides), source=self.source)


def env_config_path(name: str = "default") -> Path:
    """Path of a packaged env configuration (``configs/env/<name>.yaml``)."""
    return packaged_config("env", name)


def default_config_path() -> Path:
    """Path of the packaged default configuration (``configs/env/default.yaml``)."""
    return env_config_path("default")


def _resolve_env_file(name: str | Path, here: Path | None = None) -> Path:
    return resolve_config_file(name, "env", here)


def load_config(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
                ) -> EnvConfig:
    """Load an :class:`EnvConfig`: the packaged default, then ``path`` (a YAML file or a packaged
    name such as ``"paper"``, with its ``extends:`` chain) merged over it, then ``overrides``.

    Every merge is strict and deep: an unknown key raises ``ValueError`` naming its dotted path,
    so a user file may hold only what it changes and a typo cannot pass silently.
    """
    base_path = default_config_path()
    data = _with_dynamics(load_layered(base_path))
    source = str(base_path)
    if path is not None:
        p = _resolve_env_file(path)
        data = deep_merge(data, load_layered(p, resolve=_resolve_env_file))
        source = str(p)
    if overrides is not None:
        data = deep_merge(data, overrides)
    return EnvConfig.from_dict(data, source=source)


@dataclass(frozen=True)
class RigidBodyParams(_Section):
    """The rigid-body vehicle's parameters beyond the env config's geometry, gravity, drag and
    attitude lags (``configs/dynamics/rigid_body.yaml``; docs/model.md, the rigid-body section
    with a source per value). :mod:`morph_gym.dynamics.rigid_body` reads them."""

    body_mass: float                 # kg, the body box (frame, battery, electronics)
    arm_mass: float                  # kg, one arm as a thin rod from its servo axis to its tip
    motor_mass: float                # kg, one motor with its propeller, at the arm's tip
    arm_height: float                # m, the arms' plane above the body's centre
    k_thrust: float                  # N / (rad/s)^2, rotor thrust k_f w^2
    k_torque: float                  # N m / (rad/s)^2, rotor drag torque k_m w^2
    motor_tau: float                 # s, first-order rotor speed response
    rotor_speed: tuple[float, float]  # rad/s, the motors' speed range
    servo_gain: float                # 1/s, servo position loop: rate target gain * error
    servo_damping: float             # N m s, servo velocity loop torque per rad/s of rate error
    servo_delay_steps: int           # control steps between a servo target and the servo's loop
    rate_gains: tuple[float, float, float]   # 1/s, body-rate loop (roll, pitch, yaw)
    yaw_tau: float                   # s, the attitude loop holds yaw at 0 with this time constant
    substeps: int                    # physics and inner-loop steps per control step
    latency_steps: int               # control steps between an action and the onboard controller

    def _validated(self, prefix: str) -> "RigidBodyParams":
        _positive(prefix, self, "body_mass", "arm_mass", "motor_mass", "k_thrust", "k_torque",
                  "motor_tau", "servo_gain", "servo_damping", "yaw_tau")
        object.__setattr__(self, "arm_height", finite_number(prefix + "arm_height",
                                                             self.arm_height))
        object.__setattr__(self, "rotor_speed", _range(prefix + "rotor_speed", self.rotor_speed,
                                                       low=0.0))
        gains = _vector(prefix + "rate_gains", self.rate_gains, 3)
        if min(gains) <= 0:
            raise ValueError(f"{prefix}rate_gains: must be > 0, got {gains}")
        object.__setattr__(self, "rate_gains", gains)
        for name, low in (("servo_delay_steps", 0), ("substeps", 1), ("latency_steps", 0)):
            v = getattr(self, name)
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"{prefix}{name}: expected an integer >= {low}, got {v!r}")
            object.__setattr__(self, name, int(v))
        return self

    @property
    def mass(self) -> float:
        """Total mass (kg): the body and four arms with their motors."""
        return self.body_mass + 4.0 * (self.arm_mass + self.motor_mass)


def rigid_body_config_path() -> Path:
    """Path of the packaged rigid-body parameters (``configs/dynamics/rigid_body.yaml``)."""
    return packaged_config("dynamics", "rigid_body")


def load_rigid_body(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
                    ) -> RigidBodyParams:
    """Load :class:`RigidBodyParams`: the packaged file (or ``path``), then ``overrides``
    (strict: an unknown key raises naming it)."""
    data = load_layered(Path(path) if path is not None else rigid_body_config_path())
    if overrides is not None:
        data = deep_merge(data, overrides)
    return RigidBodyParams.from_dict(data, where="dynamics.rigid_body")


DYNAMICS_MODELS = ("paper", "rigid_body")


@dataclass(frozen=True)
class Dynamics(_Section):
    """Which vehicle model the simulator flies (``dynamics.model``): ``paper`` (the default, the
    NMPC's own model) or ``rigid_body`` (:mod:`morph_gym.dynamics.rigid_body`), whose parameters
    are the packaged ``configs/dynamics/rigid_body.yaml`` with ``dynamics.rigid_body``'s entries
    merged over it (strict). Their ranges are checked here; whether they can fly the task (hover
    in X and H, a latency shorter than the episode) when the simulator is built
    (:func:`morph_gym.dynamics.rigid_body.check_params`)."""

    model: str
    rigid_body: RigidBodyParams

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "dynamics") -> "Dynamics":
        if not isinstance(data, Mapping):
            raise ValueError(f"{where}: expected a mapping, got {type(data).__name__}")
        unknown = sorted(set(data) - {"model", "rigid_body"})
        if unknown:
            raise ValueError(f"{where}.{unknown[0]}: unknown key (expected one of "
                             "['model', 'rigid_body'])")
        model = data.get("model", "paper")
        if model not in DYNAMICS_MODELS:
            raise ValueError(f"{where}.model: {model!r} is not a dynamics model (expected one "
                             f"of {list(DYNAMICS_MODELS)})")
        rb = data.get("rigid_body", {})
        if not isinstance(rb, (Mapping, RigidBodyParams)):
            raise ValueError(f"{where}.rigid_body: expected a mapping, got {type(rb).__name__}")
        if isinstance(rb, Mapping):
            rb = load_rigid_body(overrides=rb)
        return cls(model=model, rigid_body=rb)


@functools.lru_cache(maxsize=1)
def _default_dynamics() -> Dynamics:
    return Dynamics(model="paper", rigid_body=load_rigid_body())


def _with_dynamics(data: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` with its ``dynamics`` section complete (the default's entries under what it
    gives), so that a file or overrides merged over it may name any rigid-body parameter."""
    out = dict(data)
    given = out.get("dynamics", {})
    out["dynamics"] = deep_merge(_default_dynamics().to_dict(), given, "dynamics.")
    return out


_SECTIONS["dynamics"] = Dynamics
_OPTIONAL["dynamics"] = _default_dynamics
