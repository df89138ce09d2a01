"""Exact ray casting against the walls' solids and the ground: the layer every sensor reads.

Owns: the camera pose (the body's pose and a body-frame mount), the rays of a pinhole grid, and
the first hit of each ray. A wall's solid is the slab ``|xi| <= t/2`` along its normal minus the
opening's prism (a circle, a rectangle or a simple polygon in the wall's own axes u, v), exactly
the solid :mod:`morph_gym.collision` checks; the ground is the half-space ``z <= 0``. A ray either
enters a wall's slab outside the opening (the hit is on the front face), or inside it and then
hits the opening's inner face where it leaves the prism before it leaves the slab, or passes.

Rays are written ``origin + s (f + ry l + rz u)`` with ``f, l, u`` the camera's forward, left and
up axes (world), so ``s`` is the depth along the optical axis. No Gymnasium in here; imports only
the geometry's layouts.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from morph_gym.arms import body_to_world, quat_matrix
from morph_gym.entrances import (CYLINDER, E_A, E_B, E_FRAME, E_GENERAL, E_NV, E_T, E_TYPE, E_VY,
                                 E_VZ, E_X, MAX_VERTICES, RECTANGLE)
from morph_gym.layout import S_ATT, S_POS

__all__ = ["pinhole_rays", "camera_pose", "camera_pose_quat", "cast_rays", "focal_length"]

# |d . n| below this is a ray parallel to the wall (its slab interval is then all or nothing)
_PARALLEL = 1e-12


def focal_length(columns: int, fov_deg: float) -> float:
    """Focal length in pixels of a pinhole with ``columns`` pixels across ``fov_deg`` degrees."""
    return 0.5 * columns / math.tan(0.5 * math.radians(fov_deg))


def pinhole_rays(width: int, height: int, fov_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The rays ``(ry, rz)`` of a ``height x width`` pinhole grid, row-major (pixel ``(i, j)`` is
    entry ``i * width + j``): the centre ray of pixel ``(i, j)`` points along
    ``(1, -(j + 0.5 - W/2) / f, -(i + 0.5 - H/2) / f)`` in the camera frame (x the optical axis,
    y left, z up: image right is -y, image up is +z), ``f = (W/2) / tan(fov/2)``."""
    f = focal_length(width, fov_deg)
    j = np.arange(width, dtype=float)
    i = np.arange(height, dtype=float)
    ry = np.tile(-(j + 0.5 - 0.5 * width) / f, height)
    rz = np.repeat(-(i + 0.5 - 0.5 * height) / f, width)
    return ry, rz


@njit(cache=True)
def camera_pose(state, mount, origin, axes):
    """The camera's ``origin`` (3) and ``axes`` (3 x 3, rows forward, left, up; world) for a
    vehicle ``state`` (layout.STATE) and a body-frame ``mount`` (3): the body's rotation
    ``Ry(theta) Rx(phi)``, as the collision geometry turns."""
    phi, theta = state[S_ATT], state[S_ATT + 1]
    sphi, cphi, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    origin[0], origin[1], origin[2] = body_to_world(
        mount[0], mount[1], mount[2], state[S_POS], state[S_POS + 1], state[S_POS + 2],
        sphi, cphi, sth, cth)
    for r in range(3):
        axes[r, 0], axes[r, 1], axes[r, 2] = body_to_world(
            1.0 if r == 0 else 0.0, 1.0 if r == 1 else 0.0, 1.0 if r == 2 else 0.0,
            0.0, 0.0, 0.0, sphi, cphi, sth, cth)


@njit(cache=True)
def camera_pose_quat(state, quat, mount, origin, axes):
    """:func:`camera_pose` for a vehicle turned by the unit quaternion ``quat`` (x, y, z, w; body
    to world, yaw included: the rigid-body model's attitude) at ``state``'s position."""
    R = quat_matrix(quat[0], quat[1], quat[2], quat[3])
    for r in range(3):
        origin[r] = state[S_POS + r] + R[3 * r] * mount[0] + R[3 * r + 1] * mount[1] \
            + R[3 * r + 2] * mount[2]
        for c in range(3):
            axes[r, c] = R[3 * c + r]      # row r: the body's axis r in the world


@njit(cache=True)
def _wall_frame(e, frame):
    """Rows n, u, v of entrance row ``e``'s frame (the identity for an upright wall, whose packed
    row leaves the frame columns empty)."""
    if e[E_GENERAL] == 0.0:
        for r in range(3):
            for c in range(3):
                frame[r, c] = 1.0 if r == c else 0.0
        return
    for r in range(3):
        for c in range(3):
            frame[r, c] = e[E_FRAME + 3 * r + c]


