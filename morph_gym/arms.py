"""Arm kinematics and the vehicle's shape in the world (docs/model.md, sections 2 and 5).

Servo angles ``ths_i`` in [0, pi/2]; pi/4 on every arm is the X configuration, pi/2 the H one.
Drawing frame of the paper: +y is the vehicle's front (arms 1 and 4), +x its right. The drawing's +y
maps to world +x and its +x to world -y (z up), then roll and pitch rotate the body:
``R = Ry(theta) Rx(phi)``, which makes the thrust axis ``R e3`` match the dynamics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from morph_gym.dynamics import P_ARM, P_H, P_L, P_PROP, P_W
from morph_gym.params import VehicleParams

__all__ = ["X_ANGLE", "H_ANGLE", "arm_tips", "lateral_widths", "body_to_world", "rotated_points", "quat_matrix",
           "vehicle_points", "vehicle_reach", "max_reach", "vehicle_widths", "SEGMENTS",
           "N_POINTS", "N_SEGMENTS", "N_BOX_EDGES", "ARM_POINT0"]

X_ANGLE = math.pi / 4
H_ANGLE = math.pi / 2
N_BOX_EDGES = 12
N_SEGMENTS = N_BOX_EDGES + 4


def arm_tips(ths, w, l, a):
    """Arm tip positions ``(x, y)`` in the paper's drawing frame, arms 1..4.

    Works on floats, numpy arrays and CasADi symbols (the NMPC uses it for its width constraint).
    """
    t1, t2, t3, t4 = ths[0], ths[1], ths[2], ths[3]
    return (
        (-w - a * np.cos(t1), l + a * np.sin(t1)),
        (-w - a * np.cos(t2), -l - a * np.sin(t2)),
        (w + a * np.cos(t3), -l - a * np.sin(t3)),
        (w + a * np.cos(t4), l + a * np.sin(t4)),
    )


def lateral_widths(ths, w, l, a):
    """``(r_front, r_rear) = (|p_arm1 - p_arm4|, |p_arm2 - p_arm3|)``: the spans that must fit."""
    # written out rather than through arm_tips so that numba can compile it on its own
    c1, c2, c3, c4 = np.cos(ths[0]), np.cos(ths[1]), np.cos(ths[2]), np.cos(ths[3])
    s1, s2, s3, s4 = np.sin(ths[0]), np.sin(ths[1]), np.sin(ths[2]), np.sin(ths[3])
    r_front = np.sqrt((2 * w + a * (c1 + c4)) ** 2 + (a * (s1 - s4)) ** 2)
    r_rear = np.sqrt((2 * w + a * (c2 + c3)) ** 2 + (a * (s2 - s3)) ** 2)
    return r_front, r_rear


def vehicle_widths(ths, vehicle: VehicleParams) -> tuple[float, float]:
    """Front and rear span of a vehicle at servo angles ``ths`` (4 values), in metres."""
    ths = np.asarray(ths, dtype=float)
    if ths.shape != (4,):
        raise ValueError(f"ths: expected 4 servo angles, got shape {ths.shape}")
    rf, rr = lateral_widths(ths, vehicle.half_width, vehicle.half_length, vehicle.arm_length)
    return float(rf), float(rr)


_tips = njit(cache=True)(arm_tips)


@njit(cache=True)
def body_to_world(X, Y, Z, px, py, pz, sphi, cphi, sth, cth):
    """World point of body-frame coordinates ``(X, Y, Z)`` (x forward along the direction of
    travel, y left, z up): ``R = Ry(theta) Rx(phi)``, then the position ``(px, py, pz)``; the
    rotation of the collision geometry and of the onboard sensors."""
    wx = cth * X + sth * sphi * Y + sth * cphi * Z
    wy = cphi * Y - sphi * Z
    wz = -sth * X + cth * sphi * Y + cth * cphi * Z
    return px + wx, py + wy, pz + wz


@njit(cache=True)
def quat_matrix(qx, qy, qz, qw):
    """The rotation matrix of a unit quaternion (x, y, z, w), row by row (nine numbers)."""
    return (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qz * qw), 2 * (qx * qz + qy * qw),
            2 * (qx * qy + qz * qw), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qx * qw),
            2 * (qx * qz - qy * qw), 2 * (qy * qz + qx * qw), 1 - 2 * (qx * qx + qy * qy))


def _segment_table() -> np.ndarray:
    pairs = []
    for i in range(8):
        for bit in (1, 2, 4):
            if not i & bit:
                pairs.append((i, i | bit))
    pairs += [(8 + m, 12 + m) for m in range(4)]
    return np.array(pairs, dtype=np.int64)


# The vehicle as 16 points: 8 body-box corners (bit 0: +x, bit 1: +y, bit 2: +z in the drawing
# frame), 4 arm roots (servo axes at the body corners, z = 0) and 4 arm tips; and 16 segments as
# pairs of point indices: the box's 12 edges, then the 4 arms (root -> tip).
N_POINTS = 16
SEGMENTS = _segment_table()
ARM_POINT0 = 8


@njit(cache=True)
def vehicle_points(px, py, pz, phi, theta, arms, p, out):
    """Fill ``out`` (16 x 3) with the vehicle's points in the world (see ``SEGMENTS``), the body
    turned by ``R = Ry(theta) Rx(phi)``."""
    sphi, cphi, sth, cth = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    rotated_points(px, py, pz, cth, sth * sphi, sth * cphi, 0.0, cphi, -sphi, -sth, cth * sphi,
                   cth * cphi, arms, p, out)


@njit(cache=True)
def rotated_points(px, py, pz, r00, r01, r02, r10, r11, r12, r20, r21, r22, arms, p, out):
    """Fill ``out`` (16 x 3) with the vehicle's points in the world, the body turned by the
    rotation matrix ``r`` (body x forward, y left, z up, to world) about its box's centre
    ``(px, py, pz)``: any attitude, yaw included."""
    w, l, h, a = p[P_W], p[P_L], p[P_H], p[P_ARM]
    tips = _tips(arms, w, l, a)
    roots = ((-w, l), (-w, -l), (w, -l), (w, l))
    for i in range(N_POINTS):
        if i < 8:
            bx = w if i & 1 else -w
            by = l if i & 2 else -l
            bz = h if i & 4 else -h
        elif i < 12:
            bx, by, bz = roots[i - 8][0], roots[i - 8][1], 0.0
        else:
            bx, by, bz = tips[i - 12][0], tips[i - 12][1], 0.0
        # drawing (bx, by, bz) -> body frame (by, -bx, bz) -> world
        X, Y, Z = by, -bx, bz
        out[i, 0] = px + (r00 * X + r01 * Y + r02 * Z)
        out[i, 1] = py + (r10 * X + r11 * Y + r12 * Z)
        out[i, 2] = pz + (r20 * X + r21 * Y + r22 * Z)


@njit(cache=True)
def vehicle_reach(arms, p):
    """Largest distance of any vehicle point from the centre (rotation-invariant)."""
    w, l, h, a = p[P_W], p[P_L], p[P_H], p[P_ARM]
    r = np.sqrt(w * w + l * l + h * h)
    for m in range(4):
        r = max(r, np.sqrt((w + a * np.cos(arms[m])) ** 2 + (l + a * np.sin(arms[m])) ** 2)
                + p[P_PROP])
    return r


@njit(cache=True)
def max_reach(p):
    """A bound on :func:`vehicle_reach` over every servo angle (tip <= root + arm)."""
    w, l, h = p[P_W], p[P_L], p[P_H]
    return max(np.sqrt(w * w + l * l + h * h), np.sqrt(w * w + l * l) + p[P_ARM] + p[P_PROP])
