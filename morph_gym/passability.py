"""Passability of an opening from its geometry: a documented search (docs/model.md, section 6.2).

An opening is **passable** when a reachable configuration fits through it: servo angles within
``limits.arm_range``, roll and pitch within ``limits.roll_max`` / ``pitch_max``, any offset, the
vehicle translating straight through the wall along a direction ``d`` while keeping its shape.
In the wall's frame (:func:`morph_gym.polygon.wall_frame`) write ``d = n + a u + b v``. A vehicle
point ``q`` (local ``(xi, eta, zeta)``) then crosses the wall's mid-plane at its *shadow*
``(eta - a xi, zeta - b xi)`` and, while inside the slab ``|xi| <= t/2``, stays within
``t/2 |(a, b)|`` of it along ``(a, b)``: the depth of a tilted slab. The vehicle passes without
contact exactly when the shadows of its parts, each widened by that smear, lie in the opening.

The parts are convex: the body box (its 8 corners) and the 4 arms (root and tip; capsules of the
propeller radius). The opening is covered by convex pieces (:func:`morph_gym.polygon.
convex_cover`); a part fits when it lies in one piece. Given an assignment of parts to pieces and a
shape, the largest scale ``lambda`` at which the shape (about the vehicle's centre, propellers and
smear included) still fits at some offset is an exact small linear program, solved by bisection on
``lambda`` over half-plane intersections in the offset plane (:func:`_best_scale`). The search
over shapes:

- directions ``d``: from the normal ``n`` to the world's ``x`` axis in ``N_DIRECTIONS`` steps;
- attitudes: level, and roll or pitch at their limits (``N_ATTITUDES``);
- servo angles on a grid of ``N_ANGLES`` values over the arm range, starting from every
  symmetric configuration (all four equal) with every piece for the body, then improving one arm
  at a time (angle and piece) at the current offset and re-solving, while ``lambda`` grows
  (block-coordinate ascent, at most ``ASCENT_ROUNDS`` rounds); a body piece, direction and
  attitude whose body alone fits no better than the best symmetric configuration so far is
  skipped (arms only shrink the scale).

The result is the **clearance ratio**: the best ``lambda`` found (the opening's room over what the
best configuration needs; scaling the opening by ``s`` scales it by ``s`` exactly). The opening is
passable when it exceeds 1. A found configuration is a witness (it fits, so the label "passable"
is never wrong about the geometry); a configuration outside the grid or a fit that is not in one
piece per part is not searched, so the label "impassable" means that none of those fits.
Upright cylinders and rectangles keep their closed forms (:func:`morph_gym.entrances.
opening_ratio`), which this search reproduces.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from morph_gym.arms import vehicle_points
from morph_gym.dynamics import P_PROP
from morph_gym.polygon import MAX_HALFPLANES, MAX_PIECES, convex_cover

__all__ = ["search_opening", "opening_polygon", "clip_polygon", "witness_room", "prop_support",
           "N_DIRECTIONS", "N_ATTITUDES", "N_ANGLES", "ASCENT_ROUNDS", "W_RATIO", "W_SYMMETRIC",
           "W_A", "W_B", "W_ROLL", "W_PITCH",
           "W_ARMS", "W_OFFSET", "W_BODY_PIECE", "W_ARM_PIECES", "N_WITNESS", "CIRCLE_SIDES"]

N_DIRECTIONS = 4
N_ATTITUDES = 5
N_ANGLES = 9
ASCENT_ROUNDS = 3
CIRCLE_SIDES = 32          # a tilted circle is searched as its inscribed regular polygon
_BISECT = 26
_BIG = 50.0

# The witness vector: best ratio, best ratio of a symmetric configuration, the direction (a, b),
# attitude, servo angles, offset (eta, zeta) of the centre's shadow, the pieces of body and arms.
(W_RATIO, W_SYMMETRIC, W_A, W_B, W_ROLL, W_PITCH, W_ARMS, W_OFFSET, W_BODY_PIECE,
 W_ARM_PIECES) = (0, 1, 2, 3, 4, 5, 6, 10, 12, 13)
N_WITNESS = 17


@njit(cache=True)
def opening_polygon(kind, half_a, half_b, vy, vz, nv, out_y, out_z):
    """The opening as a polygon in its local frame: a polygon's own vertices, a rectangle's
    corners, or the regular ``CIRCLE_SIDES``-gon inscribed in a circle; returns the count."""
    if kind == 0:
        for k in range(CIRCLE_SIDES):
            ang = 2.0 * math.pi * k / CIRCLE_SIDES
            out_y[k], out_z[k] = half_a * math.cos(ang), half_a * math.sin(ang)
        return CIRCLE_SIDES
    if kind == 1:
        out_y[0], out_z[0] = -half_a, -half_b
        out_y[1], out_z[1] = half_a, -half_b
        out_y[2], out_z[2] = half_a, half_b
        out_y[3], out_z[3] = -half_a, half_b
        return 4
    for k in range(nv):
        out_y[k], out_z[k] = vy[k], vz[k]
    return nv


@njit(cache=True)
def clip_polygon(py, pz, m, a, b, c, qy, qz):
    """Clip the convex polygon ``py, pz`` (m vertices) by ``a y + b z <= c`` into ``qy, qz``."""
    k = 0
    if m == 0:
        return 0
    f0 = a * py[0] + b * pz[0] - c
    fj = f0
    for i in range(m):
        j = i + 1 if i + 1 < m else 0
        fi = fj                                   # each vertex's value once
        fj = f0 if j == 0 else a * py[j] + b * pz[j] - c
        if fi <= 0.0:
            qy[k], qz[k] = py[i], pz[i]
            k += 1
        if (fi < 0.0 < fj) or (fj < 0.0 < fi):
            s = fi / (fi - fj)
            qy[k], qz[k] = py[i] + s * (py[j] - py[i]), pz[i] + s * (pz[j] - pz[i])
            k += 1
    return k


@njit(cache=True)
def _feasible(rows, nrows, lam, work, out_t):
    """Whether some offset ``t`` satisfies ``a t_y + b t_z <= c - lam M`` for every row
    ``(a, b, c, M)``; the centroid of the feasible polygon into ``out_t``."""
    py, pz, qy, qz = work[0], work[1], work[2], work[3]
    py[0], pz[0] = -_BIG, -_BIG
    py[1], pz[1] = _BIG, -_BIG
    py[2], pz[2] = _BIG, _BIG
    py[3], pz[3] = -_BIG, _BIG
    m = 4
    for r in range(nrows):
        m = clip_polygon(py, pz, m, rows[r, 0], rows[r, 1], rows[r, 2] - lam * rows[r, 3], qy, qz)
        if m == 0:
            return False
        py, pz, qy, qz = qy, qz, py, pz           # the clipped polygon is the next input
    sy = 0.0
    sz = 0.0
    for i in range(m):
        sy += py[i]
        sz += pz[i]
    out_t[0], out_t[1] = sy / m, sz / m
    return True


@njit(cache=True)
def _best_scale(rows, nrows, work, out_t):
    """The largest ``lambda`` (bisection) with a feasible offset, and that offset; -1 if even
    ``lambda = 0`` is infeasible (the parts' pieces do not overlap)."""
    t = np.empty(2)
    if not _feasible(rows, nrows, 0.0, work, t):
        return -1.0
    out_t[0], out_t[1] = t[0], t[1]
    lo, hi = 0.0, 1.0
    while _feasible(rows, nrows, hi, work, t):
        lo = hi
        out_t[0], out_t[1] = t[0], t[1]
        hi *= 2.0
        if hi > 1e4:
            return lo
    for _ in range(_BISECT):
        mid = 0.5 * (lo + hi)
        if _feasible(rows, nrows, mid, work, t):
            lo = mid
            out_t[0], out_t[1] = t[0], t[1]
        else:
            hi = mid
    return lo


@njit(cache=True)
def _support(hp, pts, npts, extra):
    """``max_k (a, b) . pts[k] + extra`` for the half-plane ``hp = (a, b, c)``."""
    m = -np.inf
    for k in range(npts):
        m = max(m, hp[0] * pts[k, 0] + hp[1] * pts[k, 1])
    return m + extra


@njit(cache=True)
def prop_support(hp, prop, a, b):
    """Support of a propeller ball's shadow along ``d = n + a u + b v`` in the direction of the
    unit half-plane normal ``hp[:2]``: the ball projects to an ellipse stretched along (a, b)."""
    return prop * math.sqrt(1.0 + (hp[0] * a + hp[1] * b) ** 2)


@njit(cache=True)
def _rows(hp, nhp, body, arm_pts, arm_angle, body_piece, arm_piece, prop, a, b, rows):
    """LP rows ``(a, b, c, M)`` of an assignment: the body's 16 points in its piece, each arm's
    4 points (and the propeller radius) in the arm's piece."""
    n = 0
    for h in range(nhp[body_piece]):
        rows[n, 0:3] = hp[body_piece, h]
        rows[n, 3] = _support(hp[body_piece, h], body, body.shape[0], 0.0)
        n += 1
    for i in range(4):
        j = arm_piece[i]
        pts = arm_pts[i, arm_angle[i]]
        for h in range(nhp[j]):
            rows[n, 0:3] = hp[j, h]
            rows[n, 3] = _support(hp[j, h], pts, 4, prop_support(hp[j, h], prop, a, b))
            n += 1
    return n


@njit(cache=True)
def _arm_scale(hp, nhp, j, pts, prop, a, b, t):
    """Largest scale at which one arm's points fit piece ``j`` at offset ``t``."""
    lam = np.inf
    for h in range(nhp[j]):
        room = hp[j, h, 2] - hp[j, h, 0] * t[0] - hp[j, h, 1] * t[1]
        m = _support(hp[j, h], pts, 4, prop_support(hp[j, h], prop, a, b))
        if m > 0.0:
            lam = min(lam, room / m)
        elif room < 0.0:
            return -np.inf
    return lam


@njit(cache=True)
def _shadow(q, frame, a, b, half_t, out, k):
    """Shadow of the world offset ``q`` (3) along ``d = n + a u + b v``, +- the smear, into
    ``out[k]``, ``out[k + 1]``."""
    xi = q[0] * frame[0, 0] + q[1] * frame[1, 0] + q[2] * frame[2, 0]
    eta = q[0] * frame[0, 1] + q[1] * frame[1, 1] + q[2] * frame[2, 1]
    zeta = q[0] * frame[0, 2] + q[1] * frame[1, 2] + q[2] * frame[2, 2]
    sy, sz = eta - a * xi, zeta - b * xi
    out[k, 0], out[k, 1] = sy - half_t * a, sz - half_t * b
    out[k + 1, 0], out[k + 1, 1] = sy + half_t * a, sz + half_t * b


@njit(cache=True)
def search_opening(poly_y, poly_z, nv, thickness, frame, p, roll_max, pitch_max, arm_lo,
                   arm_hi, out, attitudes=N_ATTITUDES, directions=(1 << N_DIRECTIONS) - 1):
    """Run the search (module docstring) for the opening polygon ``poly_y, poly_z`` (local
    frame, ``nv`` vertices) in a wall of ``thickness`` with rotation ``frame``; the witness into
    ``out`` (``N_WITNESS``, see ``W_*``); returns the clearance ratio (0 if nothing fits).
    ``attitudes`` (the first so many: 1 is level only) and the bit mask ``directions`` (bit
    ``k``: ``kappa = k / 3``) narrow the search (the label uses all of them)."""
    hp = np.zeros((MAX_PIECES, MAX_HALFPLANES, 3))
    nhp = np.zeros(MAX_PIECES, dtype=np.int64)
    n_pieces = convex_cover(poly_y, poly_z, nv, hp, nhp)
    prop = p[P_PROP]
    half_t = 0.5 * thickness
    nx = frame[0, 0]
    ax, bx = frame[0, 1] / nx, frame[0, 2] / nx          # the world x axis as (a, b)
    angles = np.empty(N_ANGLES)
    for g in range(N_ANGLES):
        angles[g] = arm_lo + (arm_hi - arm_lo) * g / (N_ANGLES - 1)
    pts = np.empty((16, 3))
    arms = np.empty(4)
    body = np.empty((16, 2))
    arm_pts = np.empty((4, N_ANGLES, 4, 2))
    rows = np.empty((5 * MAX_HALFPLANES, 4))
    work = np.empty((4, 5 * MAX_HALFPLANES + 8))
    t = np.empty(2)
    t_new = np.empty(2)
    arm_angle = np.zeros(4, dtype=np.int64)
    arm_piece = np.zeros(4, dtype=np.int64)
    best_angle = np.zeros(4, dtype=np.int64)
    best_piece = np.zeros(4, dtype=np.int64)
    for c in range(N_WITNESS):
        out[c] = 0.0
    best = 0.0
    best_sym = 0.0
    upright = abs(ax) < 1e-12 and abs(bx) < 1e-12
    for di in range(N_DIRECTIONS):
        if upright and di > 0:
            break
        if not upright and (directions >> di) & 1 == 0:
            continue
        kappa = di / (N_DIRECTIONS - 1)
        a, b = kappa * ax, kappa * bx
        for ai in range(min(attitudes, N_ATTITUDES)):
            phi = (roll_max if ai == 1 else -roll_max if ai == 2 else 0.0)
            theta = (pitch_max if ai == 3 else -pitch_max if ai == 4 else 0.0)
            # body corners (independent of the arms), then every arm's root and tip per angle
            for g in range(N_ANGLES):
                for m in range(4):
                    arms[m] = angles[g]
                vehicle_points(0.0, 0.0, 0.0, phi, theta, arms, p, pts)
                if g == 0:
                    for c in range(8):
                        _shadow(pts[c], frame, a, b, half_t, body, 2 * c)
                for m in range(4):
                    _shadow(pts[8 + m], frame, a, b, half_t, arm_pts[m, g], 0)
                    _shadow(pts[12 + m], frame, a, b, half_t, arm_pts[m, g], 2)
            for jb in range(n_pieces):
                # the body alone bounds what any arms allow: skip what cannot beat the best
                nr = 0
                for h in range(nhp[jb]):
                    rows[nr, 0:3] = hp[jb, h]
                    rows[nr, 3] = _support(hp[jb, h], body, body.shape[0], 0.0)
                    nr += 1
                if _best_scale(rows, nr, work, t) <= best_sym:
                    continue
                for g0 in range(N_ANGLES):
                    for m in range(4):
                        arm_angle[m] = g0
                        arm_piece[m] = jb
                    nr = _rows(hp, nhp, body, arm_pts, arm_angle, jb, arm_piece, prop, a, b, rows)
                    lam = _best_scale(rows, nr, work, t)
                    if lam < 0.0:
                        continue
                    # symmetric first (pieces only), then every arm's angle too
                    for free_angles in (False, True):
                        for _ in range(ASCENT_ROUNDS):
                            for m in range(4):
                                top = -np.inf
                                for g in range(N_ANGLES):
                                    if not free_angles and g != g0:
                                        continue
                                    for j in range(n_pieces):
                                        sc = _arm_scale(hp, nhp, j, arm_pts[m, g], prop, a, b, t)
                                        if sc > top + 1e-12:
                                            top = sc
                                            best_angle[m] = g
                                            best_piece[m] = j
                            # the same assignment re-solved would give lam again: stop
                            same = True
                            for m in range(4):
                                same = same and best_angle[m] == arm_angle[m] \
                                    and best_piece[m] == arm_piece[m]
                            if same:
                                break
                            nr = _rows(hp, nhp, body, arm_pts, best_angle, jb, best_piece, prop,
                                       a, b, rows)
                            lam_new = _best_scale(rows, nr, work, t_new)
                            if lam_new <= lam + 1e-9:
                                break
                            lam = lam_new
                            t[0], t[1] = t_new[0], t_new[1]
                            for m in range(4):
                                arm_angle[m] = best_angle[m]
                                arm_piece[m] = best_piece[m]
                        symmetric = True
                        for m in range(1, 4):
                            symmetric = symmetric and arm_angle[m] == arm_angle[0]
                        if symmetric:
                            best_sym = max(best_sym, lam)
                        if lam > best:
                            best = lam
                            out[W_A], out[W_B], out[W_ROLL], out[W_PITCH] = a, b, phi, theta
                            for m in range(4):
                                out[W_ARMS + m] = angles[arm_angle[m]]
                                out[W_ARM_PIECES + m] = arm_piece[m]
                            out[W_OFFSET], out[W_OFFSET + 1] = t[0], t[1]
                            out[W_BODY_PIECE] = jb
    out[W_RATIO] = best
    out[W_SYMMETRIC] = best_sym
    return best


@njit(cache=True)
def _part_points(frame, a, b, half_t, phi, theta, arms, p, body, arm_pts):
    """The smeared shadows of the body (16 points) and of each arm (4 points) of one shape."""
    pts = np.empty((16, 3))
    vehicle_points(0.0, 0.0, 0.0, phi, theta, arms, p, pts)
    for c in range(8):
        _shadow(pts[c], frame, a, b, half_t, body, 2 * c)
    for m in range(4):
        _shadow(pts[8 + m], frame, a, b, half_t, arm_pts[m], 0)
        _shadow(pts[12 + m], frame, a, b, half_t, arm_pts[m], 2)


@njit(cache=True)
def witness_room(poly_y, poly_z, nv, thickness, frame, p, witness, out_offset):
    """For the witness's shape at scale 1: the largest margin by which every piece of its
    assignment could shrink and the shape still fit, and the offset at the middle of the offsets
    that keep half of it (``out_offset``); -1 if the witness does not fit."""
    hp = np.zeros((MAX_PIECES, MAX_HALFPLANES, 3))
    nhp = np.zeros(MAX_PIECES, dtype=np.int64)
    convex_cover(poly_y, poly_z, nv, hp, nhp)
    a, b = witness[W_A], witness[W_B]
    arms = witness[W_ARMS:W_ARMS + 4].copy()
    body = np.empty((16, 2))
    arm_pts = np.empty((4, 4, 2))
    _part_points(frame, a, b, 0.5 * thickness, witness[W_ROLL], witness[W_PITCH], arms, p, body,
                 arm_pts)
    rows = np.empty((5 * MAX_HALFPLANES, 4))
    n = 0
    for i in range(5):
        j = int(witness[W_BODY_PIECE]) if i == 0 else int(witness[W_ARM_PIECES + i - 1])
        for h in range(nhp[j]):
            rows[n, 0:2] = hp[j, h, 0:2]
            if i == 0:
                m = _support(hp[j, h], body, 16, 0.0)
            else:
                m = _support(hp[j, h], arm_pts[i - 1], 4, prop_support(hp[j, h], p[P_PROP], a, b))
            rows[n, 2] = hp[j, h, 2] - m          # a . o <= c - M - delta: delta is the scale
            rows[n, 3] = 1.0
            n += 1
    work = np.empty((4, 5 * MAX_HALFPLANES + 8))
    t = np.empty(2)
    room = _best_scale(rows, n, work, t)
    if room < 0.0:
        return -1.0
    _feasible(rows, n, 0.5 * room, work, out_offset)
    return room
