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

from morph_gym.layout import OBS, OBS_DIM, OBS_WALL, Layout
from morph_gym.params import EnvConfig, load_config

__all__ = ["WALL_FEATURES", "PLAN", "wall_features", "PlanFeatures"]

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


def _frames(o: np.ndarray) -> np.ndarray:
    """``(k, 3, 3)`` rotations whose rows are the next wall's n, u, v (zero without a wall)."""
    n, u = o[:, OBS_WALL["wall_normal"]], o[:, OBS_WALL["wall_axis"]]
    return np.stack([n, u, np.cross(n, u)], axis=1)


def wall_features(obs: np.ndarray) -> np.ndarray:
    """Observations ``(n, 67)`` with the vehicle's position relative to the next wall's centre,
    the goal offset and the velocity appended in the wall's frame: ``(n, 76)``."""
    o = np.asarray(obs, dtype=np.float32)
    frame = _frames(o)
    parts = [-o[:, OBS["entrance_offset"]], o[:, OBS["goal_offset"]], o[:, OBS["velocity"]]]
    local = [np.einsum("kij,kj->ki", frame, q) for q in parts]
    return np.concatenate([o] + local, axis=1).astype(np.float32)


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
        from morph_gym.nmpc.config import load_nmpc_config
        from morph_gym.nmpc.walls import WallPlanner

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
        for i, row in enumerate(o):
            op = self.planner.opening(row)
            if op is None:
                continue
            goal, arms, cross = self.planner.references(row, op)
            # world axes, as the actions (attitude commands) are: an aim in the wall's frame
            # would leave the network to learn the rotation back
            out[i, PLAN["aim"]] = goal
            if cross is not None:
                _crossing(out[i], cross, op.direction, op.room)
            out[i, PLAN["arm_reference"]] = arms
        return out

    def _standard(self, row: np.ndarray, out: np.ndarray) -> None:
        """The plan of a standard observation into ``out``: the expert's staged goal and arm
        reference, and where it crosses (the opening's centre, along x) if it fits."""
        from morph_gym.entrances import opening_passable, opening_room
        from morph_gym.nmpc.model import NMPC_PARAMS, PS_ARM
        from morph_gym.nmpc.policy import obs_to_problem, opening_shape

        _, ps = obs_to_problem(row, self.env_cfg, self.nmpc)
        out[PLAN["aim"]] = ps[NMPC_PARAMS["goal"]]
        out[PLAN["arm_reference"]] = ps[PS_ARM]
        if row[OBS["entrance_type"]].sum() > 0.5:
            shape = opening_shape(row, self.env_cfg)
            if opening_passable(*shape):
                _crossing(out, row[OBS["entrance_offset"]], _X, opening_room(*shape))


_X = np.array([1.0, 0.0, 0.0])


def _crossing(out: np.ndarray, cross: np.ndarray, d: np.ndarray, room: float) -> None:
    """The crossing features of a passable opening into one feature row ``out``: crossing point
    ``cross`` (vehicle-relative), unit direction ``d``, where the vehicle is relative to that
    line (it is at the origin), the room."""
    along = float(-cross @ d)
    out[PLAN["crossing_point"]] = cross
    out[PLAN["crossing_direction"]] = d
    out[PLAN["passable"]] = 1.0
    out[PLAN["line_offset"]] = -cross - along * d
    out[PLAN["line_position"]] = along
    out[PLAN["room"]] = room
