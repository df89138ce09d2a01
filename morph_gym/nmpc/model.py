"""The prediction model and the two constraint formulations, as CasADi stage functions.

Everything is built from the env's own formula functions (:mod:`morph_gym.dynamics`,
:func:`morph_gym.arms.arm_tips`, :func:`morph_gym.arms.lateral_widths`) and constants
(:class:`~morph_gym.params.EnvConfig`), so the controller predicts exactly what the simulator does:
one RK4 step per ``ts`` with the input held, and the env's rate limits.

Optimal-control structure shared by every backend (all functions of one stage ``(x_k, u_k)``):

* state ``x`` (15): ``[p(3), v(3), phi, theta, ths(4), T_prev, phi_d_prev, theta_d_prev]`` -- the
  servo angles and the previously applied command are states, so the paper's arm inputs with their
  slew bound and the rate bounds ``|u_j - u_{j-1}|`` become stage-local (what fatrop needs);
* input ``u`` (7): ``[T, phi_d, theta_d, ths1..ths4]`` (servo targets; the arms reach them within
  one step because their change is bounded by ``servo_rate * ts``);
* stage parameters ``ps`` (12): goal (3), entrance: cylinder flag, centre (3), half width along y,
  half height along z, half thickness, centre-term flag, arm reference (pi/4 = X in the paper;
  the exact formulation may fold it ahead of a narrow opening). Positions are relative to the
  vehicle at the time of the solve (the observation is relative), so ``x_0`` has ``p = 0``.

Cost: ``sum_k L(x_k, u_k) + sum_{k>=1} M(x_k)`` with ``L = |u - u_r|^2_Qu + |u - u_prev|^2_Qdu``
and ``M = |x - x_r|^2_Qx + flag |p - p_obs|^2_Qc``: the paper's cost, term by term.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import casadi as ca
import numpy as np

from morph_gym.arms import arm_tips, lateral_widths
from morph_gym.dynamics import attitude_rates, translational_accel
from morph_gym.layout import ACTION, STATE, Layout
from morph_gym.nmpc.config import NMPCConfig
from morph_gym.params import EnvConfig

__all__ = ["NX", "NU", "NPS", "NMPC_STATE", "NMPC_INPUT", "NMPC_RATE", "NMPC_PARAMS", "OCP",
           "build_ocp", "casadi_numpy_mode", "vehicle_points_sym", "NO_ENTRANCE",
           "X_POS", "X_VEL", "X_ATT", "X_ARMS", "X_CMD", "U_THRUST", "U_ROLL", "U_PITCH", "U_ARMS",
           "R_ARMS", "R_ROLL", "R_PITCH", "PS_GOAL", "PS_CYL", "PS_CENTRE", "PS_A", "PS_B",
           "PS_HT", "PS_QC", "PS_ARM", "NMPC_WALL_PARAMS", "PLANE_SETS", "PLANES", "SET_POINTS", "PW_GOAL",
           "PW_CROSS", "PW_DIR", "PW_NORMAL", "PW_CENTRE", "PW_BAND", "PW_QC", "PW_ARM",
           "PW_PLANES"]

# The NMPC's own state: the simulator's state (morph_gym.layout.STATE; position relative to the
# vehicle at the time of the solve) followed by the previously applied command.
NMPC_STATE = Layout("nmpc_state", (
    *((f.name, f.size, f.meaning) for f in STATE),
    ("last_command", 3, "previously applied T (m/s^2), phi_d, theta_d (rad), in NMPC_INPUT's "
                        "order"),
))
X_POS, X_VEL, X_ATT, X_ARMS, X_CMD = (NMPC_STATE.start(n) for n in NMPC_STATE.names)
# The input: the env's command in physical units, in the action's order.
NMPC_INPUT = Layout("nmpc_input", (
    ("thrust", 1, "mass-normalised thrust T (m/s^2)"),
    ("roll", 1, "roll command phi_d (rad)"),
    ("pitch", 1, "pitch command theta_d (rad)"),
    ("arms", 4, "servo targets ths1..ths4 (rad)"),
))
U_THRUST, U_ROLL, U_PITCH, U_ARMS = (NMPC_INPUT.start(n) for n in NMPC_INPUT.names)
assert NMPC_INPUT.fields == ACTION.fields, "the input is the command, in the action's order"
# Rate rows R(x, u), bounded by OCP.rate_bound: servo moves, then roll and pitch command steps.
NMPC_RATE = Layout("nmpc_rate", (
    ("arms", 4, "servo target minus servo angle (rad), <= servo_rate * ts"),
    ("roll", 1, "phi_d minus the previous phi_d (rad), <= limits.roll_step"),
    ("pitch", 1, "theta_d minus the previous theta_d (rad), <= limits.pitch_step"),
))
R_ARMS, R_ROLL, R_PITCH = (NMPC_RATE.start(n) for n in NMPC_RATE.names)
# Stage parameters (see the module docstring).
NMPC_PARAMS = Layout("nmpc_params", (
    ("goal", 3, "goal offset (m)"),
    ("cylinder", 1, "1 for a cylinder, 0 for a rectangle"),
    ("centre", 3, "entrance centre offset (m)"),
    ("half_width", 1, "half width along y, or the radius (m)"),
    ("half_height", 1, "half height along z (m)"),
    ("half_thickness", 1, "half the wall thickness (m)"),
    ("centre_flag", 1, "1 while the centre term Qc is on"),
    ("arm_ref", 1, "arm angle of u_r (rad)"),
))
PS_GOAL, PS_CYL, PS_CENTRE, PS_A, PS_B, PS_HT, PS_QC, PS_ARM = (
    NMPC_PARAMS.start(n) for n in NMPC_PARAMS.names)
NX, NU, NPS = NMPC_STATE.dim, NMPC_INPUT.dim, NMPC_PARAMS.dim
# Stand-in for "no entrance left": a huge opening far away (every constraint inactive).
NO_ENTRANCE = np.array([1.0, 1.0e3, 0.0, 0.0, 1.0e3, 1.0e3, 0.05, 0.0])

# Stage parameters of the exact formulation for envs that observe the wall (openings.observe,
# morph_gym.nmpc.walls): the vehicle's parts (the body, then each arm) stay in convex pieces of
# the opening, written as half-planes w . q <= g in the solve frame (docs/nmpc.md, "Walls").
PLANE_SETS = 5          # the body's 8 corners; arm i's root and tip (i = 1..4)
PLANES = 8              # half-planes per set
SET_POINTS = (8, 2, 2, 2, 2)
# per set, per half-plane: w (3), then one g per point of the set (a large g leaves the row out)
PLANE_PARAMS = sum(PLANES * (3 + k) for k in SET_POINTS)
NMPC_WALL_PARAMS = Layout("nmpc_wall_params", (
    ("goal", 3, "goal offset (m)"),
    ("cross", 3, "where the centre's crossing line meets the wall's mid-plane (m)"),
    ("direction", 3, "unit direction of the crossing line"),
    ("normal", 3, "the wall's unit normal"),
    ("centre", 3, "the wall's centre offset (m)"),
    ("band", 1, "the constraints act while the centre is this close to the mid-plane (m)"),
    ("centre_flag", 1, "1 while the pull onto the crossing line is on"),
    ("arm_ref", 4, "servo angles of u_r (rad), one per arm"),
    ("planes", PLANE_PARAMS, "per set and half-plane: w (3), then g per point: w . q <= g"),
))
(PW_GOAL, PW_CROSS, PW_DIR, PW_NORMAL, PW_CENTRE, PW_BAND, PW_QC, PW_ARM, PW_PLANES) = (
    NMPC_WALL_PARAMS.start(n) for n in NMPC_WALL_PARAMS.names)


def casadi_numpy_mode() -> None:
    """Let numpy functions (np.sin, ...) act on CasADi symbols without FutureWarnings."""
    try:
        ca.GlobalOptions.setNumpyMode(1)
    except Exception:  # pragma: no cover - older casadi
        warnings.filterwarnings("ignore", category=FutureWarning, module="casadi")


def _rotate(bx, by, bz, phi, theta):
    """Body point in the paper's drawing frame -> world offset, ``R = Ry(theta) Rx(phi)`` (as
    :func:`morph_gym.arms.vehicle_points`: drawing (x, y, z) -> world-aligned (y, -x, z))."""
    X, Y, Z = by, -bx, bz
    sphi, cphi, sth, cth = ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta)
    return (cth * X + sth * sphi * Y + sth * cphi * Z,
            cphi * Y - sphi * Z,
            -sth * X + cth * sphi * Y + cth * cphi * Z)


def vehicle_points_sym(x, cfg: EnvConfig):
    """The 8 body corners and 4 arm tips (world, symbolic) of state ``x``; returns (points, is_tip).

    Arm roots and every segment of the honest checker are convex combinations of these points, so
    keeping these 12 inside a convex opening keeps the whole vehicle inside it.
    """
    v = cfg.vehicle
    w, l, h, a = v.half_width, v.half_length, 0.5 * v.body_height, v.arm_length
    px, py, pz, phi, theta = x[X_POS], x[X_POS + 1], x[X_POS + 2], x[X_ATT], x[X_ATT + 1]
    pts, tip = [], []
    for i in range(8):
        bx = w if i & 1 else -w
        by = l if i & 2 else -l
        bz = h if i & 4 else -h
        d = _rotate(bx, by, bz, phi, theta)
        pts.append((px + d[0], py + d[1], pz + d[2]))
        tip.append(False)
    for t in arm_tips([x[X_ARMS + i] for i in range(4)], w, l, a):
        d = _rotate(t[0], t[1], 0.0, phi, theta)
        pts.append((px + d[0], py + d[1], pz + d[2]))
        tip.append(True)
    return pts, tip


def _dm(values) -> ca.DM:
    return ca.DM([float(v) for v in values])


def _hinge(h):
    return ca.fmax(h, 0.0)


def _sabs(x, eps=1.0e-3):
    return ca.sqrt(x * x + eps * eps)


@dataclass
class OCP:
    """Stage functions of one formulation (see the module docstring)."""

    F: ca.Function          # (x, u) -> x_next: one RK4 step
    L: ca.Function          # (x, u, ps) -> input cost
    M: ca.Function          # (x, ps) -> state cost (+ penalties of the paper formulation)
    G: ca.Function | None   # (x, ps) -> path constraints <= 0 (exact formulation), or None
    P: ca.Function | None   # (x, ps) -> penalty residuals (paper formulation; = 0 wanted)
    R: ca.Function          # (x, u) -> rate residuals (4 arm moves, roll, pitch)
    rate_bound: np.ndarray  # |R| <= rate_bound
    u_lb: np.ndarray
    u_ub: np.ndarray
    u_ref: np.ndarray
    penalty: float          # weight of sum P^2 when a backend folds penalties into the cost
    N: int
    ts: float
    formulation: str
    nps: int = NPS          # stage parameters: NMPC_PARAMS, or NMPC_WALL_PARAMS (walls)
    walls: bool = False


def build_ocp(env_cfg: EnvConfig, cfg: NMPCConfig) -> OCP:
    """Build the stage functions of ``cfg.formulation`` for the vehicle of ``env_cfg``."""
    casadi_numpy_mode()
    v, lim = env_cfg.vehicle, env_cfg.limits
    ts = cfg.ts
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    walls = cfg.formulation == "exact" and env_cfg.openings.observe
    nps = NMPC_WALL_PARAMS.dim if walls else NPS
    ps = ca.SX.sym("ps", nps)

    # --- dynamics: the env's formulas, RK4 with zero-order hold -----------------------------
    def f(s, T, phi_d, theta_d):
        vx, vy, vz, phi, theta = s[X_VEL], s[X_VEL + 1], s[X_VEL + 2], s[X_ATT], s[X_ATT + 1]
        ax, ay, az = translational_accel(vx, vy, vz, phi, theta, T, v.gravity, *v.drag)
        dphi, dtheta = attitude_rates(phi, theta, phi_d, theta_d, v.gain_roll, v.gain_pitch,
                                      v.tau_roll, v.tau_pitch)
        return ca.vertcat(vx, vy, vz, ax, ay, az, dphi, dtheta)

    s = x[:X_ARMS]                   # position, velocity, attitude: the integrated part
    cmd = u[U_THRUST], u[U_ROLL], u[U_PITCH]
    k1 = f(s, *cmd)
    k2 = f(s + 0.5 * ts * k1, *cmd)
    k3 = f(s + 0.5 * ts * k2, *cmd)
    k4 = f(s + ts * k3, *cmd)
    s_next = s + ts / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    # the servos reach their targets (the rate rows bound the move); the command becomes `last`
    F = ca.Function("F", [x, u], [ca.vertcat(s_next, u[NMPC_INPUT["arms"]], u[U_THRUST:U_ARMS])],
                    ["x", "u"], ["x_next"])

    # --- cost ---------------------------------------------------------------------------------
    W = cfg.weights
    qu = _dm([W["input"]["thrust"], W["input"]["roll"], W["input"]["pitch"]]
                  + [W["input"]["arms"]] * 4)
    qdu = _dm([W["rate"]["thrust"], W["rate"]["roll"], W["rate"]["pitch"]]
                   + [W["rate"]["arms"]] * 4)
    qx = _dm(W["state"])
    qc = _dm(W["centre"])
    u_ref = np.array([v.gravity, 0.0, 0.0] + [math.pi / 4] * 4)
    u_prev = ca.vertcat(x[NMPC_STATE["last_command"]], x[NMPC_STATE["arms"]])
    arm_ref = ps[NMPC_WALL_PARAMS["arm_ref"]] if walls else ca.repmat(ps[PS_ARM], 4, 1)
    u_ref_k = ca.vertcat(ca.DM(u_ref[:3]), arm_ref)
    du = u - u_ref_k
    dd = u - u_prev
    L = ca.Function("L", [x, u, ps], [ca.dot(qu * du, du) + ca.dot(qdu * dd, dd)])
    x_ref = ca.vertcat(ps[NMPC_PARAMS["goal"]], ca.DM.zeros(X_ARMS - X_VEL))
    dx = x[:X_ARMS] - x_ref
    if walls:
        # the pull onto the crossing line: the lateral weight on the offset across it (for an
        # upright wall crossed along x, the paper's Qc)
        d = ps[NMPC_WALL_PARAMS["direction"]]
        dc = x[NMPC_STATE["position"]] - ps[NMPC_WALL_PARAMS["cross"]]
        dc = dc - ca.dot(dc, d) * d
        state_cost = ca.dot(qx * dx, dx) + ps[PW_QC] * float(W["centre"][1]) * ca.dot(dc, dc)
    else:
        centre = ps[NMPC_PARAMS["centre"]]
        dc = x[NMPC_STATE["position"]] - centre
        state_cost = ca.dot(qx * dx, dx) + ps[PS_QC] * ca.dot(qc * dc, dc)

    # --- rate bounds (stage-local thanks to the augmented state) -------------------------------
    R = ca.Function("R", [x, u], [ca.vertcat(u[NMPC_INPUT["arms"]] - x[NMPC_STATE["arms"]],
                                             u[U_ROLL] - x[X_CMD + U_ROLL],
                                             u[U_PITCH] - x[X_CMD + U_PITCH])])
    move = lim.servo_rate * ts
    rate_bound = np.empty(NMPC_RATE.dim)
    rate_bound[NMPC_RATE["arms"]] = move
    rate_bound[R_ROLL], rate_bound[R_PITCH] = lim.roll_step, lim.pitch_step
    u_lb = np.array([lim.thrust[0], -lim.roll_max, -lim.pitch_max] + [lim.arm_range[0]] * 4)
    u_ub = np.array([lim.thrust[1], lim.roll_max, lim.pitch_max] + [lim.arm_range[1]] * 4)

    cyl = ps[PS_CYL]
    ha, hb, ht = ps[PS_A], ps[PS_B], ps[PS_HT]
    G = P = None
    penalty = 0.0
    if cfg.formulation == "paper":
        o = cfg.paper
        tight, norm = float(o["tighten"]), bool(o["normalise"])
        d_safe = float(o["d_safe"])
        ra, rb = ha - tight, hb - tight
        yo, zo = x[X_POS + 1] - centre[1], x[X_POS + 2] - centre[2]
        # [h]_+ factors of the paper; each scaled to ~1 inside the wall when `normalise`
        hxmin = _hinge(x[X_POS] - centre[0] + ht)
        hxmax = _hinge(-(x[X_POS] - centre[0]) + ht)
        if norm:
            hxmin, hxmax = hxmin / ht, hxmax / ht
        h_cyl = _hinge(yo * yo + zo * zo - ra * ra)
        h_rect = _hinge(yo - ra) + _hinge(-yo - ra) + _hinge(zo - rb) + _hinge(-zo - rb)
        if norm:
            h_cyl, h_rect = h_cyl / (ra * ra), h_rect / ca.fmin(ra, rb)
        c_hole = (cyl * h_cyl + (1 - cyl) * h_rect) * hxmin * hxmax
        w_obs = 2.0 * ra
        rf, rr = lateral_widths([x[X_ARMS + i] for i in range(4)], v.half_width, v.half_length,
                                v.arm_length)
        hd = _hinge(d_safe - ca.norm_2(dc))
        ef, er = _hinge(rf - w_obs), _hinge(rr - w_obs)
        if norm:
            hd, ef, er = hd / d_safe, ef / w_obs, er / w_obs
        P = ca.Function("P", [x, ps], [ca.vertcat(c_hole, hd * ef, hd * er)])
        penalty = float(o["penalty"])
        M = ca.Function("M", [x, ps], [state_cost])
    elif walls:
        G = _wall_rows(x, ps, env_cfg, float(cfg.exact["funnel_gain"]))
        M = ca.Function("M", [x, ps], [state_cost])
    else:
        o = cfg.exact
        margin, slab, gain = float(o["margin"]), float(o["slab_margin"]), float(o["funnel_gain"])
        pts, is_tip = vehicle_points_sym(x, env_cfg)
        # Active while any part of the vehicle can be in the slab: the centre within the slab
        # widened by the vehicle's longest reach along x and the sampling margin. Activating per
        # point would not do: an arm whose root is in the slab and whose tip is not can cut the rim.
        reach_x = v.front_extent
        out = _hinge(_sabs(x[X_POS] - centre[0]) - (ht + slab + reach_x))
        relax = gain * out * out                   # 0 inside the band, grows outside
        g = []
        for (qx_, qy_, qz_), tip in zip(pts, is_tip):
            m = margin + (v.prop_radius if tip else 0.0)
            dy, dz = qy_ - centre[1], qz_ - centre[2]
            radial = ca.sqrt(dy * dy + dz * dz + 1e-8) - (ha - m)
            g.append(cyl * radial + (1 - cyl) * (_sabs(dy) - (ha - m)) - relax)
            g.append(cyl * (-1.0) + (1 - cyl) * (_sabs(dz) - (hb - m)) - relax)
        G = ca.Function("G", [x, ps], [ca.vertcat(*g)])
        M = ca.Function("M", [x, ps], [state_cost])
    return OCP(F=F, L=L, M=M, G=G, P=P, R=R, rate_bound=rate_bound, u_lb=u_lb, u_ub=u_ub,
               u_ref=u_ref, penalty=penalty, N=cfg.horizon, ts=ts, formulation=cfg.formulation,
               nps=nps, walls=walls)


def _wall_rows(x, ps, env_cfg: EnvConfig, gain: float) -> ca.Function:
    """``G(x, ps) <= 0`` of the wall formulation: every half-plane of each set for the set's
    points (the 8 body corners; each arm's root and tip), relaxed by ``gain * o^2`` where the
    centre is ``o`` beyond the band about the wall's mid-plane (docs/nmpc.md, "Walls")."""
    v = env_cfg.vehicle
    w, l = v.half_width, v.half_length
    pts, is_tip = vehicle_points_sym(x, env_cfg)
    px, py, pz, phi, theta = x[X_POS], x[X_POS + 1], x[X_POS + 2], x[X_ATT], x[X_ATT + 1]
    roots = []
    for bx, by in ((-w, l), (-w, -l), (w, -l), (w, l)):
        d = _rotate(bx, by, 0.0, phi, theta)
        roots.append((px + d[0], py + d[1], pz + d[2]))
    tips = [q for q, t in zip(pts, is_tip) if t]
    corners = [q for q, t in zip(pts, is_tip) if not t]
    n, c = ps[NMPC_WALL_PARAMS["normal"]], ps[NMPC_WALL_PARAMS["centre"]]
    depth = ca.dot(n, x[NMPC_STATE["position"]] - c)
    out = _hinge(_sabs(depth) - ps[PW_BAND])
    relax = gain * out * out
    groups = [corners] + [[roots[i], tips[i]] for i in range(4)]
    g = []
    base = PW_PLANES
    for group in groups:
        for h in range(PLANES):
            wv = ps[base:base + 3]
            for j, q in enumerate(group):
                g.append(wv[0] * q[0] + wv[1] * q[1] + wv[2] * q[2] - ps[base + 3 + j] - relax)
            base += 3 + len(group)
    return ca.Function("G", [x, ps], [ca.vertcat(*g)])
