"""The exact formulation for envs that observe the wall (``openings.observe``: turned walls,
polygon openings; docs/nmpc.md, "Walls").

The observation (:data:`morph_gym.layout.OBS_WALL`) gives the next wall's frame and opening. Per
opening, once (cached), the passability search (:func:`morph_gym.passability.search_opening`)
picks the configuration that fits best: a crossing direction ``d``, servo angles (asymmetric
where that fits better), and for each of the vehicle's parts (the body, each arm) a convex piece
of the opening. :func:`morph_gym.passability.witness_room` gives the room that configuration
leaves and an offset in the middle of it. The NMPC then keeps, while its centre is within a band
about the wall, each part's points (the body's 8 corners, an arm's root and tip) in the slanted
prism over its piece along ``d``: in the wall's frame a point's shadow along ``d`` must lie in the
piece shrunk by the smear of the slab's depth and a margin, which is linear in the point
(``w . q <= g``, :func:`wall_planes`). Any point inside the slab lies within the smear of its
shadow, so every point in the slab is then in the opening, however the vehicle moves. Before an
impassable opening every point must stay in front of the wall and the goal becomes a hold point
in front of it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from morph_gym.arms import vehicle_points
from morph_gym.dynamics import vehicle_param_vector
from morph_gym.entrances import CIRCLE_SIDES, CYLINDER, MAX_VERTICES, POLYGON, RECTANGLE
from morph_gym.layout import OBS, OBS_DIM, OBS_WALL, Layout
from morph_gym.nmpc.config import NMPCConfig
from morph_gym.nmpc.model import (NMPC_WALL_PARAMS, PLANES, PW_ARM, PW_BAND, PW_CENTRE,
                                  PW_CROSS, PW_DIR, PW_GOAL, PW_NORMAL, PW_PLANES, PW_QC,
                                  SET_POINTS)
from morph_gym.params import EnvConfig
from morph_gym.passability import (N_DIRECTIONS, N_WITNESS, W_A, W_ARM_PIECES, W_ARMS, W_B,
                                   W_BODY_PIECE, W_PITCH, W_RATIO, W_ROLL, opening_polygon,
                                   prop_support,
                                   search_opening, witness_room)
from morph_gym.polygon import MAX_HALFPLANES, MAX_PIECES, convex_cover

__all__ = ["WallPlanner", "wall_planes", "Opening", "RECORD", "PLANNER", "plan_references",
           "same_opening", "DESCRIBED"]

_INACTIVE = 1.0e3          # g of an unused half-plane: never binding, screened out of the QP
# the observation's fields that describe the next opening (its offset excluded): two runs
_DESCRIBE_A = slice(OBS_WALL.start("entrance_type"), OBS_WALL.field("wall_thickness").stop)
_DESCRIBE_B = slice(OBS_WALL.start("wall_normal"), OBS_WALL.dim)
DESCRIBED = (_DESCRIBE_A.stop - _DESCRIBE_A.start) + (_DESCRIBE_B.stop - _DESCRIBE_B.start)
_MISSING = object()

# an opening as the per-step kernels read it (Opening.record)
RECORD = Layout("opening record", (
    ("frame", 9, "the wall's frame, row-major 3x3 with columns n, u, v (world)"),
    ("offset", 2, "the crossing point's offset from the opening's centre along u, v, m"),
    ("direction", 3, "the unit crossing direction d (world)"),
    ("arms", 4, "the crossing configuration's servo angles, rad"),
    ("passable", 1, "1 if some reachable configuration fits"),
    ("thickness", 1, "the wall's thickness, m"),
    ("room", 1, "the room the crossing configuration leaves, m (-1 if impassable)"),
))
# the planner's constants as the per-step kernels read them (WallPlanner.constants)
PLANNER = Layout("planner constants", (
    ("band_extra", 1, "the band's half-width beyond half the thickness: slab_margin + reach, m"),
    ("reach", 1, "the vehicle's reach from its centre, m"),
    ("hold_impassable", 1, "1: before an impassable opening the goal is a hold point"),
    ("hold_gap", 1, "m"), ("fold_distance", 1, "m"), ("unfold_gap", 1, "m"),
    ("approach_gap", 1, "m"), ("align_tol", 1, "m"),
))
_RF, _RO, _RD = RECORD.start("frame"), RECORD.start("offset"), RECORD.start("direction")
_RA, _RP, _RT = RECORD.start("arms"), RECORD.start("passable"), RECORD.start("thickness")
_KB, _KR, _KH = PLANNER.start("band_extra"), PLANNER.start("reach"), \
    PLANNER.start("hold_impassable")
_KHG, _KF, _KU = PLANNER.start("hold_gap"), PLANNER.start("fold_distance"), \
    PLANNER.start("unfold_gap")
_KAG, _KAT = PLANNER.start("approach_gap"), PLANNER.start("align_tol")
_A0, _A1 = _DESCRIBE_A.start, _DESCRIBE_A.stop
_B0, _B1 = _DESCRIBE_B.start, _DESCRIBE_B.stop


class Opening:
    """The next opening as the observation states it (wall frame, outline, thickness), with the
    search's witness, the convex cover and the room the witness leaves (computed once)."""

    def __init__(self, kind: int, half: tuple[float, float], vertices: np.ndarray,
                 thickness: float, normal: np.ndarray, axis: np.ndarray, env_cfg: EnvConfig,
                 prefer: tuple[float, float]):
        self.kind, self.thickness = kind, float(thickness)
        n = normal / np.linalg.norm(normal)
        u = axis - np.dot(axis, n) * n
        u /= np.linalg.norm(u)
        self.frame = np.stack([n, u, np.cross(n, u)], axis=1)
        vy = np.zeros(MAX_VERTICES)
        vz = np.zeros(MAX_VERTICES)
        vy[:len(vertices)], vz[:len(vertices)] = vertices[:, 0], vertices[:, 1]
        py, pz = np.empty(max(CIRCLE_SIDES, MAX_VERTICES)), np.empty(max(CIRCLE_SIDES,
                                                                         MAX_VERTICES))
        k = opening_polygon(kind, half[0], half[1], vy, vz, len(vertices), py, pz)
        self.poly = np.stack([py[:k], pz[:k]], axis=1)
        p = vehicle_param_vector(env_cfg.vehicle)
        lim = env_cfg.limits
        ys, zs = self.poly[:, 0].copy(), self.poly[:, 1].copy()
        # fly what is easiest where it leaves enough room: level along x, then level in any
        # searched direction, then the best configuration. The narrower searches run first
        # (0.6 and 2.4 ms against 3.6 ms here): the full search covers theirs, so a preferred
        # fit (ratio >= 1.05 > 1) already settles passability and the full one is not needed.
        self.witness = np.zeros(N_WITNESS)
        for ratio, dirs in ((prefer[0], 1 << (N_DIRECTIONS - 1)), (prefer[1], None)):
            w = np.zeros(N_WITNESS)
            if dirs is None:
                search_opening(ys, zs, k, self.thickness, self.frame, p, 0.0, 0.0,
                               lim.arm_range[0], lim.arm_range[1], w, 1)
            else:
                search_opening(ys, zs, k, self.thickness, self.frame, p, 0.0, 0.0,
                               lim.arm_range[0], lim.arm_range[1], w, 1, dirs)
            if w[W_RATIO] >= ratio and w[W_RATIO] > 1.0:
                self.witness = w
                break
        else:
            search_opening(ys, zs, k, self.thickness, self.frame, p, lim.roll_max,
                           lim.pitch_max, lim.arm_range[0], lim.arm_range[1], self.witness)
        self.passable = bool(self.witness[W_RATIO] > 1.0)
        self.hp = np.zeros((MAX_PIECES, MAX_HALFPLANES, 3))
        self.nhp = np.zeros(MAX_PIECES, dtype=np.int64)
        convex_cover(ys, zs, k, self.hp, self.nhp)
        pts = np.empty((16, 3))
        vehicle_points(0.0, 0.0, 0.0, self.witness[W_ROLL], self.witness[W_PITCH],
                       self.witness[W_ARMS:W_ARMS + 4].copy(), p, pts)
        loc = pts[:8] @ self.frame                      # (xi, eta, zeta) of the corners
        self.body_shadow = np.stack([loc[:, 1] - self.witness[W_A] * loc[:, 0],
                                     loc[:, 2] - self.witness[W_B] * loc[:, 0]], axis=1)
        self.offset = np.zeros(2)
        self.room = witness_room(ys, zs, k, self.thickness, self.frame, p, self.witness,
                                 self.offset) if self.passable else -1.0
        self.record = np.zeros(RECORD.dim)
        self.record[RECORD["frame"]] = self.frame.ravel()
        self.record[RECORD["offset"]] = self.offset
        self.record[RECORD["direction"]] = self.direction
        self.record[RECORD["arms"]] = self.witness[W_ARMS:W_ARMS + 4]
        self.record[RECORD["passable"]] = float(self.passable)
        self.record[RECORD["thickness"]] = self.thickness
        self.record[RECORD["room"]] = self.room

    @property
    def direction(self) -> np.ndarray:
        """Unit crossing direction ``d = n + a u + b v`` (world)."""
        f = self.frame
        d = f[:, 0] + self.witness[W_A] * f[:, 1] + self.witness[W_B] * f[:, 2]
        return d / np.linalg.norm(d)


