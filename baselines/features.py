"""Network inputs computed from an observation that observes the wall
(:data:`morph_gym.layout.OBS_WALL`, 67 entries) before a student's network sees it.

- :func:`wall_features`: the vehicle's position relative to the next wall's centre, the goal
  offset and the velocity in the wall's frame (normal n, axes u, v = n x u).
- :class:`PlanFeatures`: the expert's plan for the next opening, computed by the student itself:
  where the expert aims (its goal point), the crossing point and direction, the servo references
  and whether the opening is passable, in world axes. On a wall observation they come from the
  passability search (:func:`morph_gym.passability.search_opening`, once per opening, its few
  milliseconds amortised over the opening's steps) and
  :meth:`morph_gym.nmpc.walls.WallPlanner.references`; on a standard observation (circles and
  rectangles in upright walls) from the closed forms the expert stages its problem with
  (:func:`morph_gym.nmpc.policy.obs_to_problem`). This is geometry, not the expert's solver: a
  student with these inputs still computes its action with one small network.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from numba import njit

from morph_gym.layout import OBS, OBS_DIM, OBS_WALL, Layout
from morph_gym.entrances import POLYGON, opening_passable, opening_room
from morph_gym.nmpc.config import load_nmpc_config
from morph_gym.nmpc.model import NMPC_PARAMS, PS_ARM
from morph_gym.nmpc.policy import obs_to_problem, opening_shape
from morph_gym.nmpc.walls import (DESCRIBED, RECORD, Opening, WallPlanner, plan_references,
                                  same_opening)
from morph_gym.params import EnvConfig, load_config

__all__ = ["WALL_FEATURES", "PLAN", "wall_features", "PlanFeatures", "expand_wall_row"]

WALL_FEATURES = 9          # the vehicle's position, the goal offset and the velocity, wall frame

PLAN = Layout("plan", (
    ("aim", 3, "where the expert's plan aims, vehicle-relative, world axes"),
    ("crossing_point", 3, "the opening's crossing point, vehicle-relative, world axes"),
    ("crossing_direction", 3, "the crossing direction, world axes"),
    ("arm_reference", 4, "the plan's servo references, rad"),
    ("passable", 1, "1 if the search found a configuration that fits"),
    ("line_offset", 3, "the vehicle's offset from the crossing line, world axes"),
    ("line_position", 1, "the vehicle's position along the crossing line from the crossing "
                         "point, m (negative before it)"),
    ("room", 1, "the room the crossing configuration leaves, m"),
))


# offsets the kernels read as compile-time constants
_N, _U = OBS_WALL.start("wall_normal"), OBS_WALL.start("wall_axis")
_E, _G, _V = OBS.start("entrance_offset"), OBS.start("goal_offset"), OBS.start("velocity")
_P_AIM, _P_CP, _P_CD = PLAN.start("aim"), PLAN.start("crossing_point"), \
    PLAN.start("crossing_direction")
_P_ARMS, _P_PASS, _P_LO = PLAN.start("arm_reference"), PLAN.start("passable"), \
    PLAN.start("line_offset")
_P_LP, _P_ROOM = PLAN.start("line_position"), PLAN.start("room")


@njit(cache=True)
def _wall_kernel(o: np.ndarray, out: np.ndarray) -> None:
    """``out[k]`` (9): observation ``o[k]``'s ``-entrance_offset``, ``goal_offset`` and
    ``velocity`` in the next wall's frame (rows n, u, v = n x u; zero without a wall)."""
    frame = np.empty((3, 3), o.dtype)           # float32 arithmetic, as the network's inputs
    for k in range(o.shape[0]):
        for i in range(3):
            frame[0, i] = o[k, _N + i]
            frame[1, i] = o[k, _U + i]
        for i in range(3):
            j, m = (i + 1) % 3, (i + 2) % 3
            frame[2, i] = frame[0, j] * frame[1, m] - frame[0, m] * frame[1, j]
        for q, (start, sign) in enumerate(((_E, o.dtype.type(-1.0)), (_G, o.dtype.type(1.0)),
                                           (_V, o.dtype.type(1.0)))):
            for r in range(3):
                acc = frame[r, 0] * (sign * o[k, start])
                for i in range(1, 3):
                    acc += frame[r, i] * (sign * o[k, start + i])
                out[k, 3 * q + r] = acc


