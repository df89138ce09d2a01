"""The rigid-body morphing quadrotor: 6-DoF, mass properties that follow the arms, rotors, servos
and the onboard cascaded controller (docs/model.md, "The rigid-body model").

**State** ``x`` (:data:`N_STATE` = 25; the slices ``X_*``): the centre of mass ``p`` and its
velocity ``v`` (world frame, z up), the attitude quaternion ``q`` (x, y, z, w; body to world),
the body rates ``w`` (body frame: x forward, y left, z up), the four rotor speeds (rad/s), the
four servo angles ``ths`` and their rates.

**Mass properties** (:func:`mass_properties`) are recomputed from the servo angles: the body box
(its centre is the body frame's origin), four arms as thin rods from their servo axes at the body
corners to the tips, and four motors as point masses at the tips. Folding moves the centre of
mass ``c`` in the body frame and changes the inertia ``J`` about it.

**Equations** (:func:`derivative`):

- ``M dv/dt = R [0, 0, sum f_i] - M g e_z - M R diag(drag) R^T v``, ``f_i = k_f w_i^2``;
- the angular momentum about the centre of mass, in the body frame, is ``H = J w + h`` with
  ``h`` the arms' own (their motion relative to the body); ``dH/dt + w x H = tau``, so
  ``J dw/dt = tau - w x (J w + h) - (dJ/dt) w - dh/dt``. The servos' torques are internal and
  enter only through ``h`` and ``J``; with no thrust, gravity or drag the world-frame angular
  momentum ``R H`` is conserved while the arms fold (a test);
- ``tau = sum rho_i x [0, 0, f_i] + sum s_i k_m w_i^2 e_z``, the rotors at the arm tips relative
  to the centre of mass, spin directions ``s = (+1, -1, +1, -1)`` (diagonal pairs alike);
- rotors: ``dw_i/dt = (w_cmd_i - w_i) / motor_tau``;
- servos: a position loop gives a rate target ``clip(servo_gain (ths_cmd - ths), +-servo_rate)``
  and a velocity loop drives the arm's inertia about its servo axis, ``I_arm d(ths_dot)/dt =
  servo_damping (target - ths_dot)``.

**Controller** (:func:`controller`): the 7-dim action's commands, read as an onboard
cascaded controller's. The attitude loop turns ``(phi_d, theta_d)`` into Euler-angle rates
``((K_phi phi_d - phi) / tau_roll, (K_theta theta_d - theta) / tau_pitch, -psi / yaw_tau)``,
the paper's first-order lags as set points, and maps them to body rates; the rate loop asks for
``tau = J K_w (w_d - w) + w x J w``; the mixer solves the four rotor thrusts that give the total
thrust ``M T`` and that torque for the rotors where the arms are now, and the motors are commanded
the speeds of those thrusts, clipped to ``rotor_speed``. It runs at every physics substep.

The formula functions are numba-compiled and read one flat parameter vector
(:func:`param_vector`, the ``Q_*`` slots).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
from numba import njit

from morph_gym.arms import quat_matrix
from morph_gym.layout import PO_ARMS, PO_POS, PO_QUAT, PO_VEL, POSE_DIM
from morph_gym.params import EnvConfig, RigidBodyParams, VehicleParams

__all__ = ["N_STATE", "X_POS", "X_VEL", "X_QUAT", "X_RATE", "X_ROTOR", "X_ARM", "X_ARM_RATE",
           "SPIN", "param_vector", "mass_properties", "arm_momentum", "derivative",
           "controller", "step", "hover_state", "hover_rotor_thrusts", "rotation", "euler",
           "rotor_positions", "world_momentum", "N_Q", "check_params", "step_path",
           "pose", "rest_state", "quat_rotation", "euler_angles", "plant", "PLANT_SCALES",
           "latency_range"]

X_POS, X_VEL, X_QUAT, X_RATE, X_ROTOR, X_ARM, X_ARM_RATE = 0, 3, 6, 10, 13, 17, 21
N_STATE = 25

# Arm i's servo axis sits at the body corner (SX_i l, SY_i w); its direction in the body plane is
# (SX_i sin ths, SY_i cos ths): pi/4 the X shape, pi/2 the H shape (arms 1, 4 forward), the same
# geometry as morph_gym.arms.arm_tips in the paper's drawing frame.
SX = np.array([1.0, -1.0, -1.0, 1.0])
SY = np.array([1.0, 1.0, -1.0, -1.0])
SPIN = np.array([1.0, -1.0, 1.0, -1.0])

(Q_MB, Q_MA, Q_MM, Q_ZA, Q_KF, Q_KM, Q_TM, Q_WLO, Q_WHI, Q_SG, Q_SD, Q_SR, Q_KX, Q_KY, Q_KZ,
 Q_TY, Q_BL, Q_BW, Q_BH, Q_ARM, Q_G, Q_DX, Q_DY, Q_DZ, Q_TR, Q_TP, Q_GR, Q_GP) = range(28)
# An env's row holds the parameters the onboard controller assumes (the values above) and, for
# domain randomisation, how the real vehicle differs: scales of the body, arm and motor masses,
# of the inertia and of the motor constant (k_f and k_m), 1 for the nominal vehicle
# (:func:`plant`), the inertia factor the mass properties apply (1 in a row; the plant's
# ``Q_SJ``) and the latency in control steps that the env's command path reads.
Q_SMB, Q_SMA, Q_SMM, Q_SJ, Q_SKF, Q_JS, Q_LAT = range(28, 35)
N_Q = 35
PLANT_SCALES = (Q_SMB, Q_SMA, Q_SMM, Q_SJ, Q_SKF)


def param_vector(rb: RigidBodyParams, vehicle: VehicleParams, servo_rate: float) -> np.ndarray:
    """The flat parameter vector the compiled functions read."""
    q = np.empty(N_Q)
    q[Q_MB], q[Q_MA], q[Q_MM], q[Q_ZA] = rb.body_mass, rb.arm_mass, rb.motor_mass, rb.arm_height
    q[Q_KF], q[Q_KM], q[Q_TM] = rb.k_thrust, rb.k_torque, rb.motor_tau
    q[Q_WLO], q[Q_WHI] = rb.rotor_speed
    q[Q_SG], q[Q_SD], q[Q_SR] = rb.servo_gain, rb.servo_damping, servo_rate
    q[Q_KX], q[Q_KY], q[Q_KZ] = rb.rate_gains
    q[Q_TY] = rb.yaw_tau
    q[Q_BL], q[Q_BW], q[Q_BH] = vehicle.body_length, vehicle.body_width, vehicle.body_height
    q[Q_ARM], q[Q_G] = vehicle.arm_length, vehicle.gravity
    q[Q_DX], q[Q_DY], q[Q_DZ] = vehicle.drag
    q[Q_TR], q[Q_TP] = vehicle.tau_roll, vehicle.tau_pitch
    q[Q_GR], q[Q_GP] = vehicle.gain_roll, vehicle.gain_pitch
    for k in PLANT_SCALES:
        q[k] = 1.0
    q[Q_JS] = 1.0
    q[Q_LAT] = rb.latency_steps
    return q


@njit(cache=True)
def _plant_into(q, out):
    """The real vehicle's parameters into ``out``: ``q`` with its masses, inertia and motor
    constant scaled by its plant scales (the scales then 1, so a plant's plant is itself)."""
    for k in range(q.shape[0]):
        out[k] = q[k]
    out[Q_MB] = q[Q_MB] * q[Q_SMB]
    out[Q_MA] = q[Q_MA] * q[Q_SMA]
    out[Q_MM] = q[Q_MM] * q[Q_SMM]
    out[Q_JS] = q[Q_JS] * q[Q_SJ]
    out[Q_KF] = q[Q_KF] * q[Q_SKF]
    out[Q_KM] = q[Q_KM] * q[Q_SKF]
    for k in PLANT_SCALES:
        out[k] = 1.0


def plant(q: np.ndarray) -> np.ndarray:
    """The parameters of the vehicle a row ``q`` flies (its plant scales applied); the onboard
    controller computes with ``q`` itself."""
    out = np.empty(N_Q)
    _plant_into(np.asarray(q, dtype=np.float64), out)
    return out


@njit(cache=True)
def _solve(A, b):
    """``A^-1 b`` for a small square system, Gaussian elimination with partial pivoting (numba's
    own solve needs SciPy's LAPACK)."""
    n = b.shape[0]
    x = np.empty(n)
    _solve_into(A, b, n, np.empty((n, n)), x)
    return x


@njit(cache=True)
def _solve_into(A, b, n, M, x):
    """:func:`_solve` of the leading ``n`` x ``n`` system into ``x``, ``M`` its scratch."""
    for i in range(n):
        for j in range(n):
            M[i, j] = A[i, j]
        x[i] = b[i]
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if p != k:
            for j in range(n):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            x[k], x[p] = x[p], x[k]
        for i in range(k + 1, n):
            f = M[i, k] / M[k, k]
            for j in range(k, n):
                M[i, j] -= f * M[k, j]
            x[i] -= f * x[k]
    for k in range(n - 1, -1, -1):
        s = x[k]
        for j in range(k + 1, n):
            s -= M[k, j] * x[j]
        x[k] = s / M[k, k]


# the slots of a _scratch() tuple: the servo accelerations, zeros, the centre of mass and its
# rates, the arms' momentum and its rate, the inertia and its rate, the rotors relative to
# the centre of mass, _arms' outputs, a linear solve's matrix and vector, and the attitude's
# rotation matrix
(W_THS_DD, W_ZERO, W_C, W_CD, W_CDD, W_H, W_HD, W_J, W_JD,
 W_MOTORS, W_D, W_DP, W_R, W_RD, W_RDD, W_A, W_B, W_ROT) = range(18)


@njit(cache=True)
def _mv3(A, x0, x1, x2):
    """``A x`` of a 3 x 3 ``A`` and the vector ``(x0, x1, x2)``, as three numbers."""
    return (A[0, 0] * x0 + A[0, 1] * x1 + A[0, 2] * x2,
            A[1, 0] * x0 + A[1, 1] * x1 + A[1, 2] * x2,
            A[2, 0] * x0 + A[2, 1] * x1 + A[2, 2] * x2)


@njit(cache=True)
def _mtv3(A, x0, x1, x2):
    """``A^T x`` of a 3 x 3 ``A`` and the vector ``(x0, x1, x2)``, as three numbers."""
    return (A[0, 0] * x0 + A[1, 0] * x1 + A[2, 0] * x2,
            A[0, 1] * x0 + A[1, 1] * x1 + A[2, 1] * x2,
            A[0, 2] * x0 + A[1, 2] * x1 + A[2, 2] * x2)


@njit(cache=True)
def _rot_into(qx, qy, qz, qw, R):
    """The body-to-world rotation matrix of a unit quaternion (x, y, z, w) into ``R``."""
    (R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2], R[2, 0], R[2, 1],
     R[2, 2]) = quat_matrix(qx, qy, qz, qw)