def wall_planes(op: Opening, centre: np.ndarray, margin: float, prop: float,
                keep: int) -> np.ndarray:
    """The rows of the witness's assignment, laid out as NMPC_WALL_PARAMS' ``planes``, in the
    solve frame (``centre``: the wall's centre offset). For a piece's half-plane ``a . s <= c`` of
    a part's shadow ``s = (eta - a_d xi, zeta - b_d xi)``: ``w = a_0 (u - a_d n) + a_1 (v - b_d n)``
    and ``g = c - t/2 |a . (a_d, b_d)| - margin (- the propeller's shadow for an arm) +
    w . centre``. Of the body's corners each half-plane keeps the ``keep`` with the largest
    support at the witness's attitude; an arm's root only when the arm's piece is not the body's
    (else the root, between two body corners, is inside already). A piece with more than PLANES
    edges keeps those with the least room at the witness's offset."""
    f = op.frame
    n, u, v = f[:, 0], f[:, 1], f[:, 2]
    a, b = op.witness[W_A], op.witness[W_B]
    half_t = 0.5 * op.thickness
    out = []
    body_piece = int(op.witness[W_BODY_PIECE])
    for k, npts in enumerate(SET_POINTS):
        j = int(op.witness[W_BODY_PIECE] if k == 0 else op.witness[W_ARM_PIECES + k - 1])
        hps = op.hp[j, :op.nhp[j]]
        if len(hps) > PLANES:
            room = hps[:, 2] - hps[:, :2] @ op.offset
            hps = hps[np.argsort(room)[:PLANES]]
        for h in range(PLANES):
            row = np.zeros(3 + npts)
            row[3:] = _INACTIVE
            if h < len(hps):
                al, be, c = hps[h]
                w = al * (u - a * n) + be * (v - b * n)
                g = c - half_t * abs(al * a + be * b) - margin + w @ centre
                row[:3] = w
                if k == 0:
                    sup = op.body_shadow @ np.array([al, be])
                    row[3 + np.argsort(-sup)[:keep]] = g
                else:
                    g -= prop_support(np.array([al, be]), prop, a, b)
                    row[4] = g                                  # the tip
                    if j != body_piece:
                        row[3] = g                              # the root
            out.append(row)
    return np.concatenate(out)