def wall_features(obs: np.ndarray) -> np.ndarray:
    """Observations ``(n, 67)`` with the vehicle's position relative to the next wall's centre,
    the goal offset and the velocity appended in the wall's frame: ``(n, 76)``."""
    o = np.asarray(obs, dtype=np.float32)
    out = np.empty((len(o), o.shape[1] + WALL_FEATURES), np.float32)
    out[:, :o.shape[1]] = o
    _wall_kernel(o, out[:, o.shape[1]:])
    return out


_RD, _RROOM = RECORD.start("direction"), RECORD.start("room")


class PlanFeatures:
    """``features(obs) -> (n, PLAN.dim)``: the expert's plan for the next opening of each
    observation ``(n, 67)`` (:meth:`morph_gym.nmpc.walls.WallPlanner.references`) or ``(n, 27)``
    (:func:`morph_gym.nmpc.policy.obs_to_problem`), in world axes; zeros where no opening is
    left.

    ``env``: the vehicle and limits sections of the env's config (the search depends on them);
    ``exact``: overrides of the NMPC config's ``exact`` section (its approach gaps and preferred
    ratios). Both are saved with a checkpoint (:meth:`spec`) so that it rebuilds the same inputs.
    """

    def __init__(self, env: Mapping[str, Any] | EnvConfig | None = None,
                 exact: Mapping[str, Any] | None = None):
        if isinstance(env, EnvConfig):
            env = {"vehicle": env.vehicle.to_dict(), "limits": env.limits.to_dict()}
        self.env = {k: dict(v) for k, v in (env or {}).items()}
        unknown = sorted(set(self.env) - {"vehicle", "limits"})
        if unknown:
            raise ValueError(f"plan features: env.{unknown[0]}: only 'vehicle' and 'limits' "
                             f"shape the search")
        self.exact = dict(exact or {})
        self.nmpc = load_nmpc_config(exact=self.exact) if self.exact else load_nmpc_config()
        self.env_cfg = load_config(None, self.env or None)
        self.planner = WallPlanner(self.env_cfg, self.nmpc)

    def warm(self) -> None:
        """Load every compiled kernel the features use (numba's on-disk cache: tens of ms) now,
        not inside the first timed step: the search on a small impassable opening (all three
        searches), one row of the per-step kernels."""
        half = 0.05
        sq = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
        Opening(POLYGON, (0.0, 0.0), sq, 0.1, np.array([1.0, 0.0, 0.0]),
                np.array([0.0, 1.0, 0.0]), self.env_cfg, self.planner.prefer)
        rec = np.zeros(RECORD.dim)
        rec[RECORD["frame"]] = np.eye(3).ravel()
        rec[RECORD["direction"]] = (1.0, 0.0, 0.0)
        rec[RECORD["passable"]] = 1.0
        obs = np.zeros(OBS_WALL.dim, np.float32)
        out = np.zeros(OBS_WALL.dim + WALL_FEATURES + PLAN.dim, np.float32)
        _finite(obs)
        _expand_row(obs, np.zeros(DESCRIBED), rec, self.planner.constants, True, out)

    def spec(self) -> dict[str, Any]:
        """What rebuilds these features (``PlanFeatures(**spec)``)."""
        return {"env": self.env, "exact": self.exact}

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        o = np.asarray(obs, dtype=np.float64)
        if o.ndim != 2 or o.shape[1] not in (OBS_DIM, OBS_WALL.dim):
            raise ValueError(f"plan features: expected observations of shape (n, {OBS_DIM}) or "
                             f"(n, {OBS_WALL.dim}), got {o.shape}")
        if not np.isfinite(o).all():
            raise ValueError("plan features: non-finite observation")
        out = np.zeros((len(o), PLAN.dim), np.float32)
        if o.shape[1] == OBS_DIM:
            for i, row in enumerate(o):
                self._standard(row, out[i])
            return out
        k = self.planner.constants
        for i, row in enumerate(o):
            op = self.planner.opening(row)
            if op is not None:
                _plan_row(row, op.record, k, out[i])
        return out

    def _standard(self, row: np.ndarray, out: np.ndarray) -> None:
        """The plan of a standard observation into ``out``: the expert's staged goal and arm
        reference, and where it crosses (the opening's centre, along x) if it fits."""
        _, ps = obs_to_problem(row, self.env_cfg, self.nmpc)
        out[PLAN["aim"]] = ps[NMPC_PARAMS["goal"]]
        out[PLAN["arm_reference"]] = ps[PS_ARM]
        if row[OBS["entrance_type"]].sum() > 0.5:
            shape = opening_shape(row, self.env_cfg)
            if opening_passable(*shape):
                _crossing(out, row[OBS["entrance_offset"]].astype(np.float64), _X,
                          opening_room(*shape))


