"""Honest collision checking: the vehicle's real shape against the solid part of every wall.

The vehicle is 16 segments (the body box's 12 edges and the 4 arms, at the actual roll, pitch and
servo angles; arms are capsules of the propeller radius). A wall's solid is the slab
``x in [x0, x1]`` times the complement of its opening in the y-z plane. Its signed distance is
exact for a point (product of an interval and a 2-D set); a segment touches the solid iff one of the
two end points of its part inside the slab lies outside the (convex) opening, so evaluating the
distance at the segments' end points, and the opening margin where segments cross a wall face,
gives the collision decision exactly (negative iff some part of the vehicle is inside a solid) and
the clearance at the vertices and face crossings (exact where the nearest feature is one of them).

Continuity in time: between two control samples the pose is interpolated (cubic Hermite position
from both velocities, linear attitude and servo angles) and sampled so finely that no vehicle point
moves more than ``substep_fraction`` of the thinnest nearby wall per sub-step; no speed can skip a
wall. Far from every wall a single end-pose check is done. None of this depends on any controller.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from morph_gym.arms import (ARM_POINT0, N_BOX_EDGES, N_POINTS, N_SEGMENTS, SEGMENTS,
                            max_reach, vehicle_points, vehicle_reach)
from morph_gym.dynamics import P_PROP
from morph_gym.entrances import CYLINDER, E_A, E_B, E_T, E_TYPE, E_X, E_Y, E_Z

__all__ = ["opening_margin", "point_clearance", "pose_clearance", "sweep_clearance",
           "vehicle_clearance"]


@njit(cache=True)
def opening_margin(y, z, e):
    """Signed distance in the y-z plane from ``(y, z)`` to the rim, positive inside the opening."""
    dy = abs(y - e[E_Y])
    dz = abs(z - e[E_Z])
    if e[E_TYPE] == CYLINDER:
        return e[E_A] - math.sqrt(dy * dy + dz * dz)
    oy = dy - e[E_A]
    oz = dz - e[E_B]
    if oy <= 0.0 and oz <= 0.0:
        return -max(oy, oz)
    oy = max(oy, 0.0)
    oz = max(oz, 0.0)
    return -math.sqrt(oy * oy + oz * oz)


@njit(cache=True)
def point_clearance(x, y, z, e):
    """Exact signed distance from a point to the wall's solid (negative inside the solid)."""
    half = 0.5 * e[E_T]
    a = abs(x - e[E_X]) - half          # slab: > 0 outside
    b = opening_margin(y, z, e)         # complement of the opening: > 0 outside (in the hole)
    if a <= 0.0 and b <= 0.0:
        return max(a, b)
    a = max(a, 0.0)
    b = max(b, 0.0)
    return math.sqrt(a * a + b * b)


@njit(cache=True)
def _wall_clearance(pts, prop, e):
    """Signed clearance of the vehicle's points and segments to one wall's solid."""
    best = np.inf
    for i in range(N_POINTS):
        r = prop if i >= ARM_POINT0 else 0.0
        best = min(best, point_clearance(pts[i, 0], pts[i, 1], pts[i, 2], e) - r)
    half = 0.5 * e[E_T]
    x0 = e[E_X] - half
    x1 = e[E_X] + half
    for m in range(N_SEGMENTS):
        ia = SEGMENTS[m, 0]
        ib = SEGMENTS[m, 1]
        xa = pts[ia, 0]
        xb = pts[ib, 0]
        if (xa < x0 and xb < x0) or (xa > x1 and xb > x1):
            continue                      # entirely in front of or behind the slab
        if x0 <= xa <= x1 and x0 <= xb <= x1:
            continue                      # inside it: its end points are already counted
        r = prop if m >= N_BOX_EDGES else 0.0
        dx = xb - xa
        for xf in (x0, x1):               # where the segment crosses a face of the wall
            t = (xf - xa) / dx
            if 0.0 <= t <= 1.0:
                # on the face the distance to the solid is the y-z margin alone; where it is
                # negative the segment enters the solid through the face (a collision)
                c = opening_margin(pts[ia, 1] + t * (pts[ib, 1] - pts[ia, 1]),
                                   pts[ia, 2] + t * (pts[ib, 2] - pts[ia, 2]), e) - r
                best = min(best, c)
    return best


@njit(cache=True)
def pose_clearance(pts, prop, ents, n_ent, cx, reach):
    """Smallest signed distance of the vehicle (points ``pts``, centre x ``cx``, every point within
    ``reach`` of the centre) to any wall's solid; ``inf`` with no walls."""
    best = np.inf
    for k in range(n_ent):
        e = ents[k]
        if max(abs(cx - e[E_X]) - 0.5 * e[E_T], 0.0) - reach >= best:
            continue                      # this wall cannot be the nearest
        best = min(best, _wall_clearance(pts, prop, e))
    return best