@njit(cache=True)
def _scratch():
    """The scratch of one evaluation of the mass properties, the derivative, the controller or
    the pose, allocated once per control step and indexed by the ``W_*`` slots; ``W_ZERO``
    stays zero."""
    return (np.empty(4), np.zeros(4), np.empty(3), np.empty(3), np.empty(3), np.empty(3),
            np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.empty((4, 3)), np.empty((4, 3)),
            np.empty((4, 3)), np.empty((2, 4, 3)), np.empty((2, 4, 3)), np.empty((2, 4, 3)),
            np.empty((4, 4)), np.empty(4), np.empty((3, 3)))


@njit(cache=True)
def _arms(ths, ths_dot, ths_dd, q):
    """Per arm: direction d, its derivative in ths, the corner, and the positions, velocities
    and accelerations (body frame, relative to the body's centre) of the rod's centre and of the
    motor."""
    d, dp = np.empty((4, 3)), np.empty((4, 3))
    r, rd, rdd = np.empty((2, 4, 3)), np.empty((2, 4, 3)), np.empty((2, 4, 3))
    _arms_into(ths, ths_dot, ths_dd, q, d, dp, r, rd, rdd)
    return d, dp, r, rd, rdd


@njit(cache=True)
def _arms_into(ths, ths_dot, ths_dd, q, d, dp, r, rd, rdd):
    """:func:`_arms` into the arrays given."""
    a, zc = q[Q_ARM], q[Q_ZA]
    l, w = 0.5 * q[Q_BL], 0.5 * q[Q_BW]
    for i in range(4):
        s, c = math.sin(ths[i]), math.cos(ths[i])
        d[i, 0], d[i, 1], d[i, 2] = SX[i] * s, SY[i] * c, 0.0
        dp[i, 0], dp[i, 1], dp[i, 2] = SX[i] * c, -SY[i] * s, 0.0
        for k, dist in enumerate((0.5 * a, a)):
            for j in range(3):
                r[k, i, j] = dist * d[i, j]
                rd[k, i, j] = dist * dp[i, j] * ths_dot[i]
                rdd[k, i, j] = dist * (dp[i, j] * ths_dd[i] - d[i, j] * ths_dot[i] ** 2)
            r[k, i, 0] += SX[i] * l
            r[k, i, 1] += SY[i] * w
            r[k, i, 2] += zc