_X = np.array([1.0, 0.0, 0.0])


@njit(cache=True)
def _crossing(out: np.ndarray, cross: np.ndarray, d: np.ndarray, room: float) -> None:
    """The crossing features of a passable opening into one feature row ``out``: crossing point
    ``cross`` (vehicle-relative), unit direction ``d``, where the vehicle is relative to that
    line (it is at the origin), the room."""
    along = 0.0
    for i in range(3):
        along -= cross[i] * d[i]
    for i in range(3):
        out[_P_CP + i] = cross[i]
        out[_P_CD + i] = d[i]
        out[_P_LO + i] = -cross[i] - along * d[i]
    out[_P_PASS] = 1.0
    out[_P_LP] = along
    out[_P_ROOM] = room


@njit(cache=True)
def _plan_row(o: np.ndarray, rec: np.ndarray, k: np.ndarray, out: np.ndarray) -> None:
    """The plan features of wall observation ``o`` (its opening ``rec``:
    :data:`morph_gym.nmpc.walls.RECORD`; the planner's constants ``k``) into ``out``, in world
    axes, as the actions (attitude commands) are: an aim in the wall's frame would leave the
    network to learn the rotation back."""
    goal, arms, cross = np.empty(3), np.empty(4), np.empty(3)
    if plan_references(o[_G:_G + 3].astype(np.float64), o[_E:_E + 3].astype(np.float64), rec, k,
                       goal, arms, cross):
        _crossing(out, cross, rec[_RD:_RD + 3], rec[_RROOM])
    for i in range(3):
        out[_P_AIM + i] = goal[i]
    for i in range(4):
        out[_P_ARMS + i] = arms[i]


@njit(cache=True)
def _finite(o: np.ndarray) -> bool:
    for i in range(o.shape[0]):
        if not np.isfinite(o[i]):
            return False
    return True


@njit(cache=True)
def _expand_row(o: np.ndarray, desc: np.ndarray, rec: np.ndarray, k: np.ndarray,
                has_opening: bool, out: np.ndarray) -> int:
    """``out`` = wall observation ``o``, its :func:`wall_features` and its plan features
    (opening ``rec``, described by ``desc``; planner constants ``k``): 0. Nothing written: 1 if
    ``o`` is not finite, 2 if it describes another opening than ``desc``."""
    if not _finite(o):
        return 1
    if not same_opening(o, desc):
        return 2
    n = o.shape[0]
    for i in range(n):
        out[i] = o[i]
    _wall_kernel(o.reshape(1, n), out[n:n + WALL_FEATURES].reshape(1, WALL_FEATURES))
    plan = out[n + WALL_FEATURES:]
    plan[:] = 0.0
    if has_opening:
        _plan_row(o, rec, k, plan)
    return 0


_NO_OPENING = np.zeros(RECORD.dim)


def expand_wall_row(obs: np.ndarray, plan: PlanFeatures, out: np.ndarray) -> bool:
    """One wall observation ``(67,)`` (float32) with its wall-frame and plan features into
    ``out`` ``(67 + WALL_FEATURES + PLAN.dim,)`` (float32), as
    ``concatenate([wall_features(obs[None]), plan(obs[None])], axis=1)[0]`` gives them, in one
    compiled call while the opening is the last call's (a student's per-step cost); False if
    ``obs`` is not finite."""
    if obs.shape != (OBS_WALL.dim,) or out.shape != (OBS_WALL.dim + WALL_FEATURES + PLAN.dim,):
        raise ValueError(f"expand_wall_row: expected shapes ({OBS_WALL.dim},) and "
                         f"({OBS_WALL.dim + WALL_FEATURES + PLAN.dim},), got {obs.shape}, "
                         f"{out.shape}")
    planner = plan.planner
    code = 2 if planner.last is None else _expand_last(obs, planner, out)
    if code == 2:                      # a new opening (or the first call)
        if not _finite(obs):           # before the opening's search reads it
            return False
        planner.opening(obs)           # searched once; then it is the planner's last opening
        code = _expand_last(obs, planner, out)
    return code == 0


def _expand_last(obs: np.ndarray, planner: WallPlanner, out: np.ndarray) -> int:
    desc, op = planner.last
    return _expand_row(obs, desc, _NO_OPENING if op is None else op.record, planner.constants,
                       op is not None, out)