@njit(cache=True)
def plan_references(goal_offset: np.ndarray, centre: np.ndarray, rec: np.ndarray,
                    k: np.ndarray, goal: np.ndarray, arms: np.ndarray,
                    cross: np.ndarray) -> bool:
    """The plan's goal point and servo references (vehicle-relative, world axes) into ``goal``
    and ``arms``, and the crossing point into ``cross``, for the vehicle at ``goal_offset`` from
    its goal and ``centre`` from the opening's centre, the opening ``rec`` (:data:`RECORD`) and
    the planner's constants ``k`` (:data:`PLANNER`). True if the opening is passable (``cross``
    then holds the crossing point). Where the expert aims, whatever its solver."""
    for i in range(3):
        goal[i] = goal_offset[i]
    for i in range(4):
        arms[i] = 0.25 * math.pi
    half_t = 0.5 * rec[_RT]
    band = half_t + k[_KB]
    ahead = 0.0                                  # the wall's mid-plane ahead along n
    for i in range(3):
        ahead += rec[_RF + 3 * i] * centre[i]
    if rec[_RP] < 0.5:
        if k[_KH] > 0.5:
            for i in range(3):
                goal[i] = centre[i] - (band + k[_KHG]) * rec[_RF + 3 * i]
        return False
    dist2 = 0.0
    for i in range(3):
        cross[i] = centre[i] + rec[_RO] * rec[_RF + 3 * i + 1] + rec[_RO + 1] * rec[_RF + 3 * i + 2]
        dist2 += cross[i] * cross[i]
    behind = half_t + k[_KR] + k[_KU]
    if (math.sqrt(dist2) <= k[_KF] or ahead <= 0.0) and ahead > -behind:
        for i in range(4):
            arms[i] = rec[_RA + i]
    if ahead > -behind:
        # aim along the crossing line: at a point before the band while the vehicle (at the
        # origin) is off the line before the band, else where the line leaves the band (a
        # turned wall otherwise parks the plan at the band's edge: moving onto the line along
        # the wall costs more goal distance than it saves)
        along, dn = 0.0, 0.0
        for i in range(3):
            along -= cross[i] * rec[_RD + i]
            dn += rec[_RD + i] * rec[_RF + 3 * i]
        lateral2 = 0.0
        for i in range(3):
            e = -cross[i] - along * rec[_RD + i]
            lateral2 += e * e
        outside = ahead > band                   # the centre not yet in the band
        if math.sqrt(lateral2) > k[_KAT] and outside:
            s_ref = -(band + k[_KAG]) / dn
        else:
            s_ref = (band + k[_KHG]) / dn
        for i in range(3):
            goal[i] = cross[i] + s_ref * rec[_RD + i]
    return True