@njit(cache=True)
def _mass(ths, ths_dot, ths_dd, q):
    """Mass, centre of mass c (body frame), inertia J about it, dJ/dt, the arms' own angular
    momentum h and dh/dt, and the motors' positions relative to c."""
    ws = _scratch()
    M = _mass_into(ths, ths_dot, ths_dd, q, ws)
    return M, ws[W_C], ws[W_J], ws[W_JD], ws[W_H], ws[W_HD], ws[W_MOTORS]


@njit(cache=True)
def _add_point_inertia(m, r0, r1, r2, J):
    """``J += m (|r|^2 I - r r^T)``."""
    r = (r0, r1, r2)
    s = m * (r0 * r0 + r1 * r1 + r2 * r2)
    for a in range(3):
        for b in range(3):
            t = -m * (r[a] * r[b])
            if a == b:
                t = t + s
            J[a, b] += t


@njit(cache=True)
def _add_point_rate(m, r0, r1, r2, v0, v1, v2, Jd):
    """``Jd += d/dt m (|rho|^2 I - rho rho^T) = m (2 rho.rhod I - rhod rho^T - rho rhod^T)``."""
    r = (r0, r1, r2)
    v = (v0, v1, v2)
    s = 2.0 * m * (r0 * v0 + r1 * v1 + r2 * v2)
    for a in range(3):
        for b in range(3):
            Jd[a, b] = Jd[a, b] - m * (v[a] * r[b] + r[a] * v[b])
    for k in range(3):
        Jd[k, k] += s


