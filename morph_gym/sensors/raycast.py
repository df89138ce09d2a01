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

from morph_gym.arms import body_to_world
from morph_gym.entrances import (CYLINDER, E_A, E_B, E_FRAME, E_GENERAL, E_NV, E_T, E_TYPE, E_VY,
                                 E_VZ, E_X, RECTANGLE)
from morph_gym.layout import S_ATT, S_POS

__all__ = ["pinhole_rays", "camera_pose", "cast_rays", "focal_length"]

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
def _in_polygon(y, z, e, nv):
    inside = False
    j = nv - 1
    for i in range(nv):
        yi, zi = e[E_VY + i], e[E_VZ + i]
        yj, zj = e[E_VY + j], e[E_VZ + j]
        if (zi > z) != (zj > z):
            if y < yi + (z - zi) * (yj - yi) / (zj - zi):
                inside = not inside
        j = i
    return inside


@njit(cache=True)
def _polygon_exit(u0, v0, du, dv, s_from, e, nv):
    """Smallest ``s > s_from`` at which ``(u0 + s du, v0 + s dv)`` crosses an edge of polygon
    ``e`` (``inf`` if none)."""
    best = np.inf
    j = nv - 1
    for i in range(nv):
        ay, az = e[E_VY + j], e[E_VZ + j]
        ey, ez = e[E_VY + i] - ay, e[E_VZ + i] - az
        den = du * ez - dv * ey
        if den != 0.0:
            wy, wz = ay - u0, az - v0
            s = (wy * ez - wz * ey) / den
            t = (wy * dv - wz * du) / den
            if s > s_from and 0.0 <= t <= 1.0 and s < best:
                best = s
        j = i
    return best


@njit(cache=True)
def cast_rays(origin, axes, ry, rz, ents, n_ent, best):
    """``best[p]`` = the depth ``s`` of ray ``p``'s first hit (``inf`` if it hits nothing) for
    the camera ``origin``/``axes`` (:func:`camera_pose`), rays ``ry, rz`` (:func:`pinhole_rays`),
    the packed walls ``ents[:n_ent]`` and the ground ``z = 0``."""
    n = ry.shape[0]
    oz = origin[2]
    f2, l2, u2 = axes[0, 2], axes[1, 2], axes[2, 2]
    for p in range(n):
        dz = f2 + ry[p] * l2 + rz[p] * u2
        best[p] = -oz / dz if (dz < 0.0 and oz > 0.0) else (0.0 if oz <= 0.0 else np.inf)
    frame = np.empty((3, 3))
    coef = np.empty((3, 3))          # direction along n, u, v = coef[., 0] + ry coef[., 1] + ...
    rel = np.empty(3)
    for k in range(n_ent):
        e = ents[k]
        _wall_frame(e, frame)
        for c in range(3):
            rel[c] = origin[c] - e[E_X + c]
        xi0 = frame[0, 0] * rel[0] + frame[0, 1] * rel[1] + frame[0, 2] * rel[2]
        u0 = frame[1, 0] * rel[0] + frame[1, 1] * rel[1] + frame[1, 2] * rel[2]
        v0 = frame[2, 0] * rel[0] + frame[2, 1] * rel[1] + frame[2, 2] * rel[2]
        for r in range(3):
            for a in range(3):
                coef[r, a] = (frame[r, 0] * axes[a, 0] + frame[r, 1] * axes[a, 1]
                              + frame[r, 2] * axes[a, 2])
        half = 0.5 * e[E_T]
        kind = e[E_TYPE]
        ha, hb = e[E_A], e[E_B]
        nv = int(e[E_NV])
        for p in range(n):
            dxi = coef[0, 0] + ry[p] * coef[0, 1] + rz[p] * coef[0, 2]
            s_in, s_out = _slab(xi0, dxi, half)
            s_in = max(s_in, 0.0)
            if s_out < s_in or s_in >= best[p]:
                continue
            du = coef[1, 0] + ry[p] * coef[1, 1] + rz[p] * coef[1, 2]
            dv = coef[2, 0] + ry[p] * coef[2, 1] + rz[p] * coef[2, 2]
            u_in = u0 + s_in * du
            v_in = v0 + s_in * dv
            if kind == CYLINDER:
                inside = u_in * u_in + v_in * v_in < ha * ha
                s_exit = _circle_exit(u0, v0, du, dv, ha) if inside else 0.0
            elif kind == RECTANGLE:
                inside = abs(u_in) < ha and abs(v_in) < hb
                s_exit = min(_box_exit(u0, du, ha), _box_exit(v0, dv, hb)) if inside else 0.0
            else:
                inside = abs(u_in) < ha and abs(v_in) < hb and _in_polygon(u_in, v_in, e, nv)
                s_exit = _polygon_exit(u0, v0, du, dv, s_in, e, nv) if inside else 0.0
            if not inside:
                best[p] = s_in                      # the front face (or the camera is in it)
            elif s_exit <= s_out and s_exit < best[p]:
                best[p] = s_exit                    # the opening's inner face