@njit(cache=True)
def _slab(xi0, dxi, half):
    """``(s_in, s_out)`` of the ray ``xi0 + s dxi`` within ``|xi| <= half`` (``s_in > s_out``
    when it never is)."""
    if abs(dxi) < _PARALLEL:
        if abs(xi0) <= half:
            return -np.inf, np.inf
        return np.inf, -np.inf
    a = (-half - xi0) / dxi
    b = (half - xi0) / dxi
    return min(a, b), max(a, b)


@njit(cache=True)
def _circle_exit(u0, v0, du, dv, r):
    """Largest ``s`` with ``|(u0 + s du, v0 + s dv)| = r`` (where a ray inside leaves the
    circle), ``inf`` for a ray along the axis."""
    qa = du * du + dv * dv
    if qa <= 0.0:
        return np.inf
    qb = u0 * du + v0 * dv
    qc = u0 * u0 + v0 * v0 - r * r
    sq = math.sqrt(max(qb * qb - qa * qc, 0.0))
    if qb <= 0.0:
        return (sq - qb) / qa
    return qc / (-qb - sq)         # the same root, without cancellation


@njit(cache=True)
def _box_exit(u0, du, a):
    """Where ``u0 + s du`` leaves ``|u| <= a`` going forward (``inf`` if it never moves)."""
    if du > 0.0:
        return (a - u0) / du
    if du < 0.0:
        return (-a - u0) / du
    return np.inf


@njit(cache=True)
def _polygon_edges(e, nv, u0, v0, edges):
    """Per vertex ``i`` of polygon ``e``, what every ray of a frame shares: the vertex relative
    to the camera's in-plane position ``(wy, wz)``, and for the edge from vertex ``i - 1`` to
    ``i`` its vector ``(ey, ez)`` and ``wy ez - wz ey`` (with the edge's start)."""
    j = nv - 1
    for i in range(nv):
        ay, az = e[E_VY + j], e[E_VZ + j]
        ey, ez = e[E_VY + i] - ay, e[E_VZ + i] - az
        edges[i, 0], edges[i, 1] = e[E_VY + i] - u0, e[E_VZ + i] - v0
        edges[i, 2], edges[i, 3] = ey, ez
        edges[i, 4] = (ay - u0) * ez - (az - v0) * ey
        j = i


@njit(cache=True)
def _polygon_crossings(du, dv, s_from, edges, nv):
    """``(inside, s_exit)`` for the ray's in-plane line ``(u0, v0) + s (du, dv)`` at
    ``s_from``: the crossing number of the half-line beyond ``s_from`` (odd: the point is inside;
    an edge counts when its ends lie on opposite sides, half-open, so a vertex on the line counts
    once) and the nearest crossing beyond it. A ray along the wall's normal (no in-plane motion)
    never leaves: its point is tested along +u instead."""
    if abs(du) + abs(dv) < _PARALLEL:
        return _polygon_crossings(1.0, 0.0, s_from * 0.0, edges, nv)[0], np.inf
    inside = False
    best = np.inf
    prev = du * edges[nv - 1, 1] - dv * edges[nv - 1, 0] > 0.0
    for i in range(nv):
        side = du * edges[i, 1] - dv * edges[i, 0] > 0.0
        if side != prev:
            s = edges[i, 4] / (du * edges[i, 3] - dv * edges[i, 2])
            if s > s_from:
                inside = not inside
                if s < best:
                    best = s
        prev = side
    return inside, best


@njit(cache=True, fastmath={"contract", "nsz", "arcp"})
def _enter(n, a, b, c, xi0, u0, v0, half, ha, hb, round_, ry, rz, best, flag):
    """Pass 1 over every ray of one wall, branch-free (it vectorises): where the ray enters the
    slab before its current hit, the front face if the entry point is outside the opening's
    bounding shape (``round_``: the circle of radius ``ha``; else the box ``ha x hb``), else a
    flag for :func:`_exit`. ``a, b, c``: the direction's components along n, u, v per unit of
    (forward, ry, rz)."""
    for p in range(n):
        dxi = a[0] + ry[p] * a[1] + rz[p] * a[2]
        dxi = dxi if abs(dxi) > _PARALLEL else _PARALLEL
        inv = 1.0 / dxi
        t1 = (-half - xi0) * inv
        t2 = (half - xi0) * inv
        s_in = max(min(t1, t2), 0.0)
        s_out = max(t1, t2)
        u = u0 + s_in * (b[0] + ry[p] * b[1] + rz[p] * b[2])
        v = v0 + s_in * (c[0] + ry[p] * c[1] + rz[p] * c[2])
        if round_:
            inside = u * u + v * v < ha * ha
        else:
            inside = (abs(u) < ha) & (abs(v) < hb)
        live = (s_out >= s_in) & (s_in < best[p])
        best[p] = s_in if live & (~inside) else best[p]
        flag[p] = live & inside