@njit(cache=True)
def _mass_into(ths, ths_dot, ths_dd, q, ws):
    """:func:`_mass` into the scratch ``ws`` (:func:`_scratch`: ``c``, ``J``, ``Jd``, ``h``,
    ``hd`` and ``motors``; no allocation); returns the mass."""
    c, cd, cdd, h, hd = ws[W_C], ws[W_CD], ws[W_CDD], ws[W_H], ws[W_HD]
    J, Jd, motors = ws[W_J], ws[W_JD], ws[W_MOTORS]
    d, dp, r, rd, rdd = ws[W_D], ws[W_DP], ws[W_R], ws[W_RD], ws[W_RDD]
    mb, ma, mm, a = q[Q_MB], q[Q_MA], q[Q_MM], q[Q_ARM]
    M = mb + 4.0 * (ma + mm)
    _arms_into(ths, ths_dot, ths_dd, q, d, dp, r, rd, rdd)
    masses = (ma, mm)
    _centre_of_mass(r, rd, rdd, q, c, cd, cdd)
    bl, bw, bh = q[Q_BL], q[Q_BW], q[Q_BH]
    for x in range(3):
        for y in range(3):
            J[x, y] = 0.0
            Jd[x, y] = 0.0
    J[0, 0] = mb / 12.0 * (bw * bw + bh * bh)
    J[1, 1] = mb / 12.0 * (bl * bl + bh * bh)
    J[2, 2] = mb / 12.0 * (bl * bl + bw * bw)
    # the box as a point at the origin relative to c
    _add_point_inertia(mb, -c[0], -c[1], -c[2], J)
    _cross_into(-c[0], -c[1], -c[2], -cd[0], -cd[1], -cd[2], mb, h)
    _cross_into(-c[0], -c[1], -c[2], -cdd[0], -cdd[1], -cdd[2], mb, hd)
    _add_point_rate(mb, -c[0], -c[1], -c[2], -cd[0], -cd[1], -cd[2], Jd)
    rod = ma * a * a / 12.0
    for i in range(4):
        for k in range(2):
            m = masses[k]
            p0, p1, p2 = r[k, i, 0] - c[0], r[k, i, 1] - c[1], r[k, i, 2] - c[2]
            v0, v1, v2 = rd[k, i, 0] - cd[0], rd[k, i, 1] - cd[1], rd[k, i, 2] - cd[2]
            w0, w1, w2 = rdd[k, i, 0] - cdd[0], rdd[k, i, 1] - cdd[1], rdd[k, i, 2] - cdd[2]
            _add_point_inertia(m, p0, p1, p2, J)
            _add_point_rate(m, p0, p1, p2, v0, v1, v2, Jd)
            h[0] += m * (p1 * v2 - p2 * v1)
            h[1] += m * (p2 * v0 - p0 * v2)
            h[2] += m * (p0 * v1 - p1 * v0)
            hd[0] += m * (p1 * w2 - p2 * w1)
            hd[1] += m * (p2 * w0 - p0 * w2)
            hd[2] += m * (p0 * w1 - p1 * w0)
        # the rod's own inertia, rod (I - d d^T), and its spin about z, -SX SY ths_dot
        for x in range(3):
            for y in range(3):
                J[x, y] -= rod * (d[i, x] * d[i, y])
        for x in range(3):
            J[x, x] += rod
        f = rod * ths_dot[i]
        for x in range(3):
            for y in range(3):
                Jd[x, y] -= f * (dp[i, x] * d[i, y] + d[i, x] * dp[i, y])
        h[2] += rod * (-SX[i] * SY[i]) * ths_dot[i]
        hd[2] += rod * (-SX[i] * SY[i]) * ths_dd[i]
    for i in range(4):
        for j in range(3):
            motors[i, j] = r[1, i, j] - c[j]
    s = q[Q_JS]
    if s != 1.0:
        # an inertia other than the point-mass model's: the whole tensor, its rate and the arms'
        # own momentum alike (so the angular momentum stays conserved)
        for x in range(3):
            h[x] *= s
            hd[x] *= s
            for y in range(3):
                J[x, y] *= s
                Jd[x, y] *= s
    return M


@njit(cache=True)
def _centre_of_mass(r, rd, rdd, q, c, cd, cdd):
    """The centre of mass (body frame) and its first two rates into ``c``, ``cd``, ``cdd``, from
    :func:`_arms`' rod centres and motors (the box's centre is the origin)."""
    M = q[Q_MB] + 4.0 * (q[Q_MA] + q[Q_MM])
    masses = (q[Q_MA], q[Q_MM])
    for j in range(3):
        c[j] = 0.0
        cd[j] = 0.0
        cdd[j] = 0.0
    for k in range(2):
        for i in range(4):
            for j in range(3):
                c[j] += masses[k] * r[k, i, j]
                cd[j] += masses[k] * rd[k, i, j]
                cdd[j] += masses[k] * rdd[k, i, j]
    for j in range(3):
        c[j] /= M
        cd[j] /= M
        cdd[j] /= M


@njit(cache=True)
def _cross_into(a0, a1, a2, b0, b1, b2, m, out):
    """``out = (a x b) * m``."""
    out[0] = (a1 * b2 - a2 * b1) * m
    out[1] = (a2 * b0 - a0 * b2) * m
    out[2] = (a0 * b1 - a1 * b0) * m


@njit(cache=True)
def _rot(qx, qy, qz, qw):
    """Body-to-world rotation matrix of a unit quaternion (x, y, z, w)."""
    R = np.empty((3, 3))
    _rot_into(qx, qy, qz, qw, R)
    return R


quat_rotation = _rot


@njit(cache=True)
def _servo_accel(ths, ths_dot, ths_cmd, q, out):
    a, ma, mm = q[Q_ARM], q[Q_MA], q[Q_MM]
    inertia = ma * a * a / 3.0 + mm * a * a          # one arm about its servo axis
    for i in range(4):
        target = min(max(q[Q_SG] * (ths_cmd[i] - ths[i]), -q[Q_SR]), q[Q_SR])
        out[i] = q[Q_SD] * (target - ths_dot[i]) / inertia


@njit(cache=True)
def _derivative(x, rotor_cmd, ths_cmd, q, out):
    _derivative_into(x, rotor_cmd, ths_cmd, q, out, _scratch())


