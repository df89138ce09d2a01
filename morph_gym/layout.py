"""Every array layout, named once: observation, action, simulator state, info.

Owns: the order and size of each field of the flat arrays the simulator, the env, the NMPC, the
datasets and the learners exchange, and the task's mirror symmetry (y -> -y) on them. Nothing else
indexes these arrays by a literal number: take a slice or an offset from here. Imports nothing
from the rest of the package.

Offsets are plain module-level ints (``O_GOAL``, ``A_THRUST``, ``S_POS`` ...), so the numba
kernels read them as compile-time constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator

import numpy as np

__all__ = ["Field", "Layout", "OBS", "ACTION", "STATE", "POSE", "START", "INFO", "INFO_KERNEL", "INFO_TYPES",
           "OBS_STATE", "OBS_STATE_INDEX", "OBS_STATE_DIM", "OBS_STATE_LOW", "OBS_STATE_HIGH",
           "OBS_LOW", "OBS_HIGH", "OBS_WALL", "OBS_WALL_DIM", "OBS_WALL_LOW", "OBS_WALL_HIGH",
           "POLYGON_VERTICES", "obs_layout", "mirror_obs", "mirror_action"]


@dataclass(frozen=True)
class Field:
    """One named block of a flat array: ``size`` entries from ``start``."""

    name: str
    size: int
    start: int
    meaning: str

    @property
    def slice(self) -> slice:
        return slice(self.start, self.start + self.size)

    @property
    def stop(self) -> int:
        return self.start + self.size


class Layout:
    """An ordered set of named fields over a flat array of ``dim`` entries."""

    def __init__(self, name: str, fields: tuple[tuple[str, int, str], ...]):
        self.name = name
        out, start = [], 0
        for fname, size, meaning in fields:
            out.append(Field(fname, size, start, meaning))
            start += size
        self._fields = {f.name: f for f in out}
        if len(self._fields) != len(out):
            raise ValueError(f"{name}: duplicate field names")
        self.dim = start

    def __getitem__(self, name: str) -> slice:
        return self.field(name).slice

    def __iter__(self) -> Iterator[Field]:
        return iter(self._fields.values())

    def __contains__(self, name: object) -> bool:
        return name in self._fields

    def field(self, name: str) -> Field:
        """The field ``name``; ``KeyError`` naming the layout's fields otherwise."""
        try:
            return self._fields[name]
        except KeyError:
            raise KeyError(f"{self.name}: no field {name!r} (fields: {self.names})") from None

    def start(self, name: str) -> int:
        return self.field(name).start

    @property
    def names(self) -> list[str]:
        return list(self._fields)

    @property
    def fields(self) -> tuple[tuple[str, int], ...]:
        """``((name, size), ...)`` in order."""
        return tuple((f.name, f.size) for f in self)

    def labels(self) -> list[str]:
        """One label per entry: ``name`` for a scalar field, ``name[k]`` otherwise."""
        return [f.name if f.size == 1 else f"{f.name}[{k}]" for f in self for k in range(f.size)]

    def split(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The fields of ``x`` (last axis of size ``dim``) as a dict of views."""
        x = np.asarray(x)
        if x.shape[-1] != self.dim:
            raise ValueError(f"{self.name}: expected a last axis of {self.dim}, got {x.shape}")
        return {f.name: x[..., f.slice] for f in self}


ACTION = Layout("action", (
    ("thrust", 1, "mass-normalised thrust T: [-1, 0, 1] -> [T_min, g, T_max]"),
    ("roll", 1, "roll command phi_d, times limits.roll_max"),
    ("pitch", 1, "pitch command theta_d, times limits.pitch_max"),
    ("arms", 4, "servo targets ths1..ths4: [-1, 0, 1] -> [0, pi/4, pi/2] (X at 0, H at +1)"),
))
A_THRUST, A_ROLL, A_PITCH, A_ARMS = (ACTION.start(n) for n in ACTION.names)
ACTION_DIM = ACTION.dim

STATE = Layout("state", (
    ("position", 3, "world-frame position p (m), z up"),
    ("velocity", 3, "world-frame velocity v (m/s)"),
    ("attitude", 2, "roll phi, pitch theta (rad)"),
    ("arms", 4, "servo angles ths1..ths4 (rad): pi/4 = X, pi/2 = H"),
))
S_POS, S_VEL, S_ATT, S_ARMS = (STATE.start(n) for n in STATE.names)
STATE_DIM = STATE.dim

# One pose of a sampled path (the rigid-body model's physics substeps), as the collision sweep
# reads it: the body box's centre and its velocity, the attitude with yaw, the servo angles.
POSE = Layout("pose", (
    ("position", 3, "world-frame position of the body box's centre (m), z up"),
    ("velocity", 3, "its world-frame velocity (m/s)"),
    ("quaternion", 4, "body-to-world attitude (x, y, z, w)"),
    ("arms", 4, "servo angles ths1..ths4 (rad)"),
))
PO_POS, PO_VEL, PO_QUAT, PO_ARMS = (POSE.start(n) for n in POSE.names)
POSE_DIM = POSE.dim

# A scenario's start as the simulator stores it (attitude starts level).
START = Layout("start", (
    ("position", 3, "world-frame position (m)"),
    ("velocity", 3, "world-frame velocity (m/s)"),
    ("arms", 4, "servo angles (rad)"),
))
ST_POS, ST_VEL, ST_ARMS = (START.start(n) for n in START.names)

OBS = Layout("observation", (
    ("goal_offset", 3, "active goal minus position (m), world frame"),
    ("velocity", 3, "world-frame velocity (m/s)"),
    ("attitude", 2, "roll phi, pitch theta (rad)"),
    ("arms", 4, "servo angles ths1..ths4 (rad): pi/4 = X, pi/2 = H"),
    ("entrance_offset", 3, "next entrance's centre minus position (m); 0 when none is left "
                        "on the way to the active goal"),
    ("entrance_type", 2, "one-hot (cylinder, rectangle); both 0 when none is left"),
    ("opening_size", 2, "opening width along y and height along z (m); 2 r for a cylinder"),
    ("wall_thickness", 1, "thickness of the next wall (m)"),
    ("last_command", ACTION.dim, "the command applied at the previous step, in action units"),
))
(O_GOAL, O_VEL, O_ATT, O_ARMS, O_ENT, O_TYPE, O_SIZE, O_THICK, O_CMD) = (
    OBS.start(n) for n in OBS.names)
OBS_DIM = OBS.dim

# The observation of envs with `openings.observe` (MorphEntranceIrregular-v0): the standard fields,
# then the next wall's frame and its polygon. A polygon has entrance_type (0, 0) and its opening_size
# is twice its largest |y| and |z|.
POLYGON_VERTICES = 16
OBS_WALL = Layout("observation (with the wall)", tuple((f.name, f.size, f.meaning) for f in OBS) + (
    ("wall_normal", 3, "unit normal of the next wall (world; (1, 0, 0) upright); 0 when none is left"),
    ("wall_axis", 3, "the next opening's width axis u in the wall's plane (world; (0, 1, 0) upright)"),
    ("opening_polygon", 1, "1 when the next opening is a polygon, else 0"),
    ("opening_vertex_count", 1, "its number of vertices (0 for a cylinder or a rectangle)"),
    ("opening_vertices", 2 * POLYGON_VERTICES, "its vertices y0, z0, y1, z1, ... along the wall's "
                                               "axes u, v from the centre (m); 0 beyond the count"),
))
(OW_NORMAL, OW_AXIS, OW_POLYGON, OW_NV, OW_VERTS) = (
    OBS_WALL.start(n) for n in OBS_WALL.names[len(OBS.names):])
OBS_WALL_DIM = OBS_WALL.dim

# Finite observation bounds (the env clips to them): offsets within 50 m, speeds within 30 m/s.
_OBS_BOUNDS = {
    "goal_offset": (-50.0, 50.0), "velocity": (-30.0, 30.0), "attitude": (-math.pi, math.pi),
    "arms": (0.0, math.pi / 2), "entrance_offset": (-50.0, 50.0), "entrance_type": (0.0, 1.0),
    "opening_size": (0.0, 20.0), "wall_thickness": (0.0, 5.0), "last_command": (-1.0, 1.0),
    "wall_normal": (-1.0, 1.0), "wall_axis": (-1.0, 1.0), "opening_polygon": (0.0, 1.0),
    "opening_vertex_count": (0.0, float(POLYGON_VERTICES)), "opening_vertices": (-10.0, 10.0),
}
OBS_WALL_LOW = np.concatenate([np.full(f.size, _OBS_BOUNDS[f.name][0])
                               for f in OBS_WALL]).astype(np.float32)
OBS_WALL_HIGH = np.concatenate([np.full(f.size, _OBS_BOUNDS[f.name][1])
                                for f in OBS_WALL]).astype(np.float32)
OBS_LOW = OBS_WALL_LOW[:OBS_DIM].copy()
OBS_HIGH = OBS_WALL_HIGH[:OBS_DIM].copy()


# The proprioceptive state of the sensor observation modes (observation.mode depth / tof, key
# "state"): the fields of OBS that hold nothing about the opening, in OBS's order, the same on
# every tier. OBS_STATE_INDEX picks them out of a privileged vector (OBS or OBS_WALL).
OBS_STATE = Layout("state", tuple((f.name, f.size, f.meaning) for f in OBS if f.name in (
    "goal_offset", "velocity", "attitude", "arms", "last_command")))
OBS_STATE_INDEX = np.concatenate([np.arange(OBS.field(f.name).start, OBS.field(f.name).stop)
                                  for f in OBS_STATE])
OBS_STATE_DIM = OBS_STATE.dim


def obs_layout(dim: int) -> Layout:
    """The observation layout with ``dim`` entries (:data:`OBS` or :data:`OBS_WALL`)."""
    for lay in (OBS, OBS_WALL):
        if lay.dim == dim:
            return lay
    raise ValueError(f"observation: {dim} entries match no layout (expected {OBS.dim} or "
                     f"{OBS_WALL.dim})")


OBS_STATE_LOW = OBS_LOW[OBS_STATE_INDEX]
OBS_STATE_HIGH = OBS_HIGH[OBS_STATE_INDEX]


# Info: the columns the compiled kernel writes per env (their order is the kernel's), then the
# keys the env derives from them. Every key is present at reset and at every step, with this type.
INFO_KERNEL = Layout("info", tuple((n, 1, m) for n, m in (
    ("is_success", "see the env docstring"),
    ("collision", "wall contact during the step"),
    ("ground_contact", "the vehicle touched the ground"),
    ("out_of_bounds", "the centre left the flight box"),
    ("passable", "the next entrance fits the H cross-section (True when none is left)"),
    ("entrances_passed", "count so far"),
    ("clearance", "exact signed distance (m) to the nearest wall solid over the step's sweep"),
    ("width_front", "lateral span of the front arms (m)"),
    ("width_rear", "lateral span of the rear arms (m)"),
    ("distance_to_goal", "to the active goal (m)"),
    ("distance_to_entrance", "to the next entrance's centre (m); inf when none is left"),
    ("substeps", "poses the collision sweep checked in the step"),
    ("held", "held (slower than sim.stop_speed) in front of an impassable wall"),
    ("goal_index", "index of the active goal"),
    ("reward_progress", "progress term of the reward"),
    ("reward_pass", "pass-bonus term"),
    ("reward_goal", "goal-bonus term"),
    ("reward_collision", "collision term (<= 0)"),
    ("reward_hold", "hold term"),
    ("reward_morph", "morph cost term (<= 0)"),
    ("reward_effort", "effort cost term (<= 0)"),
    ("reward_smooth", "smoothness cost term (<= 0)"),
    ("clearance_ratio", "the next opening's size over what the H cross-section needs (> 1: "
                        "passable); inf when none is left"),
)))
INFO_TYPES: dict[str, type] = {
    **{f.name: float for f in INFO_KERNEL},
    **dict.fromkeys(("is_success", "collision", "ground_contact", "out_of_bounds", "passable",
                     "held"), bool),
    **dict.fromkeys(("entrances_passed", "substeps", "goal_index"), int),
    # derived by the env from the kernel's columns
    "failed": bool,                 # collision, ground contact or leaving the flight box
    "constraint_violation": int,    # 1 when clearance < 0 (safe-control-gym's convention)
    "cost": float,                  # 1.0 on a step with wall contact (the safe-RL convention)
}
INFO = tuple(INFO_TYPES)
REWARD_TERMS = tuple(n for n in INFO_KERNEL.names if n.startswith("reward_"))
(I_SUCCESS, I_COLLISION, I_GROUND, I_OUT, I_PASSABLE, I_PASSED, I_CLEARANCE, I_WF, I_WR,
 I_DGOAL, I_DENT, I_SUBSTEPS, I_HELD, I_GOAL, I_R_PROGRESS, I_R_PASS, I_R_GOAL, I_R_COLLISION,
 I_R_HOLD, I_R_MORPH, I_R_EFFORT, I_R_SMOOTH, I_RATIO) = range(INFO_KERNEL.dim)
N_INFO = INFO_KERNEL.dim


# The task is symmetric under the mirror y -> -y (dynamics, costs, randomisation ranges and flight
# box all are): lateral offsets and velocity and roll change sign; the arms swap sides (1 <-> 4
# front, 2 <-> 3 rear, same angles; morph_gym.arms.arm_tips).
_ARM_SWAP = [3, 2, 1, 0]
_MIRROR_Y = {"goal_offset": [1], "velocity": [1], "attitude": [0], "entrance_offset": [1]}


def _mirror_tables(layout: Layout, negate: dict[str, list[int]], swap: dict[str, list[int]]
                   ) -> tuple[np.ndarray, np.ndarray]:
    perm = np.arange(layout.dim)
    sign = np.ones(layout.dim, np.float32)
    for name, order in swap.items():
        f = layout.field(name)
        perm[f.slice] = f.start + np.asarray(order)
    for name, comps in negate.items():
        sign[[layout.start(name) + c for c in comps]] = -1.0
    return perm, sign


_A_PERM, _A_SIGN = _mirror_tables(ACTION, {"roll": [0]}, {"arms": _ARM_SWAP})


def _obs_mirror(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    negate = dict(_MIRROR_Y)
    if "wall_normal" in layout:
        # the mirrored wall's frame stays right-handed: n -> M n, u -> -M u, v -> M v (M: y -> -y),
        # so a vertex's u coordinate changes sign
        negate.update({"wall_normal": [1], "wall_axis": [0, 2],
                       "opening_vertices": list(range(0, 2 * POLYGON_VERTICES, 2))})
    perm, sign = _mirror_tables(layout, negate, {"arms": _ARM_SWAP})
    cmd = layout.field("last_command")
    perm[cmd.slice] = cmd.start + _A_PERM
    sign[cmd.slice] = _A_SIGN
    return perm, sign


_O_MIRROR = {lay.dim: _obs_mirror(lay) for lay in (OBS, OBS_WALL)}


def mirror_obs(obs: np.ndarray) -> np.ndarray:
    """The mirror image (y -> -y) of observations ``(..., OBS_DIM)`` or ``(..., OBS_WALL_DIM)``
    (a new array)."""
    obs = np.asarray(obs)
    perm, sign = _O_MIRROR[obs_layout(obs.shape[-1]).dim]
    return obs[..., perm] * sign.astype(obs.dtype, copy=False)


def mirror_action(act: np.ndarray) -> np.ndarray:
    """The mirror image (y -> -y) of actions ``(..., ACTION_DIM)`` (a new array)."""
    return np.asarray(act)[..., _A_PERM] * _A_SIGN.astype(np.asarray(act).dtype, copy=False)