@njit(cache=True)
def same_opening(o: np.ndarray, desc: np.ndarray) -> bool:
    """Whether observation ``o`` describes the opening ``desc`` (its describing fields)."""
    j = 0
    for i in range(_A0, _A1):
        if o[i] != desc[j]:
            return False
        j += 1
    for i in range(_B0, _B1):
        if o[i] != desc[j]:
            return False
        j += 1
    return True


class WallPlanner:
    """Stage parameters :data:`~morph_gym.nmpc.model.NMPC_WALL_PARAMS` from an
    :data:`~morph_gym.layout.OBS_WALL` observation (the openings' searches cached)."""

    def __init__(self, env_cfg: EnvConfig, cfg: NMPCConfig):
        self.env_cfg, self.cfg = env_cfg, cfg
        self._cache: dict[Any, Opening] = {}
        # the describing fields of the last call's opening, and the opening
        self._last: tuple[np.ndarray, Opening | None] | None = None
        ex, v = cfg.exact, env_cfg.vehicle
        # Opening's preferred ratios: level along x, then level in any searched direction
        self.prefer = (float(ex["prefer_x_ratio"]), float(ex["prefer_level_ratio"]))
        self.constants = np.zeros(PLANNER.dim)
        for name, value in (("band_extra", float(ex["slab_margin"]) + v.reach),
                            ("reach", v.reach),
                            ("hold_impassable", float(bool(ex["hold_impassable"])))):
            self.constants[PLANNER[name]] = value
        for name in ("hold_gap", "fold_distance", "unfold_gap", "approach_gap", "align_tol"):
            self.constants[PLANNER[name]] = float(ex[name])

    def opening(self, o: np.ndarray) -> Opening | None:
        """The next opening of observation ``o`` (None when none is left), looked up by the raw
        values of the fields that describe it (the search runs once per opening)."""
        if self._last is not None and same_opening(o, self._last[0]):
            return self._last[1]            # the common case: the opening of the last call
        desc = np.concatenate([np.asarray(o[_DESCRIBE_A], dtype=np.float64),
                               np.asarray(o[_DESCRIBE_B], dtype=np.float64)])
        key = desc.tobytes()
        op = self._cache.get(key, _MISSING)
        if op is _MISSING:
            if len(self._cache) > 256:
                self._cache.clear()
            op = self._cache[key] = self._new_opening(o)
        self._last = (desc, op)
        return op

    def forget(self) -> None:
        """Drop every searched opening (the next call of each searches again)."""
        self._cache.clear()
        self._last = None

    @property
    def last(self) -> tuple[np.ndarray, Opening | None] | None:
        """The last :meth:`opening` call's describing fields (for :func:`same_opening`) and
        opening."""
        return self._last

    def _new_opening(self, o: np.ndarray) -> Opening | None:
        kind1h = o[OBS["entrance_type"]]
        poly = o[OBS_WALL["opening_polygon"]][0] > 0.5
        if kind1h.sum() < 0.5 and not poly:
            return None
        kind = POLYGON if poly else (CYLINDER if kind1h[0] > 0.5 else RECTANGLE)
        nv = int(round(o[OBS_WALL["opening_vertex_count"]][0]))
        verts = o[OBS_WALL["opening_vertices"]][:2 * nv].reshape(nv, 2) if poly \
            else np.zeros((0, 2))
        half = tuple(0.5 * o[OBS["opening_size"]])
        thick = float(o[OBS["wall_thickness"]][0])
        normal, axis = o[OBS_WALL["wall_normal"]], o[OBS_WALL["wall_axis"]]
        return Opening(kind, half, verts.astype(float), thick, normal.astype(float),
                       axis.astype(float), self.env_cfg, self.prefer)

    def band(self, op: Opening) -> float:
        """Half-width of the band about the wall's mid-plane where the wall rows act."""
        return 0.5 * op.thickness + float(self.constants[PLANNER["band_extra"]][0])

    def references(self, o: np.ndarray, op: Opening | None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The plan's goal point and servo references for observation ``o`` (vehicle-relative,
        world axes) and the crossing point of its opening ``op`` (None when there is none or it
        is impassable): :func:`plan_references`."""
        goal = np.array(o[OBS["goal_offset"]], dtype=float)
        arms = np.full(4, math.pi / 4)
        if op is None:
            return goal, arms, None
        cross = np.zeros(3)
        passable = plan_references(goal.copy(), o[OBS["entrance_offset"]].astype(float),
                                   op.record, self.constants, goal, arms, cross)
        return goal, arms, (cross if passable else None)

    def params(self, o: np.ndarray) -> tuple[np.ndarray, Opening | None]:
        """``ps`` of observation ``o`` (already checked) and its opening."""
        cfg, v = self.cfg, self.env_cfg.vehicle
        ex = cfg.exact
        ps = np.zeros(NMPC_WALL_PARAMS.dim)
        ps[PW_NORMAL] = 1.0
        planes = _inactive_planes()
        op = self.opening(o)
        goal, arms, cross = self.references(o, op)
        ps[PW_GOAL:PW_GOAL + 3] = goal
        ps[PW_ARM:PW_ARM + 4] = arms
        if op is not None:
            centre = o[OBS["entrance_offset"]].astype(float)
            n = op.frame[:, 0]
            half_t = 0.5 * op.thickness
            ps[PW_NORMAL:PW_NORMAL + 3] = n
            ps[PW_CENTRE:PW_CENTRE + 3] = centre
            ps[PW_BAND] = self.band(op)
            if cross is not None:
                margin = float(ex["margin"]) + min(float(ex["margin_max"]),
                                                   float(ex["margin_room"]) * op.room)
                planes = wall_planes(op, centre, margin, v.prop_radius,
                                     int(ex["wall_corners"]))
                ps[PW_CROSS:PW_CROSS + 3] = cross
                ps[PW_DIR:PW_DIR + 3] = op.direction
                ps[PW_QC] = 1.0 if float(np.linalg.norm(cross)) <= cfg.weights["centre_radius"] \
                    else 0.0
            else:
                # every point stays in front of the wall (the goal: the hold point before it)
                base = 0
                for npts in SET_POINTS:
                    planes[base:base + 3] = n
                    planes[base + 3:base + 3 + npts] = n @ centre - half_t - float(ex["margin"])
                    base += PLANES * (3 + npts)
        ps[PW_PLANES:] = planes
        return ps, op


def _inactive_planes() -> np.ndarray:
    """NMPC_WALL_PARAMS' ``planes`` with every row left out."""
    out = []
    for npts in SET_POINTS:
        row = np.zeros(3 + npts)
        row[3:] = _INACTIVE
        out += [row] * PLANES
    return np.concatenate(out)


def standard_part(o: np.ndarray) -> np.ndarray:
    """The standard observation's entries of a wall observation."""
    return o[:OBS_DIM]