@njit(cache=True)
def _derivative_into(x, rotor_cmd, ths_cmd, q, out, ws):
    """:func:`derivative` into ``out``, ``ws`` its scratch (:func:`_scratch`)."""
    ths, ths_dot = x[X_ARM:X_ARM + 4], x[X_ARM_RATE:X_ARM_RATE + 4]
    ths_dd = ws[W_THS_DD]
    _servo_accel(ths, ths_dot, ths_cmd, q, ths_dd)
    M = _mass_into(ths, ths_dot, ths_dd, q, ws)
    h, hd, J, Jd, motors = ws[W_H], ws[W_HD], ws[W_J], ws[W_JD], ws[W_MOTORS]
    qx, qy, qz, qw = x[X_QUAT], x[X_QUAT + 1], x[X_QUAT + 2], x[X_QUAT + 3]
    R = ws[W_ROT]
    _rot_into(qx, qy, qz, qw, R)
    w0, w1, w2 = x[X_RATE], x[X_RATE + 1], x[X_RATE + 2]
    v0, v1, v2 = x[X_VEL], x[X_VEL + 1], x[X_VEL + 2]
    thrust = 0.0
    t0 = t1 = t2 = 0.0
    for i in range(4):
        s2 = x[X_ROTOR + i] ** 2
        f = q[Q_KF] * s2
        thrust += f
        t0 += motors[i, 1] * f
        t1 -= motors[i, 0] * f
        t2 += SPIN[i] * q[Q_KM] * s2
    # the drag, in the body frame: R^T v scaled per axis, then back to the world frame
    b0, b1, b2 = _mtv3(R, v0, v1, v2)
    d0, d1, d2 = _mv3(R, b0 * q[Q_DX], b1 * q[Q_DY], b2 * q[Q_DZ])
    out[X_POS], out[X_POS + 1], out[X_POS + 2] = v0, v1, v2
    out[X_VEL] = R[0, 2] * thrust / M - d0
    out[X_VEL + 1] = R[1, 2] * thrust / M - d1
    out[X_VEL + 2] = R[2, 2] * thrust / M - d2
    out[X_VEL + 2] -= q[Q_G]
    # quaternion kinematics dq/dt = q (x) (w, 0) / 2, (x, y, z, w) order
    out[X_QUAT] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
    out[X_QUAT + 1] = 0.5 * (qw * w1 + qz * w0 - qx * w2)
    out[X_QUAT + 2] = 0.5 * (qw * w2 + qx * w1 - qy * w0)
    out[X_QUAT + 3] = -0.5 * (qx * w0 + qy * w1 + qz * w2)
    # J dw/dt = tau - w x (J w + h) - (dJ/dt) w - dh/dt
    H0, H1, H2 = _mv3(J, w0, w1, w2)
    H0, H1, H2 = H0 + h[0], H1 + h[1], H2 + h[2]
    g0, g1, g2 = _mv3(Jd, w0, w1, w2)
    rhs = ws[W_B]
    rhs[0] = t0 - (w1 * H2 - w2 * H1) - g0 - hd[0]
    rhs[1] = t1 - (w2 * H0 - w0 * H2) - g1 - hd[1]
    rhs[2] = t2 - (w0 * H1 - w1 * H0) - g2 - hd[2]
    _solve_into(J, rhs, 3, ws[W_A], rhs)       # (in place: the copy reads rhs before the solve)
    for k in range(3):
        out[X_RATE + k] = rhs[k]
    for i in range(4):
        out[X_ROTOR + i] = (rotor_cmd[i] - x[X_ROTOR + i]) / q[Q_TM]
        out[X_ARM + i] = ths_dot[i]
        out[X_ARM_RATE + i] = ths_dd[i]


@njit(cache=True)
def _euler(qx, qy, qz, qw):
    """ZYX Euler angles (roll, pitch, yaw) of a unit quaternion: ``R = Rz(psi) Ry(theta) Rx(phi)``,
    at yaw 0 the paper's ``R = Ry(theta) Rx(phi)``."""
    phi = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    s = min(max(2 * (qw * qy - qz * qx), -1.0), 1.0)
    theta = math.asin(s)
    psi = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    return phi, theta, psi


euler_angles = _euler


@njit(cache=True)
def _thrusts(motors, total, tau, q):
    """The four rotor thrusts (N) that give the total thrust ``total`` (N) and the body torque
    ``tau`` about the centre of mass, the rotors at ``motors``."""
    out = np.empty(4)
    ws = _scratch()
    _thrusts_into(motors, total, tau[0], tau[1], tau[2], q, out, ws[W_A], ws[W_B])
    return out


@njit(cache=True)
def _thrusts_into(motors, total, tau0, tau1, tau2, q, out, A, b):
    """:func:`_thrusts` into ``out``; ``A`` (4 x 4) and ``b`` (4) its scratch."""
    for i in range(4):
        A[0, i] = 1.0
        A[1, i] = motors[i, 1]
        A[2, i] = -motors[i, 0]
        A[3, i] = SPIN[i] * q[Q_KM] / q[Q_KF]
    b[0], b[1], b[2], b[3] = total, tau0, tau1, tau2
    _solve_into(A, b, 4, A, out)       # (A is copied into itself: its scratch is no longer read)


@njit(cache=True)
def _allocate(motors, total, tau, q, out):
    """Rotor speed commands (the mixer): the speeds of :func:`_thrusts`, clipped to the motors'
    range."""
    ws = _scratch()
    _allocate_into(motors, total, tau[0], tau[1], tau[2], q, out, ws)