@njit(cache=True)
def _exit(n, a, b, c, xi0, u0, v0, half, e, kind, ry, rz, best, flag, todo, edges):
    """Pass 2 over the flagged rays of one wall (entering inside the opening's bounding shape),
    gathered into ``todo`` first: a polygon's front face where the entry point is outside the
    polygon itself, else the inner face where the ray leaves the opening's prism before it leaves
    the slab."""
    m = 0
    for p in range(n):
        todo[m] = p
        m += flag[p]
    ha, hb, nv = e[E_A], e[E_B], int(e[E_NV])
    if kind != CYLINDER and kind != RECTANGLE and m > 0:
        _polygon_edges(e, nv, u0, v0, edges)
    for q in range(m):
        p = todo[q]
        dxi = a[0] + ry[p] * a[1] + rz[p] * a[2]
        s_in, s_out = _slab(xi0, dxi, half)
        s_in = max(s_in, 0.0)
        du = b[0] + ry[p] * b[1] + rz[p] * b[2]
        dv = c[0] + ry[p] * c[1] + rz[p] * c[2]
        if kind == CYLINDER:
            s_exit = _circle_exit(u0, v0, du, dv, ha)
        elif kind == RECTANGLE:
            s_exit = min(_box_exit(u0, du, ha), _box_exit(v0, dv, hb))
        else:
            inside, s_exit = _polygon_crossings(du, dv, s_in, edges, nv)
            if not inside:
                best[p] = min(best[p], s_in)        # the front face, inside the bounding box
                continue
        if s_exit <= s_out and s_exit < best[p]:
            best[p] = s_exit


@njit(cache=True)
def cast_rays(origin, axes, ry, rz, ents, n_ent, best, flag, todo):
    """``best[p]`` = the depth ``s`` of ray ``p``'s first hit (``inf`` if it hits nothing) for
    the camera ``origin``/``axes`` (:func:`camera_pose`), rays ``ry, rz`` (:func:`pinhole_rays`),
    the packed walls ``ents[:n_ent]`` and the ground ``z = 0``; ``flag`` (uint8) and ``todo``
    (int64), one per ray, are scratch. A camera inside a solid sees it at depth 0."""
    n = ry.shape[0]
    oz = origin[2]
    f2, l2, u2 = axes[0, 2], axes[1, 2], axes[2, 2]
    for p in range(n):
        dz = f2 + ry[p] * l2 + rz[p] * u2
        best[p] = -oz / dz if (dz < 0.0 and oz > 0.0) else (0.0 if oz <= 0.0 else np.inf)
    frame = np.empty((3, 3))
    coef = np.empty((3, 3))          # direction along n, u, v = coef[r, 0] + ry coef[r, 1] + ...
    rel = np.empty(3)
    edges = np.empty((MAX_VERTICES, 8))
    for k in range(n_ent):
        e = ents[k]
        _wall_frame(e, frame)
        for c in range(3):
            rel[c] = origin[c] - e[E_X + c]
        xi0 = frame[0, 0] * rel[0] + frame[0, 1] * rel[1] + frame[0, 2] * rel[2]
        u0 = frame[1, 0] * rel[0] + frame[1, 1] * rel[1] + frame[1, 2] * rel[2]
        v0 = frame[2, 0] * rel[0] + frame[2, 1] * rel[1] + frame[2, 2] * rel[2]
        for r in range(3):
            for q in range(3):
                coef[r, q] = (frame[r, 0] * axes[q, 0] + frame[r, 1] * axes[q, 1]
                              + frame[r, 2] * axes[q, 2])
        half = 0.5 * e[E_T]
        kind = e[E_TYPE]
        _enter(n, coef[0], coef[1], coef[2], xi0, u0, v0, half, e[E_A], e[E_B],
               kind == CYLINDER, ry, rz, best, flag)
        _exit(n, coef[0], coef[1], coef[2], xi0, u0, v0, half, e, kind, ry, rz, best, flag, todo,
              edges)