@njit(cache=True)
def _lowest_z(pts, prop):
    z = np.inf
    for i in range(N_POINTS):
        z = min(z, pts[i, 2] - (prop if i >= ARM_POINT0 else 0.0))
    return z


@njit(cache=True)
def _widths(pts, prop, out):
    # rotations keep distances: the tips' world distance is the paper's r_front / r_rear
    t1, t2, t3, t4 = ARM_POINT0 + 4, ARM_POINT0 + 5, ARM_POINT0 + 6, ARM_POINT0 + 7
    f = 0.0
    r = 0.0
    for c in range(3):
        f += (pts[t1, c] - pts[t4, c]) ** 2
        r += (pts[t2, c] - pts[t3, c]) ** 2
    out[3] = math.sqrt(f) + 2.0 * prop
    out[4] = math.sqrt(r) + 2.0 * prop


@njit(cache=True)
def sweep_clearance(s0, s1, dt, p, ents, n_ent, fraction, max_sub, pts0, pts1, out):
    """Check the motion from state ``s0`` to ``s1`` (12-vectors: p, v, phi, theta, 4 arms).

    ``pts0``/``pts1`` are scratch (16 x 3); ``pts1`` holds the end pose's points on return.
    Writes ``out = [min clearance, lowest point z, sub-steps used, r_front, r_rear]`` (the widths
    at the end pose, propellers included).
    """
    prop = p[P_PROP]
    vehicle_points(s1[0], s1[1], s1[2], s1[6], s1[7], s1[8:12], p, pts1)
    reach = max_reach(p)
    # the Hermite path overshoots its end points by at most |v| dt / 4 along x
    slack = 0.25 * dt * max(abs(s0[3]), abs(s1[3])) + 1e-3
    xlo = min(s0[0], s1[0]) - reach - slack
    xhi = max(s0[0], s1[0]) + reach + slack
    thin = np.inf
    for k in range(n_ent):
        half = 0.5 * ents[k, E_T]
        if ents[k, E_X] + half >= xlo and ents[k, E_X] - half <= xhi:
            thin = min(thin, ents[k, E_T])
    if thin == np.inf:                    # no wall within reach: the end pose says it all
        out[0] = pose_clearance(pts1, prop, ents, n_ent, s1[0], reach)
        out[1] = _lowest_z(pts1, prop)
        out[2] = 1.0
        _widths(pts1, prop, out)
        return
    vehicle_points(s0[0], s0[1], s0[2], s0[6], s0[7], s0[8:12], p, pts0)
    disp = 0.0
    for i in range(N_POINTS):
        dx = pts1[i, 0] - pts0[i, 0]
        dy = pts1[i, 1] - pts0[i, 1]
        dz = pts1[i, 2] - pts0[i, 2]
        disp = max(disp, math.sqrt(dx * dx + dy * dy + dz * dz))
    n = int(math.ceil((disp + slack) / (fraction * thin)))
    n = max(1, min(n, max_sub))
    best = np.inf
    low = np.inf
    arms = np.empty(4)
    for j in range(1, n + 1):
        s = j / n
        if j == n:
            pts = pts1
            cx = s1[0]
        else:
            s2, s3 = s * s, s * s * s
            h00 = 2 * s3 - 3 * s2 + 1
            h10 = s3 - 2 * s2 + s
            h01 = -2 * s3 + 3 * s2
            h11 = s3 - s2
            cx = h00 * s0[0] + h10 * dt * s0[3] + h01 * s1[0] + h11 * dt * s1[3]
            cy = h00 * s0[1] + h10 * dt * s0[4] + h01 * s1[1] + h11 * dt * s1[4]
            cz = h00 * s0[2] + h10 * dt * s0[5] + h01 * s1[2] + h11 * dt * s1[5]
            phi = s0[6] + s * (s1[6] - s0[6])
            theta = s0[7] + s * (s1[7] - s0[7])
            for i in range(4):
                arms[i] = s0[8 + i] + s * (s1[8 + i] - s0[8 + i])
            vehicle_points(cx, cy, cz, phi, theta, arms, p, pts0)
            pts = pts0
        best = min(best, pose_clearance(pts, prop, ents, n_ent, cx, reach))
        low = min(low, _lowest_z(pts, prop))
    out[0] = best
    out[1] = low
    out[2] = float(n)
    _widths(pts1, prop, out)


def vehicle_clearance(position, phi, theta, arms, vehicle_vec: np.ndarray, ents: np.ndarray
                      ) -> float:
    """Signed clearance (m) of one pose against packed entrances; a convenience for tests/tools."""
    pts = np.empty((N_POINTS, 3))
    arms = np.asarray(arms, dtype=float)
    vehicle_points(float(position[0]), float(position[1]), float(position[2]), float(phi),
                   float(theta), arms, vehicle_vec, pts)
    ents = np.ascontiguousarray(np.atleast_2d(ents), dtype=float)
    return float(pose_clearance(pts, vehicle_vec[P_PROP], ents, len(ents), float(position[0]),
                                vehicle_reach(arms, vehicle_vec)))