@njit(cache=True)
def _allocate_into(motors, total, tau0, tau1, tau2, q, out, ws):
    """:func:`_allocate` into ``out``, ``ws`` its scratch (:func:`_scratch`)."""
    _thrusts_into(motors, total, tau0, tau1, tau2, q, out, ws[W_A], ws[W_B])
    lo, hi = q[Q_WLO], q[Q_WHI]
    for i in range(4):
        s = math.sqrt(max(out[i], 0.0) / q[Q_KF])
        out[i] = min(max(s, lo), hi)


@njit(cache=True)
def _controller(x, thrust_T, phi_d, theta_d, q, out):
    _controller_into(x, thrust_T, phi_d, theta_d, q, out, _scratch())


@njit(cache=True)
def _controller_into(x, thrust_T, phi_d, theta_d, q, out, ws):
    """:func:`controller` into ``out``, ``ws`` its scratch (:func:`_scratch`)."""
    ths, zero = x[X_ARM:X_ARM + 4], ws[W_ZERO]
    M = _mass_into(ths, zero, zero, q, ws)
    J, motors = ws[W_J], ws[W_MOTORS]
    phi, theta, psi = _euler(x[X_QUAT], x[X_QUAT + 1], x[X_QUAT + 2], x[X_QUAT + 3])
    e_phi = (q[Q_GR] * phi_d - phi) / q[Q_TR]
    e_theta = (q[Q_GP] * theta_d - theta) / q[Q_TP]
    e_psi = -psi / q[Q_TY]
    sp, cp, st, ct = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    wd0 = e_phi - st * e_psi
    wd1 = cp * e_theta + sp * ct * e_psi
    wd2 = -sp * e_theta + cp * ct * e_psi
    w0, w1, w2 = x[X_RATE], x[X_RATE + 1], x[X_RATE + 2]
    e0, e1, e2 = q[Q_KX] * (wd0 - w0), q[Q_KY] * (wd1 - w1), q[Q_KZ] * (wd2 - w2)
    # tau = J K_w (w_d - w) + w x J w
    j0, j1, j2 = _mv3(J, w0, w1, w2)
    k0, k1, k2 = _mv3(J, e0, e1, e2)
    tau0 = k0 + (w1 * j2 - w2 * j1)
    tau1 = k1 + (w2 * j0 - w0 * j2)
    tau2 = k2 + (w0 * j1 - w1 * j0)
    _allocate_into(motors, M * thrust_T, tau0, tau1, tau2, q, out, ws)


@njit(cache=True)
def _step(x, cmd, q, dt, substeps, out):
    """One control step: ``cmd`` = (T, phi_d, theta_d, ths_cmd 1..4) held, ``substeps``
    inner-loop and RK4 steps."""
    path = np.empty((substeps + 1, POSE_DIM))
    y = x.copy()
    step_path(y, cmd, q, dt, substeps, path)
    out[:] = y


@njit(cache=True)
def step_path(y, cmd, q, dt, substeps, path):
    """:func:`_step` in place on ``y``, writing the pose (:data:`morph_gym.layout.POSE`) before
    and after every substep into ``path`` (``substeps + 1`` rows): the path the collision sweep
    follows."""
    h = dt / substeps
    h2, h6 = 0.5 * h, h / 6.0
    rotor = np.empty(4)
    ths_cmd = cmd[3:7].copy()
    k1, k2, k3, k4 = np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE), np.empty(N_STATE)
    yk = np.empty(N_STATE)
    ws = _scratch()
    qp = np.empty(q.shape[0])
    _plant_into(q, qp)
    _pose_into(y, qp, path[0], ws)
    for j in range(substeps):
        _controller_into(y, cmd[0], cmd[1], cmd[2], q, rotor, ws)
        _derivative_into(y, rotor, ths_cmd, qp, k1, ws)
        for k in range(N_STATE):
            yk[k] = y[k] + h2 * k1[k]
        _derivative_into(yk, rotor, ths_cmd, qp, k2, ws)
        for k in range(N_STATE):
            yk[k] = y[k] + h2 * k2[k]
        _derivative_into(yk, rotor, ths_cmd, qp, k3, ws)
        for k in range(N_STATE):
            yk[k] = y[k] + h * k3[k]
        _derivative_into(yk, rotor, ths_cmd, qp, k4, ws)
        for k in range(N_STATE):
            y[k] = y[k] + h6 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k])
        n = math.sqrt(y[X_QUAT] ** 2 + y[X_QUAT + 1] ** 2 + y[X_QUAT + 2] ** 2
                      + y[X_QUAT + 3] ** 2)
        for k in range(4):
            y[X_QUAT + k] /= n
        _pose_into(y, qp, path[j + 1], ws)


@njit(cache=True)
def pose(x, q, out):
    """The pose (:data:`morph_gym.layout.POSE`) of state ``x``: the body box's centre
    ``o = p - R c`` and its velocity ``v - (R w) x (R c) - R dc/dt``, the quaternion and the
    servo angles; ``q`` the vehicle's own parameters (a :func:`plant` row)."""
    _pose_into(x, q, out, _scratch())


@njit(cache=True)
def _pose_into(x, q, out, ws):
    """:func:`pose` into ``out``, ``ws`` its scratch (:func:`_scratch`)."""
    ths, ths_dot = x[X_ARM:X_ARM + 4], x[X_ARM_RATE:X_ARM_RATE + 4]
    c, cd, cdd = ws[W_C], ws[W_CD], ws[W_CDD]
    d, dp, r, rd, rdd = ws[W_D], ws[W_DP], ws[W_R], ws[W_RD], ws[W_RDD]
    _arms_into(ths, ths_dot, ws[W_ZERO], q, d, dp, r, rd, rdd)
    _centre_of_mass(r, rd, rdd, q, c, cd, cdd)
    R = ws[W_ROT]
    _rot_into(x[X_QUAT], x[X_QUAT + 1], x[X_QUAT + 2], x[X_QUAT + 3], R)
    rc0, rc1, rc2 = _mv3(R, c[0], c[1], c[2])
    a0, a1, a2 = _mv3(R, x[X_RATE], x[X_RATE + 1], x[X_RATE + 2])
    e0, e1, e2 = _mv3(R, cd[0], cd[1], cd[2])
    out[PO_POS] = x[X_POS] - rc0
    out[PO_POS + 1] = x[X_POS + 1] - rc1
    out[PO_POS + 2] = x[X_POS + 2] - rc2
    out[PO_VEL] = x[X_VEL] - (a1 * rc2 - a2 * rc1) - e0
    out[PO_VEL + 1] = x[X_VEL + 1] - (a2 * rc0 - a0 * rc2) - e1
    out[PO_VEL + 2] = x[X_VEL + 2] - (a0 * rc1 - a1 * rc0) - e2
    for k in range(4):
        out[PO_QUAT + k] = x[X_QUAT + k]
        out[PO_ARMS + k] = ths[k]


@njit(cache=True)
def rest_state(position, velocity, ths, q, out):
    """A level state (yaw 0, still arms at ``ths``) whose body box's centre is at ``position``
    and moves at ``velocity``, the rotors at the speeds that hold it (the vehicle's start: the
    real vehicle of row ``q``, its plant scales applied)."""
    for k in range(N_STATE):
        out[k] = 0.0
    zero = np.zeros(4)
    qp = np.empty(q.shape[0])
    _plant_into(q, qp)
    q = qp
    M, c, J, Jd, h, hd, motors = _mass(ths, zero, zero, q)
    for k in range(3):
        out[X_POS + k] = position[k] + c[k]
        out[X_VEL + k] = velocity[k]
    out[X_QUAT + 3] = 1.0
    for i in range(4):
        out[X_ARM + i] = ths[i]
    speeds = np.empty(4)
    _allocate(motors, M * q[Q_G], np.zeros(3), q, speeds)
    for i in range(4):
        out[X_ROTOR + i] = speeds[i]


# --- numpy entry points (tests, tools) ---------------------------------------------------------


def _f64(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name}: contains NaN or inf")
    return a


def mass_properties(ths, q: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass (kg), centre of mass (body frame, m) and inertia about it (kg m^2) at servo angles
    ``ths``. These numpy functions describe the vehicle row ``q`` flies (its :func:`plant`) but
    :func:`controller`, which computes with the nominal row."""
    z = np.zeros(4)
    M, c, J, _, _, _, _ = _mass(_f64(ths, 4, "ths"), z, z, plant(q))
    return float(M), c, J


def arm_momentum(ths, ths_dot, q: np.ndarray) -> np.ndarray:
    """The arms' own angular momentum about the centre of mass (body frame) at ``ths_dot``."""
    _, _, _, _, h, _, _ = _mass(_f64(ths, 4, "ths"), _f64(ths_dot, 4, "ths_dot"), np.zeros(4),
                                plant(q))
    return h


def rotor_positions(ths, q: np.ndarray) -> np.ndarray:
    """The rotors' positions (4, 3) relative to the centre of mass (body frame)."""
    z = np.zeros(4)
    return _mass(_f64(ths, 4, "ths"), z, z, plant(q))[6]


def rotation(quat) -> np.ndarray:
    """Body-to-world rotation of a quaternion (x, y, z, w)."""
    qx, qy, qz, qw = _f64(quat, 4, "quat")
    return _rot(qx, qy, qz, qw)


def euler(quat) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a quaternion (x, y, z, w), ZYX."""
    return _euler(*_f64(quat, 4, "quat"))


def derivative(x, rotor_cmd, ths_cmd, q: np.ndarray) -> np.ndarray:
    """``dx/dt`` at state ``x`` with rotor speed commands ``rotor_cmd`` (rad/s) and servo targets
    ``ths_cmd``."""
    out = np.empty(N_STATE)
    _derivative(_f64(x, N_STATE, "x"), _f64(rotor_cmd, 4, "rotor_cmd"),
                _f64(ths_cmd, 4, "ths_cmd"), plant(q), out)
    return out


def controller(x, command, q: np.ndarray) -> np.ndarray:
    """The onboard controller's rotor speed commands (rad/s) for ``command`` = (T, phi_d,
    theta_d) at state ``x``."""
    out = np.empty(4)
    c = _f64(command, 3, "command")
    _controller(_f64(x, N_STATE, "x"), c[0], c[1], c[2], q, out)
    return out


def step(x, command, q: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """One control step of length ``dt`` with ``command`` = (T, phi_d, theta_d, ths_cmd 1..4)
    held."""
    out = np.empty(N_STATE)
    _step(_f64(x, N_STATE, "x"), _f64(command, 7, "command"), q, float(dt), int(substeps), out)
    return out


def hover_rotor_thrusts(rb: RigidBodyParams, vehicle: VehicleParams, ths) -> np.ndarray:
    """The four rotor thrusts (N) that hold the vehicle level at servo angles ``ths``: total
    ``M g``, no torque about the centre of mass."""
    q = param_vector(rb, vehicle, 0.0)
    M, _, _ = mass_properties(ths, q)
    return _thrusts(rotor_positions(ths, q), M * q[Q_G], np.zeros(3), q)


def hover_state(ths, q: np.ndarray, position=(0.0, 0.0, 1.0)) -> np.ndarray:
    """A level, still state at servo angles ``ths`` with the rotors at their hover speeds."""
    x = np.zeros(N_STATE)
    x[X_POS:X_POS + 3] = position
    x[X_QUAT + 3] = 1.0
    x[X_ARM:X_ARM + 4] = _f64(ths, 4, "ths")
    M, _, _ = mass_properties(ths, q)
    speeds = np.empty(4)
    _allocate(rotor_positions(ths, q), M * q[Q_G], np.zeros(3), plant(q), speeds)
    x[X_ROTOR:X_ROTOR + 4] = speeds
    return x


def world_momentum(x, q: np.ndarray) -> np.ndarray:
    """The angular momentum about the centre of mass in the world frame, ``R (J w + h)``."""
    x = _f64(x, N_STATE, "x")
    ths, ths_dot = x[X_ARM:X_ARM + 4], x[X_ARM_RATE:X_ARM_RATE + 4]
    M, c, J, _, h, _, _ = _mass(ths, ths_dot, np.zeros(4), plant(q))
    return rotation(x[X_QUAT:X_QUAT + 4]) @ (J @ x[X_RATE:X_RATE + 3] + h)


def check_params(rb: RigidBodyParams, cfg: EnvConfig) -> None:
    """``ValueError`` naming the field when ``rb`` cannot fly ``cfg``'s task: rotors that cannot
    hover the vehicle (in X or in H: the thrust split depends on the shape; with ``noise``'s
    rigid-body spreads, at every corner of the masses and motor constant drawn) or reach
    ``limits.thrust``'s top, or a latency (with its spread) as long as the episode."""
    if rb.arm_height != 0.0:
        raise ValueError(f"dynamics.rigid_body.arm_height: {rb.arm_height} m; the collision "
                         "geometry's arms lie in the body's mid plane, so only 0 can be flown")
    noise = cfg.noise
    lo, hi = rb.rotor_speed
    sm, sk = noise.mass_spread, noise.motor_constant_spread
    for k in (1.0 - sk, 1.0 + sk) if sk > 0.0 else (1.0,):
        f_lo, f_hi = k * rb.k_thrust * lo * lo, k * rb.k_thrust * hi * hi
        for scales in itertools.product(*[(1.0 - sm, 1.0 + sm) if sm > 0.0 else (1.0,)] * 3):
            drawn = dataclasses.replace(rb, body_mass=rb.body_mass * scales[0],
                                        arm_mass=rb.arm_mass * scales[1],
                                        motor_mass=rb.motor_mass * scales[2])
            for shape, ths in (("X", math.pi / 4), ("H", math.pi / 2)):
                f = hover_rotor_thrusts(drawn, cfg.vehicle, [ths] * 4)
                if f.max() > f_hi or f.min() < f_lo:
                    what = (f" (with noise.mass_spread {sm} and noise.motor_constant_spread "
                            f"{sk}: masses x {list(scales)}, k_f x {k})" if sm or sk else "")
                    raise ValueError(f"dynamics.rigid_body.rotor_speed: {[lo, hi]} rad/s cannot "
                                     f"hover the vehicle in {shape}{what} (rotor thrusts "
                                     f"{np.round(f, 3).tolist()} N, the range gives "
                                     f"[{f_lo:.3f}, {f_hi:.3f}] N)")
    f_hi = rb.k_thrust * hi * hi
    top = rb.mass * cfg.limits.thrust[1] / 4.0
    if top > f_hi:
        raise ValueError(f"dynamics.rigid_body.rotor_speed: the top {hi} rad/s gives {f_hi:.3f} N "
                         f"per rotor, below limits.thrust's top ({cfg.limits.thrust[1]} m/s^2: "
                         f"{top:.3f} N per rotor)")
    steps = int(round(cfg.sim.episode_seconds / cfg.sim.dt))
    for name in ("latency_steps", "servo_delay_steps"):
        if getattr(rb, name) >= steps:
            raise ValueError(f"dynamics.rigid_body.{name}: {getattr(rb, name)} control steps is "
                             f"not shorter than the episode ({steps} steps)")
    if rb.latency_steps + noise.latency_spread >= steps:
        raise ValueError(f"noise.latency_spread: latency_steps {rb.latency_steps} + "
                         f"{noise.latency_spread} control steps is not shorter than the episode "
                         f"({steps} steps)")


def latency_range(rb: RigidBodyParams, noise) -> tuple[int, int]:
    """The latencies (control steps) an episode may draw: ``latency_steps +- latency_spread``,
    at least 0."""
    return max(rb.latency_steps - noise.latency_spread, 0), rb.latency_steps + noise.latency_spread
