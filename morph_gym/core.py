"""The batched simulator core: state in arrays, one compiled step over the batch dimension.

No Gymnasium in here. :class:`Simulator` holds the state of ``num_envs`` vehicles and their
scenarios; both the single env (``num_envs=1``) and the native vector env drive it, so their
per-env results are the same code and bit-identical under the same seeds.

The array layouts (observation, action, state, info) are named once in :mod:`morph_gym.layout`.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from typing import Any, Mapping

import numba
import numpy as np
from numba import njit, prange

from morph_gym.arms import N_POINTS, max_reach
from morph_gym.collision import pose_check, sweep_clearance, sweep_path
from morph_gym.dynamics import (P_ARM, P_G, P_H, P_L, P_PROP, P_TAU_P, P_TAU_R, P_W, P_SERVO,
                                rk4_step, vehicle_param_vector)
from morph_gym.entrances import (E_A, E_B, E_FRAME, E_GENERAL, E_NV, E_PASSABLE, E_RATIO, E_T,
                                 E_TYPE, E_VY, E_VZ, E_X, E_Y, E_Z, N_ECOLS, POLYGON, slabs_meet,
                                 Scenario, draws_per_scenario, limit_vector, opening_ratio_kernel,
                                 openings_vector, pack_entrances, pack_goals, randomization_vector,
                                 sample_into, sample_irregular_into, scenario_from_arrays,
                                 start_speed)
from morph_gym.dynamics.rigid_body import PLANT_SCALES as RB_PLANT_SCALES
from morph_gym.dynamics.rigid_body import Q_LAT as RB_Q_LAT
from morph_gym.dynamics.rigid_body import Q_SJ as RB_Q_SJ
from morph_gym.dynamics.rigid_body import Q_SKF as RB_Q_SKF
from morph_gym.dynamics.rigid_body import Q_SMA as RB_Q_SMA
from morph_gym.dynamics.rigid_body import Q_SMB as RB_Q_SMB
from morph_gym.dynamics.rigid_body import Q_SMM as RB_Q_SMM
from morph_gym.dynamics.rigid_body import Q_SR as RB_Q_SR
from morph_gym.dynamics.rigid_body import Q_TP as RB_Q_TP
from morph_gym.dynamics.rigid_body import Q_TR as RB_Q_TR
from morph_gym.dynamics.rigid_body import N_STATE as RB_STATE_DIM
from morph_gym.dynamics.rigid_body import check_params as check_rigid_body
from morph_gym.dynamics.rigid_body import euler_angles, latency_range, param_vector, rest_state
from morph_gym.dynamics.rigid_body import step_path as rb_step_path
from morph_gym.kernel_cache import cold_kernels, drop_stale_kernel_cache
from morph_gym.layout import (A_ARMS, A_PITCH, A_ROLL, A_THRUST, ACTION_DIM, I_CLEARANCE,
                              I_COLLISION, I_DENT, I_DGOAL, I_GOAL, I_GROUND, I_HELD, I_OUT,
                              I_PASSABLE, I_PASSED, I_R_COLLISION, I_R_EFFORT, I_R_GOAL, I_R_HOLD,
                              I_R_MORPH, I_R_PASS, I_R_PROGRESS, I_R_SMOOTH, I_RATIO, I_SUBSTEPS,
                              I_SUCCESS, I_WF, I_WR, INFO_KERNEL, INFO_TYPES, N_INFO, O_ARMS, O_ATT, O_CMD,
                              O_ENT, O_GOAL, O_SIZE, O_THICK, O_TYPE, O_VEL, OBS, OBS_DIM,
                              OBS_HIGH, OBS_LOW, OBS_WALL_DIM, OBS_WALL_HIGH, OBS_WALL_LOW,
                              OW_AXIS, OW_NORMAL, OW_NV, OW_POLYGON, OW_VERTS, PO_ARMS, PO_POS,
                              PO_QUAT, PO_VEL, POLYGON_VERTICES, POSE_DIM,
                              S_ARMS, S_ATT, S_POS, S_VEL, ST_ARMS, ST_POS, ST_VEL, START,
                              STATE_DIM)
from morph_gym.params import GOAL_SEQUENCING, EnvConfig, finite_number
from morph_gym.system import ThreadChoice, TorchThreadGuard

__all__ = ["Simulator", "OBS_FIELDS", "OBS_DIM", "OBS_LOW", "OBS_HIGH", "ACTION_DIM",
           "action_to_command", "command_to_action", "config_vector", "config_hash",
           "SIM_CONFIG_SECTIONS"]

OBS_FIELDS = OBS.fields
_NP_TYPES = {bool: np.bool_, int: np.int64, float: np.float64}
_INFO_CAST = tuple((c, f.name, _NP_TYPES[INFO_TYPES[f.name]]) for c, f in enumerate(INFO_KERNEL))

# Layout of the config vector read by the kernels.
(C_DT, C_TMIN, C_TMAX, C_RMAX, C_PMAX, C_RSTEP, C_PSTEP, C_ALO, C_AHI, C_GTOL,
 C_BXL, C_BYL, C_BZL, C_BXH, C_BYH, C_BZH, C_STOP, C_HOLD, C_HOLD_RANGE, C_CTOL,
 C_TERM_COLL, C_GOAL_SEQ, W_PROGRESS, W_PASS, W_GOAL, W_COLLISION, W_MORPH, W_EFFORT, W_SMOOTH,
 W_HOLD, N_CONFIG) = range(31)

_QUARTER = math.pi / 4
# Batches at least this large may be stepped on all of numba's threads (numba.set_num_threads, or
# the NUMBA_NUM_THREADS environment variable, bounds them); smaller ones on one. Each simulator
# times its serial and parallel calls and runs the faster (system.ThreadChoice): on a busy machine,
# or a batch too small to share, one thread wins. After PROBE_EVERY calls it runs the other once
# (the wait doubles while the other loses).
PARALLEL_MIN_ENVS = 64
PROBE_EVERY = 50


def config_vector(cfg: EnvConfig) -> np.ndarray:
    """Pack the limits, sim settings and reward weights into the kernels' config vector."""
    lim, sim, rw = cfg.limits, cfg.sim, cfg.reward
    if not lim.thrust[0] <= cfg.vehicle.gravity <= lim.thrust[1]:
        raise ValueError(f"limits.thrust: {lim.thrust} must contain hover thrust "
                         f"{cfg.vehicle.gravity} (the zero action is hover)")
    c = np.zeros(N_CONFIG)
    c[C_DT] = sim.dt
    c[C_TMIN], c[C_TMAX] = lim.thrust
    c[C_RMAX], c[C_PMAX], c[C_RSTEP], c[C_PSTEP] = (lim.roll_max, lim.pitch_max, lim.roll_step,
                                                     lim.pitch_step)
    c[C_ALO], c[C_AHI] = lim.arm_range
    c[C_GTOL] = sim.goal_tolerance
    c[C_BXL:C_BZL + 1] = sim.flight_box_low
    c[C_BXH:C_BZH + 1] = sim.flight_box_high
    c[C_STOP], c[C_HOLD], c[C_HOLD_RANGE] = sim.stop_speed, sim.hold_distance, sim.hold_range
    c[C_CTOL] = sim.collision_tolerance
    c[C_TERM_COLL] = 1.0 if sim.terminate_on_collision else 0.0
    c[C_GOAL_SEQ] = float(GOAL_SEQUENCING.index(sim.goal_sequencing))
    c[W_PROGRESS], c[W_PASS], c[W_GOAL], c[W_COLLISION] = (rw.progress, rw.pass_bonus,
                                                            rw.goal_bonus, rw.collision)
    c[W_MORPH], c[W_EFFORT], c[W_SMOOTH], c[W_HOLD] = rw.morph, rw.effort, rw.smooth, rw.hold
    return c


@njit(cache=True)
def _thrust_from_action(a, g, tmin, tmax):
    return g + a * (tmax - g) if a >= 0.0 else g + a * (g - tmin)


@njit(cache=True)
def _action_from_thrust(t, g, tmin, tmax):
    if t >= g:
        return (t - g) / (tmax - g) if tmax > g else 0.0
    return (t - g) / (g - tmin) if g > tmin else 0.0


def action_to_command(action: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """Map a normalised action (7,) to ``[T, phi_d, theta_d, ths1..ths4]`` (before rate limits)."""
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    lim, g = cfg.limits, cfg.vehicle.gravity
    out = np.empty(7)
    out[0] = _thrust_from_action(a[0], g, lim.thrust[0], lim.thrust[1])
    out[1], out[2] = a[1] * lim.roll_max, a[2] * lim.pitch_max
    out[3:] = np.clip(_QUARTER * (1.0 + a[3:]), lim.arm_range[0], lim.arm_range[1])
    return out


def command_to_action(command: np.ndarray, cfg: EnvConfig) -> np.ndarray:
    """Inverse of :func:`action_to_command`: physical command (7,) to a normalised action."""
    u = np.asarray(command, dtype=float)
    lim, g = cfg.limits, cfg.vehicle.gravity
    a = np.empty(7)
    a[0] = _action_from_thrust(u[0], g, lim.thrust[0], lim.thrust[1])
    a[1], a[2] = u[1] / lim.roll_max, u[2] / lim.pitch_max
    a[3:] = u[3:] / _QUARTER - 1.0
    return np.clip(a, -1.0, 1.0)


@njit(cache=True)
def _pass_x(i, k, P, ents):
    """x beyond which env ``i``'s centre has the whole vehicle behind (upright) entrance ``k``'s
    wall."""
    p = P[i]
    return ents[i, k, E_X] + 0.5 * ents[i, k, E_T] + p[P_L] + p[P_ARM] + p[P_PROP]


@njit(cache=True)
def _depth(i, k, S, ents):
    """Signed distance of env ``i``'s centre from entrance ``k``'s mid-plane along its normal."""
    d = 0.0
    for c in range(3):
        d += ents[i, k, E_FRAME + c] * (S[i, S_POS + c] - ents[i, k, E_X + c])
    return d


@njit(cache=True)
def _behind(i, k, S, P, ents):
    """Whether env ``i``'s whole vehicle is behind entrance ``k``'s wall: upright, the centre
    beyond :func:`_pass_x`; turned, the centre farther than the vehicle's reach behind the slab."""
    if ents[i, k, E_GENERAL] == 0.0:
        return S[i, 0] > _pass_x(i, k, P, ents)
    return _depth(i, k, S, ents) > 0.5 * ents[i, k, E_T] + max_reach(P[i])


@njit(cache=True)
def _ahead(i, C, n_ent, n_goal, ent_idx, goal_idx):
    """Index of the entrance ahead of env ``i`` on its way to the active goal, ``n_ent[i]`` if
    none: the next entrance not passed; under ``sim.goal_sequencing: goal`` none while an
    intermediate goal (goal ``g`` before the last) lies behind entrance ``g``, already passed."""
    k = ent_idx[i]
    g = goal_idx[i]
    if C[C_GOAL_SEQ] != 0.0 and g < k and g < n_goal[i] - 1:
        return n_ent[i]
    return k


@njit(cache=True)
def _target(i, S, P, C, ents, n_ent, goals, n_goal, ent_idx, goal_idx, out):
    """The point progress is measured towards: before an impassable wall, a hold point in front
    of it; before a passable one, the pass point on its axis just behind it (where the entrance
    counts as passed), so that progress leads through the hole; then the goal. A turned wall's
    points lie on its normal through the centre."""
    k = _ahead(i, C, n_ent, n_goal, ent_idx, goal_idx)
    if k < n_ent[i]:
        if ents[i, k, E_GENERAL] != 0.0:
            t = 0.5 * ents[i, k, E_T]
            off = -(t + C[C_HOLD]) if ents[i, k, E_PASSABLE] == 0.0 else \
                t + max_reach(P[i]) + 0.05
            for c in range(3):
                out[c] = ents[i, k, E_X + c] + off * ents[i, k, E_FRAME + c]
            return
        if ents[i, k, E_PASSABLE] == 0.0:
            out[0] = ents[i, k, E_X] - 0.5 * ents[i, k, E_T] - C[C_HOLD]
        else:
            out[0] = _pass_x(i, k, P, ents) + 0.05
        out[1] = ents[i, k, E_Y]
        out[2] = ents[i, k, E_Z]
    else:
        g = goal_idx[i]
        out[0], out[1], out[2] = goals[i, g, 0], goals[i, g, 1], goals[i, g, 2]


@njit(cache=True)
def _dist(S, i, q):
    dx, dy, dz = q[0] - S[i, 0], q[1] - S[i, 1], q[2] - S[i, 2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def _observe(i, S, C, cmd, ents, n_ent, goals, n_goal, ent_idx, goal_idx, obs):
    g = goal_idx[i]
    for c in range(3):
        obs[i, O_GOAL + c] = goals[i, g, c] - S[i, S_POS + c]
        obs[i, O_VEL + c] = S[i, S_VEL + c]
    for c in range(2):
        obs[i, O_ATT + c] = S[i, S_ATT + c]
    for c in range(4):
        obs[i, O_ARMS + c] = S[i, S_ARMS + c]
    k = _ahead(i, C, n_ent, n_goal, ent_idx, goal_idx)
    if k < n_ent[i]:
        obs[i, O_ENT] = ents[i, k, E_X] - S[i, S_POS]
        obs[i, O_ENT + 1] = ents[i, k, E_Y] - S[i, S_POS + 1]
        obs[i, O_ENT + 2] = ents[i, k, E_Z] - S[i, S_POS + 2]
        kind = ents[i, k, E_TYPE]
        obs[i, O_TYPE] = 1.0 if kind == 0.0 else 0.0
        obs[i, O_TYPE + 1] = 1.0 if kind == 1.0 else 0.0
        obs[i, O_SIZE] = 2.0 * ents[i, k, E_A]
        obs[i, O_SIZE + 1] = 2.0 * ents[i, k, E_B]
        obs[i, O_THICK] = ents[i, k, E_T]
    else:
        for c in range(O_ENT, O_THICK + 1):
            obs[i, c] = 0.0
    for c in range(ACTION_DIM):
        obs[i, O_CMD + c] = cmd[i, c]
    if obs.shape[1] == OBS_WALL_DIM:
        _observe_wall(i, ents, n_ent, k, obs)
    for c in range(obs.shape[1]):
        obs[i, c] = min(max(obs[i, c], OBS_WALL_LOW[c]), OBS_WALL_HIGH[c])


@njit(cache=True)
def _observe_wall(i, ents, n_ent, k, obs):
    """The wall part of :data:`morph_gym.layout.OBS_WALL`: the normal and width axis of entrance
    ``k`` (the next one), the polygon flag, its vertex count and vertices."""
    for c in range(OW_NORMAL, OBS_WALL_DIM):
        obs[i, c] = 0.0
    if k >= n_ent[i]:
        return
    e = ents[i, k]
    for c in range(3):
        obs[i, OW_NORMAL + c] = e[E_FRAME + c]
        obs[i, OW_AXIS + c] = e[E_FRAME + 3 + c]
    if e[E_TYPE] == POLYGON:
        obs[i, OW_POLYGON] = 1.0
        nv = int(e[E_NV])
        obs[i, OW_NV] = nv
        for j in range(min(nv, POLYGON_VERTICES)):
            obs[i, OW_VERTS + 2 * j] = e[E_VY + j]
            obs[i, OW_VERTS + 2 * j + 1] = e[E_VZ + j]


@njit(cache=True)
def _evaluate(i, S, P, C, ents, n_ent, goals, n_goal, ent_idx, goal_idx, n_contact, sweep, info):
    """Flags, passing, goal switching and success of env ``i`` at its current state.

    Failure is wall contact, ground contact or leaving the flight box. With
    ``sim.terminate_on_collision`` off, wall contact ends nothing (it is counted in
    ``n_contact`` and voids success); ground contact and leaving the box still end the episode.
    Returns ``(entrances passed now, final goal reached, failed, ends, held)``.
    """
    clearance = sweep[0]
    collided = clearance < 0.0
    ground = sweep[1] <= 0.0
    out = False
    for c in range(3):
        if S[i, c] < C[C_BXL + c] or S[i, c] > C[C_BXH + c]:
            out = True
    failed = collided or ground or out
    ends = ground or out or (collided and C[C_TERM_COLL] != 0.0)
    if collided:
        n_contact[i] += 1
    k = ent_idx[i]
    passed = 0
    while (not ends) and k < n_ent[i] and _behind(i, k, S, P, ents):
        k += 1
        passed += 1
    ent_idx[i] = k
    last = n_goal[i] - 1
    if C[C_GOAL_SEQ] == 0.0:
        # "entrance": goal k once k entrances are passed; past the last entrance, each goal
        # until it is reached
        g = max(goal_idx[i], min(k, last))
        dg = _dist(S, i, goals[i, g])
        while k >= n_ent[i] and g < last and dg <= C[C_GTOL]:
            g += 1
            dg = _dist(S, i, goals[i, g])
    else:
        # "goal": each goal until it is reached, whatever was passed (the paper's sequence)
        g = goal_idx[i]
        dg = _dist(S, i, goals[i, g])
        while g < last and dg <= C[C_GTOL]:
            g += 1
            dg = _dist(S, i, goals[i, g])
    goal_idx[i] = g
    reached = (not ends) and k >= n_ent[i] and g == last and dg <= C[C_GTOL]
    held = False
    passable = True
    dent = np.inf
    ratio = np.inf
    if k < n_ent[i]:
        passable = ents[i, k, E_PASSABLE] != 0.0
        if ents[i, k, E_GENERAL] != 0.0:
            ratio = ents[i, k, E_RATIO]
        else:
            ratio = opening_ratio_kernel(ents[i, k, E_TYPE], ents[i, k, E_A], ents[i, k, E_B],
                                         P[i, P_W], P[i, P_H], P[i, P_PROP])
        dx = ents[i, k, E_X] - S[i, 0]
        dy = ents[i, k, E_Y] - S[i, 1]
        dz = ents[i, k, E_Z] - S[i, 2]
        dent = math.sqrt(dx * dx + dy * dy + dz * dz)
        if not passable and not failed:
            speed = math.sqrt(S[i, S_VEL] ** 2 + S[i, S_VEL + 1] ** 2 + S[i, S_VEL + 2] ** 2)
            if ents[i, k, E_GENERAL] != 0.0:                       # centre to the face
                gap = -_depth(i, k, S, ents) - 0.5 * ents[i, k, E_T]
            else:
                gap = ents[i, k, E_X] - 0.5 * ents[i, k, E_T] - S[i, S_POS]
            held = speed < C[C_STOP] and 0.0 < gap <= C[C_HOLD_RANGE]
    info[i, I_SUCCESS] = 1.0 if (reached or held) and n_contact[i] == 0 else 0.0
    info[i, I_COLLISION] = 1.0 if collided else 0.0
    info[i, I_GROUND] = 1.0 if ground else 0.0
    info[i, I_OUT] = 1.0 if out else 0.0
    info[i, I_PASSABLE] = 1.0 if passable else 0.0
    info[i, I_PASSED] = k
    info[i, I_CLEARANCE] = clearance
    info[i, I_WF] = sweep[3]
    info[i, I_WR] = sweep[4]
    info[i, I_DGOAL] = dg
    info[i, I_DENT] = dent
    info[i, I_SUBSTEPS] = sweep[2]
    info[i, I_HELD] = 1.0 if held else 0.0
    info[i, I_GOAL] = g
    info[i, I_RATIO] = ratio
    return passed, reached, failed, ends, held


@njit(cache=True)
def _commands(i, actions, C, g, cmd, a, servo):
    """Env ``i``'s action clipped into ``a``, its commands with the paper's per-step rate bounds
    on roll and pitch, and the servo targets into ``servo``; ``cmd`` (the observed command)
    updated. Returns ``(thrust, phi_d, theta_d)``."""
    for c in range(ACTION_DIM):
        a[c] = min(max(actions[i, c], -1.0), 1.0)
    thrust = _thrust_from_action(a[A_THRUST], g, C[C_TMIN], C[C_TMAX])
    prev_phi = cmd[i, A_ROLL] * C[C_RMAX]
    prev_theta = cmd[i, A_PITCH] * C[C_PMAX]
    phi_d = min(max(a[A_ROLL] * C[C_RMAX], prev_phi - C[C_RSTEP]), prev_phi + C[C_RSTEP])
    theta_d = min(max(a[A_PITCH] * C[C_PMAX], prev_theta - C[C_PSTEP]),
                  prev_theta + C[C_PSTEP])
    for m in range(4):
        target = min(max(_QUARTER * (1.0 + a[A_ARMS + m]), C[C_ALO]), C[C_AHI])
        servo[m] = target
        cmd[i, A_ARMS + m] = target / _QUARTER - 1.0
    cmd[i, A_THRUST] = a[A_THRUST]
    cmd[i, A_ROLL] = phi_d / C[C_RMAX]
    cmd[i, A_PITCH] = theta_d / C[C_PMAX]
    return thrust, phi_d, theta_d


@njit(cache=True)
def _finish(i, s1, a, sweep, tgt, P, C, S, cmd, last_action, ents, n_ent, goals, n_goal,
            ent_idx, goal_idx, n_contact, active, obs, reward, terminated, info):
    """Env ``i`` moved to state ``s1`` (its motion checked into ``sweep``): flags, the reward
    and its terms, termination and the observation."""
    _target(i, S, P, C, ents, n_ent, goals, n_goal, ent_idx, goal_idx, tgt)
    d0 = _dist(S, i, tgt)
    for c in range(STATE_DIM):
        S[i, c] = s1[c]
    d1 = _dist(S, i, tgt)
    passed, reached, failed, ends, held = _evaluate(i, S, P, C, ents, n_ent, goals, n_goal,
                                                    ent_idx, goal_idx, n_contact, sweep, info)
    morph = 0.0
    for m in range(4):
        morph += (s1[S_ARMS + m] - _QUARTER) ** 2
    effort = 0.0
    smooth = 0.0
    for c in range(ACTION_DIM):
        effort += a[c] * a[c]
        smooth += (a[c] - last_action[i, c]) ** 2
        last_action[i, c] = a[c]
    # the reward's terms (info), then their sum
    info[i, I_R_PROGRESS] = C[W_PROGRESS] * (d0 - d1)
    info[i, I_R_PASS] = C[W_PASS] * passed
    info[i, I_R_GOAL] = C[W_GOAL] if reached else 0.0
    info[i, I_R_COLLISION] = -C[W_COLLISION] if failed else 0.0
    info[i, I_R_HOLD] = C[W_HOLD] if held else 0.0
    info[i, I_R_MORPH] = -C[W_MORPH] * morph / 4.0
    info[i, I_R_EFFORT] = -C[W_EFFORT] * effort / ACTION_DIM
    info[i, I_R_SMOOTH] = -C[W_SMOOTH] * smooth / ACTION_DIM
    # the terms in the historical order; adding a zero or a negated term is exact, so the
    # total is the same float as term-by-term accumulation
    reward[i] = (info[i, I_R_PROGRESS] + info[i, I_R_PASS] + info[i, I_R_GOAL]
                 + info[i, I_R_COLLISION] + info[i, I_R_HOLD]
                 + (info[i, I_R_MORPH] + info[i, I_R_EFFORT] + info[i, I_R_SMOOTH]))
    terminated[i] = ends or reached
    if terminated[i]:
        active[i] = False
    _observe(i, S, C, cmd, ents, n_ent, goals, n_goal, ent_idx, goal_idx, obs)


@njit(cache=True)
def _step_scratch():
    """A step's scratch: the new state, the sweep's points and results, the progress target,
    the servo targets and the clipped action."""
    return (np.empty(STATE_DIM), np.empty((N_POINTS, 3)), np.empty((N_POINTS, 3)),
            np.empty((N_POINTS, 3)), np.empty(5), np.empty(3), np.empty(4), np.empty(ACTION_DIM))


@njit(cache=True)
def _step_range(lo, hi, P, C, S, cmd, last_action, ents, n_ent, goals, n_goal, ent_idx,
                goal_idx, n_contact, active, actions, obs, reward, terminated, info):
    """Step envs ``lo..hi-1`` on the paper model (scratch allocated once per call, nothing per
    env)."""
    s0 = np.empty(STATE_DIM)
    s1, pts0, pts1, geo, sweep, tgt, servo, a = _step_scratch()
    work = np.empty((5, 8))
    dt = C[C_DT]
    for i in range(lo, hi):
        if not active[i]:
            continue
        p = P[i]
        thrust, phi_d, theta_d = _commands(i, actions, C, p[P_G], cmd, a, servo)
        for c in range(STATE_DIM):
            s0[c] = S[i, c]
        rk4_step(s0[:S_ARMS], thrust, phi_d, theta_d, p, dt, s1[:S_ARMS], work)
        # each servo slews at servo_rate towards its target and stops there (mid-step if it is
        # closer than servo_rate * dt); the sweep follows the same path
        max_move = p[P_SERVO] * dt
        for m in range(4):
            s1[S_ARMS + m] = s0[S_ARMS + m] + min(max(servo[m] - s0[S_ARMS + m], -max_move),
                                                  max_move)
        sweep_clearance(s0, s1, servo, dt, p, ents[i], n_ent[i], p[P_SERVO], C[C_CTOL],
                        pts0, pts1, geo, sweep)
        _finish(i, s1, a, sweep, tgt, P, C, S, cmd, last_action, ents, n_ent, goals, n_goal,
                ent_idx, goal_idx, n_contact, active, obs, reward, terminated, info)


@njit(cache=True)
def _step_range_rigid(lo, hi, P, Q, C, S, X, delay, cmd, last_action, ents, n_ent, goals,
                      n_goal, ent_idx, goal_idx, n_contact, active, actions, obs, reward,
                      terminated, info, servo_delay, substeps):
    """Step envs ``lo..hi-1`` on the rigid-body model: the commands through the actuation delay
    (``delay[i]``, newest first; the env's latency ``Q[i, Q_LAT]`` steps, then the servos'
    ``servo_delay``), ``substeps`` physics steps of ``X[i]``, the collision sweep
    along their poses, then the state the rest of the env reads (the box's centre, its
    velocity, roll and pitch, the servo angles)."""
    s1, pts0, pts1, geo, sweep, tgt, servo, a = _step_scratch()
    applied = np.empty(ACTION_DIM)
    path = np.empty((substeps + 1, POSE_DIM))
    dt = C[C_DT]
    for i in range(lo, hi):
        if not active[i]:
            continue
        p = P[i]
        thrust, phi_d, theta_d = _commands(i, actions, C, p[P_G], cmd, a, servo)
        for r in range(delay.shape[1] - 1, 0, -1):
            for c in range(ACTION_DIM):
                delay[i, r, c] = delay[i, r - 1, c]
        delay[i, 0, 0], delay[i, 0, 1], delay[i, 0, 2] = thrust, phi_d, theta_d
        for m in range(4):
            delay[i, 0, 3 + m] = servo[m]
        latency = int(Q[i, RB_Q_LAT])
        for c in range(3):
            applied[c] = delay[i, latency, c]
        for m in range(4):
            applied[3 + m] = delay[i, latency + servo_delay, 3 + m]
        rb_step_path(X[i], applied, Q[i], dt, substeps, path)
        sweep_path(path, dt, p, ents[i], n_ent[i], C[C_CTOL], pts0, pts1, geo, sweep)
        end = path[substeps]
        for c in range(3):
            s1[S_POS + c] = end[PO_POS + c]
            s1[S_VEL + c] = end[PO_VEL + c]
        phi, theta, _ = euler_angles(end[PO_QUAT], end[PO_QUAT + 1], end[PO_QUAT + 2],
                                     end[PO_QUAT + 3])
        s1[S_ATT], s1[S_ATT + 1] = phi, theta
        for m in range(4):
            s1[S_ARMS + m] = end[PO_ARMS + m]
        _finish(i, s1, a, sweep, tgt, P, C, S, cmd, last_action, ents, n_ent, goals, n_goal,
                ent_idx, goal_idx, n_contact, active, obs, reward, terminated, info)


@njit(cache=True)
def _step_rigid_serial(P, Q, C, S, X, delay, cmd, last_action, ents, n_ent, goals, n_goal,
                       ent_idx, goal_idx, n_contact, active, actions, obs, reward, terminated,
                       info, servo_delay, substeps):
    _step_range_rigid(0, S.shape[0], P, Q, C, S, X, delay, cmd, last_action, ents, n_ent, goals,
                      n_goal, ent_idx, goal_idx, n_contact, active, actions, obs, reward,
                      terminated, info, servo_delay, substeps)


@njit(cache=True, parallel=True)
def _step_rigid_parallel(P, Q, C, S, X, delay, cmd, last_action, ents, n_ent, goals, n_goal,
                         ent_idx, goal_idx, n_contact, active, actions, obs, reward, terminated,
                         info, servo_delay, substeps, n_chunks):
    n = S.shape[0]
    for k in prange(n_chunks):
        _step_range_rigid(k * n // n_chunks, (k + 1) * n // n_chunks, P, Q, C, S, X, delay, cmd,
                          last_action, ents, n_ent, goals, n_goal, ent_idx, goal_idx, n_contact,
                          active, actions, obs, reward, terminated, info, servo_delay, substeps)


@njit(cache=True)
def _place_rigid(idx, start, SCALE, LAT, base_q, g, Q, X, delay):
    """The rigid-body part of a (re)start of envs ``idx`` (each with its row of ``SCALE`` and
    its latency ``LAT``): the parameters, a level vehicle held by its rotors at the start, and a
    command path holding the hover command."""
    for j in range(idx.shape[0]):
        i = idx[j]
        for c in range(base_q.shape[0]):
            Q[i, c] = base_q[c]
        Q[i, RB_Q_TR] *= SCALE[j, 0]
        Q[i, RB_Q_TP] *= SCALE[j, 1]
        Q[i, RB_Q_SR] *= SCALE[j, 2]
        Q[i, RB_Q_SMB] = SCALE[j, 3]
        Q[i, RB_Q_SMA] = SCALE[j, 4]
        Q[i, RB_Q_SMM] = SCALE[j, 5]
        Q[i, RB_Q_SJ] = SCALE[j, 6]
        Q[i, RB_Q_SKF] = SCALE[j, 7]
        Q[i, RB_Q_LAT] = LAT[j]
        rest_state(start[i, ST_POS:ST_POS + 3], start[i, ST_VEL:ST_VEL + 3],
                   start[i, ST_ARMS:ST_ARMS + 4], Q[i], X[i])
        for r in range(delay.shape[1]):
            delay[i, r, 0], delay[i, r, 1], delay[i, r, 2] = g, 0.0, 0.0
            for m in range(4):
                delay[i, r, 3 + m] = start[i, ST_ARMS + m]


@njit(cache=True)
def _step_serial(P, C, S, cmd, last_action, ents, n_ent, goals, n_goal, ent_idx, goal_idx,
                 n_contact, active, actions, obs, reward, terminated, info):
    _step_range(0, S.shape[0], P, C, S, cmd, last_action, ents, n_ent, goals, n_goal, ent_idx,
                goal_idx, n_contact, active, actions, obs, reward, terminated, info)


@njit(cache=True, parallel=True)
def _step_parallel(P, C, S, cmd, last_action, ents, n_ent, goals, n_goal, ent_idx, goal_idx,
                   n_contact, active, actions, obs, reward, terminated, info, n_chunks):
    # envs are independent: chunks give the same numbers whatever the thread count
    n = S.shape[0]
    for k in prange(n_chunks):
        _step_range(k * n // n_chunks, (k + 1) * n // n_chunks, P, C, S, cmd, last_action, ents,
                     n_ent, goals, n_goal, ent_idx, goal_idx, n_contact, active, actions, obs,
                    reward, terminated, info)


@njit(cache=True)
def _reset_eval(i, P, C, S, cmd, ents, n_ent, goals, n_goal, ent_idx, goal_idx, n_contact, obs,
                info):
    """Observation and info of env ``i`` right after it was (re)placed at its start."""
    pts = np.empty((N_POINTS, 3))
    geo = np.empty((N_POINTS, 3))
    sweep = np.empty(5)
    pose_check(S[i], P[i], ents[i], n_ent[i], pts, geo, sweep)
    _evaluate(i, S, P, C, ents, n_ent, goals, n_goal, ent_idx, goal_idx, n_contact, sweep, info)
    for c in range(I_R_PROGRESS, I_R_SMOOTH + 1):
        info[i, c] = 0.0
    _observe(i, S, C, cmd, ents, n_ent, goals, n_goal, ent_idx, goal_idx, obs)


@njit(cache=True)
def _place(i, base, scale, start, P, S, cmd, last_action, ent_idx, goal_idx, n_contact, active,
           terminated, reward):
    for c in range(base.shape[0]):
        P[i, c] = base[c]
    P[i, P_TAU_R] *= scale[0]
    P[i, P_TAU_P] *= scale[1]
    P[i, P_SERVO] *= scale[2]
    for c in range(3):
        S[i, S_POS + c] = start[ST_POS + c]
        S[i, S_VEL + c] = start[ST_VEL + c]
    S[i, S_ATT] = 0.0
    S[i, S_ATT + 1] = 0.0
    for m in range(4):
        S[i, S_ARMS + m] = start[ST_ARMS + m]
    for c in range(ACTION_DIM):
        cmd[i, c] = 0.0
        last_action[i, c] = 0.0
    for m in range(4):
        cmd[i, A_ARMS + m] = start[ST_ARMS + m] / _QUARTER - 1.0
        last_action[i, A_ARMS + m] = cmd[i, A_ARMS + m]
    ent_idx[i] = 0
    n_contact[i] = 0
    goal_idx[i] = 0
    active[i] = True
    terminated[i] = False
    reward[i] = 0.0


@njit(cache=True)
def _reset_range(a, b, idx, U, SCALE, R, RO, LIM, base, C, P, S, start, cmd, last_action, ents,
                 n_ent, goals, n_goal, ent_idx, goal_idx, n_contact, active, terminated, reward,
                 obs, info):
    """Draw a random scenario for envs ``idx[a:b]``, each from its row of uniforms, and place
    it: :func:`~morph_gym.entrances.sample_into`, or with an openings vector ``RO`` (non-empty:
    ``openings.enabled``) :func:`~morph_gym.entrances.sample_irregular_into`."""
    pos = np.empty(3)
    for j in range(a, b):
        i = idx[j]
        if RO.shape[0] > 0:
            n, ng = sample_irregular_into(U[j], R, RO, base, LIM, ents[i], goals[i], pos)
        else:
            n, ng = sample_into(U[j], R, ents[i], goals[i], pos)
        n_ent[i] = n
        n_goal[i] = ng
        for c in range(3):
            start[i, ST_POS + c] = pos[c]
            start[i, ST_VEL + c] = 0.0
        start[i, ST_VEL] = start_speed(U[j], R)
        for m in range(4):
            start[i, ST_ARMS + m] = _QUARTER
        _place(i, base, SCALE[j], start[i], P, S, cmd, last_action, ent_idx, goal_idx, n_contact,
               active, terminated, reward)
        _reset_eval(i, P, C, S, cmd, ents, n_ent, goals, n_goal, ent_idx, goal_idx, n_contact,
                    obs, info)


@njit(cache=True)
def _reset_sampled(idx, U, SCALE, R, RO, LIM, base, C, P, S, start, cmd, last_action, ents,
                   n_ent, goals, n_goal, ent_idx, goal_idx, n_contact, active, terminated, reward,
                   obs, info):
    _reset_range(0, idx.shape[0], idx, U, SCALE, R, RO, LIM, base, C, P, S, start, cmd,
                 last_action, ents, n_ent, goals, n_goal, ent_idx, goal_idx, n_contact, active,
                 terminated, reward, obs, info)


@njit(cache=True, parallel=True)
def _reset_sampled_parallel(idx, U, SCALE, R, RO, LIM, base, C, P, S, start, cmd, last_action,
                            ents, n_ent, goals, n_goal, ent_idx, goal_idx, n_contact, active,
                            terminated, reward, obs, info, n_chunks):
    # each env draws from its own row of uniforms: the same scenarios in any split
    n = idx.shape[0]
    for k in prange(n_chunks):
        _reset_range(k * n // n_chunks, (k + 1) * n // n_chunks, idx, U, SCALE, R, RO, LIM, base,
                     C, P, S, start, cmd, last_action, ents, n_ent, goals, n_goal, ent_idx,
                     goal_idx, n_contact, active, terminated, reward, obs, info)


_KERNELS = ("_step_serial", "_step_parallel", "_reset_sampled", "_reset_sampled_parallel",
            "_reset_eval")
_compiled = False


def ensure_compiled(cfg: EnvConfig) -> None:
    """Compile the kernels once per process, with a spinner when numba's disk cache is cold
    (the first run after installing takes tens of seconds; later runs load the cache)."""
    global _compiled
    if _compiled:
        return
    _compiled = True
    drop_stale_kernel_cache()
    if not cold_kernels([globals()[name] for name in _KERNELS]):
        return
    print("morph-gym: compiling the simulator kernels (first run only, cached on disk; "
          "about a minute) ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    sim = Simulator(cfg, 1, _warm=False)
    sim.reset_random(np.array([0]), np.full((1, sim.draws), 0.5),
                     np.ones((1, len(EPISODE_SCALES))))
    sim.step(np.zeros((1, ACTION_DIM)))
    sim.reset_random(np.array([0]), np.full((1, sim.draws), 0.5),
                     np.ones((1, len(EPISODE_SCALES))))
    with TorchThreadGuard():
        _step_parallel(sim.P, sim.C, sim.S, sim.cmd, sim.last_action, sim.ents, sim.n_ent,
                       sim.goals, sim.n_goal, sim.ent_idx, sim.goal_idx, sim.n_contact,
                       sim.active, np.zeros((1, ACTION_DIM)), sim.obs, sim.reward,
                       sim.terminated, sim.info, 1)
        _reset_sampled_parallel(np.array([0]), np.full((1, sim.draws), 0.5),
                                np.ones((1, len(EPISODE_SCALES))), sim.R, sim.RO, sim.LIM,
                                sim.base_params, sim.C, sim.P, sim.S, sim.start, sim.cmd,
                                sim.last_action, sim.ents, sim.n_ent, sim.goals, sim.n_goal,
                                sim.ent_idx, sim.goal_idx, sim.n_contact, sim.active,
                                sim.terminated, sim.reward, sim.obs, sim.info, 1)
    print(f"morph-gym: kernels compiled in {time.perf_counter() - t0:.0f} s", file=sys.stderr,
          flush=True)


# The per-episode parameter scales a reset takes, in this order (1 each: the nominal vehicle);
# the masses, inertia and motor constant only in the rigid-body model (its plant scales).
EPISODE_SCALES = ("tau_roll", "tau_pitch", "servo_rate", "body_mass", "arm_mass", "motor_mass",
                  "inertia", "motor_constant")
_RIGID_SCALES = EPISODE_SCALES[3:]
_SCALE_COLUMNS = (P_TAU_R, P_TAU_P, P_SERVO)


# The config sections a simulator row continues under (dynamics, limits, collision, reward,
# actuator noise, the opening tier and its observation). Not ``randomization`` (it shapes only the
# scenarios drawn at later resets, and the curriculum changes its difficulty during training), nor
# ``observation`` and ``sensors`` (what the env shows of the state, not the state).
SIM_CONFIG_SECTIONS = ("vehicle", "limits", "sim", "reward", "noise", "openings", "dynamics")


def config_hash(cfg: EnvConfig, sections: tuple[str, ...] | None = None,
                drop: tuple[tuple[str, str], ...] = ()) -> int:
    """A fingerprint (int64: the first 8 bytes of a SHA-256) of ``cfg.to_dict()``'s
    ``sections`` (all by default) without the ``(section, key)`` entries in ``drop``."""
    d = cfg.to_dict()
    if sections is not None:
        # an optional section at its default is not in the dict: it leaves the hash as it is
        d = {k: d[k] for k in sections if k in d}
    for sec, key in drop:
        d[sec] = {k: v for k, v in d[sec].items() if k != key}
    blob = json.dumps(d, sort_keys=True, default=repr).encode()
    return int(np.frombuffer(hashlib.sha256(blob).digest()[:8], dtype="<i8")[0])


# What a snapshot row must hold, per array: kind (f: finite floats, i: integers, b: booleans, x:
# floats, infinite allowed, no NaN).
_ROW_KINDS = {"P": "f", "S": "f", "start": "f", "cmd": "f", "last_action": "f", "ents": "x",
              "n_ent": "i", "goals": "x", "n_goal": "i", "ent_idx": "i", "goal_idx": "i",
              "n_contact": "i", "active": "b", "obs": "f", "reward": "f", "terminated": "b",
              "info": "x", "config_hash": "i", "Q": "f", "X": "f", "delay": "f"}


def _typed(name: str, kind: str, v: Any) -> np.ndarray:
    """``v`` as an array of ``kind`` (see _ROW_KINDS); ``ValueError`` naming ``name``."""
    a = np.asarray(v)
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{name}: expected numbers, got dtype {a.dtype}")
    if kind == "b":
        if a.dtype.kind != "b" and not np.isin(a, (0, 1)).all():
            raise ValueError(f"{name}: expected booleans, got {a.tolist()}")
        return a.astype(np.bool_)
    if kind == "i":
        if a.dtype.kind == "b" or (a.dtype.kind == "f" and not (np.isfinite(a).all()
                                                                and (a == np.round(a)).all())):
            raise ValueError(f"{name}: expected integers, got {a.tolist()}")
        if a.dtype.kind == "u" and a.size and a.max() > np.iinfo(np.int64).max:
            raise ValueError(f"{name}: {a.max()} does not fit an int64")
        if a.dtype.kind == "f" and a.size and np.abs(a).max() >= 2.0 ** 62:
            raise ValueError(f"{name}: {a.tolist()} is out of range")
        return a.astype(np.int64)
    a = a.astype(np.float64)
    bad = np.isnan(a) if kind == "x" else ~np.isfinite(a)
    if bad.any():
        raise ValueError(f"{name}: must be {'a number (not NaN)' if kind == 'x' else 'finite'}, "
                         f"got {a[bad].ravel()[0]} at index {np.argwhere(bad)[0].tolist()}")
    return a


def _scales(scales: Any, n: int, rigid: bool) -> np.ndarray:
    """``scales`` (None: the nominal vehicle) as ``n`` checked rows of :data:`EPISODE_SCALES`."""
    if scales is None:
        return np.ones((n, len(EPISODE_SCALES)))
    s = np.asarray(scales, dtype=float)
    s = s.reshape(n, -1) if s.size == n * len(EPISODE_SCALES) else s.reshape(0, 0)
    if s.shape != (n, len(EPISODE_SCALES)) or not np.all(s > 0.0) or not np.isfinite(s).all():
        raise ValueError(f"scales: expected {n} rows of {len(EPISODE_SCALES)} positive scales "
                         f"{EPISODE_SCALES}, got {np.asarray(scales).tolist()}")
    if not rigid and (s[:, 3:] != 1.0).any():
        raise ValueError(f"scales: {_RIGID_SCALES} must be 1 with dynamics.model: paper (the "
                         f"paper model has no masses, inertia or rotors), got {s.tolist()}")
    return s


class Simulator:
    """State and scenarios of ``num_envs`` vehicles; :meth:`step` advances all active ones."""

    def __init__(self, cfg: EnvConfig, num_envs: int, max_entrances: int = 4, max_goals: int = 4,
                 _warm: bool = True):
        if _warm:
            ensure_compiled(cfg)
        if num_envs < 1:
            raise ValueError(f"num_envs: must be >= 1, got {num_envs}")
        n_max = cfg.randomization.n_entrances[1]
        if n_max > max_entrances or n_max > max_goals:
            raise ValueError(f"randomization.n_entrances: up to {n_max} entrances do not fit "
                             f"max_entrances={max_entrances} / max_goals={max_goals}")
        self.cfg = cfg
        self.num_envs = num_envs
        self.base_params = vehicle_param_vector(cfg.vehicle, cfg.limits.servo_rate)
        self.C = config_vector(cfg)
        self.R = randomization_vector(cfg.randomization, cfg.vehicle)
        self.RO = openings_vector(cfg.openings) if cfg.openings.enabled else np.zeros(0)
        self.LIM = np.asarray(limit_vector(cfg.limits))
        self.draws = draws_per_scenario(cfg.randomization, cfg.openings)
        self.P = np.tile(self.base_params, (num_envs, 1))
        self.S = np.zeros((num_envs, STATE_DIM))
        self.start = np.zeros((num_envs, START.dim))
        self.cmd = np.zeros((num_envs, ACTION_DIM))
        self.last_action = np.zeros((num_envs, ACTION_DIM))
        self.ents = np.zeros((num_envs, max_entrances, N_ECOLS))
        self.n_ent = np.zeros(num_envs, dtype=np.int64)
        self.goals = np.zeros((num_envs, max_goals, 3))
        self.n_goal = np.ones(num_envs, dtype=np.int64)
        self.ent_idx = np.zeros(num_envs, dtype=np.int64)
        self.goal_idx = np.zeros(num_envs, dtype=np.int64)
        self.n_contact = np.zeros(num_envs, dtype=np.int64)   # wall-contact steps this episode
        self.active = np.zeros(num_envs, dtype=np.bool_)
        self.obs_dim = OBS_WALL_DIM if cfg.openings.observe else OBS_DIM
        self.obs = np.zeros((num_envs, self.obs_dim), dtype=np.float32)
        self.reward = np.zeros(num_envs)
        self.terminated = np.zeros(num_envs, dtype=np.bool_)
        self.info = np.zeros((num_envs, N_INFO))
        # the config the rows run under (config_hash of SIM_CONFIG_SECTIONS): a snapshot restores
        # only into a simulator of the same one
        self.config_hash = np.full(num_envs, config_hash(cfg, SIM_CONFIG_SECTIONS), np.int64)
        self._scenarios: list[Scenario | None] = [None] * num_envs
        self.rigid = cfg.dynamics.model == "rigid_body"
        if self.rigid:
            # the rigid body's parameters (per env: the episode scales), state and command path
            rb = cfg.dynamics.rigid_body
            check_rigid_body(rb, cfg)
            self.base_q = param_vector(rb, cfg.vehicle, cfg.limits.servo_rate)
            self.Q = np.tile(self.base_q, (num_envs, 1))
            self.X = np.zeros((num_envs, RB_STATE_DIM))
            # the latencies an episode may draw (noise.latency_spread); the path holds the longest
            self.latency_range = latency_range(rb, cfg.noise)
            self.delay = np.zeros((num_envs, self.latency_range[1] + rb.servo_delay_steps + 1,
                                   ACTION_DIM))
            self.STATE_ARRAYS = Simulator.STATE_ARRAYS + ("Q", "X", "delay")
            self._rigid_args = (rb.servo_delay_steps, rb.substeps)

    # every per-env array that defines an episode's state (parameters, scenario, vehicle, flags,
    # the config it runs under)
    STATE_ARRAYS = ("P", "S", "start", "cmd", "last_action", "ents", "n_ent", "goals", "n_goal",
                    "ent_idx", "goal_idx", "n_contact", "active", "obs", "reward", "terminated", "info",
                    "config_hash")

    def snapshot(self, i: int) -> dict[str, np.ndarray]:
        """Env ``i``'s complete episode state (copies), for :meth:`restore`."""
        return {k: np.array(getattr(self, k)[i]) for k in self.STATE_ARRAYS}

    def restore(self, i: int, snap: Mapping[str, np.ndarray], where: str = "snapshot") -> None:
        """Put env ``i`` in the state :meth:`snapshot` recorded (any env of a simulator with the
        same config and capacity). Every array is checked first (``ValueError`` naming
        ``where[key]``); a refused snapshot leaves env ``i`` as it was."""
        rows, scenarios = self.check_states({k: np.asarray(v)[None] for k, v in snap.items()}
                                            if isinstance(snap, Mapping) else snap,
                                            lambda k, j: f"{where}[{k!r}]", where)
        self._write(i, {k: v[0] for k, v in rows.items()})
        self._scenarios[i] = scenarios[0]

    def _write(self, i: int, row: Mapping[str, np.ndarray]) -> None:
        """Write a checked snapshot row (see check_states) into env ``i``."""
        for k in self.STATE_ARRAYS:
            getattr(self, k)[i] = row[k]
        self._scenarios[i] = None

    def check_states(self, states: Any, name, where: str = "snapshot", legacy: bool = False
                     ) -> tuple[dict[str, np.ndarray], list[Scenario]]:
        """Check stacked snapshot rows (one key per :data:`STATE_ARRAYS`, a leading row axis)
        against this simulator: shapes, types, finite values, every count and index within the
        capacity (``max_entrances``, ``max_goals``) and its scenario, the parameters of this
        vehicle, the config (``config_hash``; with ``legacy``, rows without it are checked by
        the rest alone), the scenario a valid one that fits. ``name(key, row)`` names a row's
        array in errors. Returns the rows as typed arrays (with ``config_hash``) and each row's
        scenario."""
        if not isinstance(states, Mapping):
            raise ValueError(f"{where}: expected a mapping of arrays, got {type(states).__name__}")
        keys = [k for k in self.STATE_ARRAYS
                if not (legacy and k == "config_hash" and k not in states)]
        missing = [k for k in keys if k not in states]
        if missing:
            raise ValueError(f"{where}: missing {missing}")
        n = None
        out: dict[str, np.ndarray] = {}
        for k in keys:
            v = np.asarray(states[k])
            shape = np.shape(getattr(self, k))[1:]
            if v.ndim < 1 or v.shape[1:] != shape or (n is not None and len(v) != n):
                got = v.shape[1:] if v.ndim else v.shape
                raise ValueError(f"{name(k, None)}: shape {got}, expected {shape} (another "
                                 "max_entrances/max_goals or observation?)")
            n = len(v)
            out[k] = _typed(name(k, None), _ROW_KINDS[k], v)
        if "config_hash" not in out:
            out["config_hash"] = np.full(n, self.config_hash[0], np.int64)

        def first(bad: np.ndarray) -> int:
            return int(np.flatnonzero(bad)[0])

        h = out["config_hash"]
        if (h != self.config_hash[0]).any():
            j = first(h != self.config_hash[0])
            raise ValueError(f"{name('config_hash', j)}: {h[j]} is not this env's config "
                             f"({self.config_hash[0]}): the snapshot comes from another config "
                             f"(its {', '.join(SIM_CONFIG_SECTIONS)} sections differ)")
        e_max, g_max = self.ents.shape[1], self.goals.shape[1]
        n_ent, n_goal = out["n_ent"], out["n_goal"]
        for k, v, lo, hi in (("n_ent", n_ent, 0, e_max), ("n_goal", n_goal, 1, g_max),
                             ("ent_idx", out["ent_idx"], 0, e_max),
                             ("goal_idx", out["goal_idx"], 0, g_max - 1)):
            bad = (v < lo) | (v > hi)
            if bad.any():
                j = first(bad)
                raise ValueError(f"{name(k, j)}: {v[j]} is outside {lo}..{hi}")
        for k, v, hi, what in (("ent_idx", out["ent_idx"], n_ent, "n_ent"),
                               ("goal_idx", out["goal_idx"], n_goal - 1, "n_goal - 1")):
            bad = v > hi
            if bad.any():
                j = first(bad)
                raise ValueError(f"{name(k, j)}: {v[j]} is outside 0..{hi[j]} ({what})")
        if (out["n_contact"] < 0).any():
            j = first(out["n_contact"] < 0)
            raise ValueError(f"{name('n_contact', j)}: {out['n_contact'][j]} is negative")
        scaled = list(_SCALE_COLUMNS)
        fixed = np.ones(self.base_params.shape[0], dtype=np.bool_)
        fixed[scaled] = False
        P = out["P"]
        ratio = P[:, scaled] / self.base_params[scaled]
        bad = (P[:, fixed] != self.base_params[fixed]).any(axis=1) | ~(ratio > 0.0).all(axis=1)
        if bad.any():
            j = first(bad)
            raise ValueError(f"{name('P', j)}: not this env's vehicle parameters (only the "
                             f"scales {EPISODE_SCALES} may differ, > 0): another config?")
        if "Q" in out:
            cols = [RB_Q_TR, RB_Q_TP, RB_Q_SR] + list(RB_PLANT_SCALES)
            keep = np.ones(self.base_q.shape[0], dtype=np.bool_)
            keep[cols + [RB_Q_LAT]] = False
            Q = out["Q"]
            lo, hi = self.latency_range
            lat = Q[:, RB_Q_LAT]
            bad = ((Q[:, keep] != self.base_q[keep]).any(axis=1)
                   | ~(Q[:, cols] / self.base_q[cols] > 0.0).all(axis=1)
                   | ~((lat >= lo) & (lat <= hi) & (lat == np.round(lat))))
            if bad.any():
                j = first(bad)
                raise ValueError(f"{name('Q', j)}: not this env's rigid-body parameters (only the "
                                 f"scales {EPISODE_SCALES} may differ, > 0, and the latency, "
                                 f"{lo}..{hi} steps): another config?")
        ents = out["ents"]
        for j in range(n):
            head = ents[j, :n_ent[j]]
            if not np.isfinite(head[:, :E_RATIO]).all() or not np.isfinite(head[:, E_RATIO + 1:]).all():
                raise ValueError(f"{name('ents', j)}: the entrances' columns must be finite")
            if not np.isfinite(out["goals"][j, :n_goal[j]]).all():
                raise ValueError(f"{name('goals', j)}: the goals must be finite")
            if not np.isin(head[:, E_TYPE], (0.0, 1.0, 2.0)).all() or \
                    not np.isin(head[:, E_GENERAL], (0.0, 1.0)).all() or \
                    not np.isin(head[:, E_PASSABLE], (0.0, 1.0)).all():
                raise ValueError(f"{name('ents', j)}: an entrance's type, general or passable "
                                 "column holds a value no entrance has")
            nv = head[:, E_NV]
            poly = head[:, E_TYPE] == POLYGON
            if (poly & ((nv < 3) | (nv > E_VZ - E_VY) | (nv != np.round(nv)))).any() or \
                    (~poly & (nv != 0.0)).any():
                raise ValueError(f"{name('ents', j)}: a vertex count outside 3..{E_VZ - E_VY} "
                                 "(0 for a cylinder or a rectangle)")
        scenarios: list[Scenario] = []
        seen: dict[bytes, Scenario] = {}
        for j in range(n):
            ne, ng = int(n_ent[j]), int(n_goal[j])
            key = b"".join((out["start"][j].tobytes(), ents[j, :ne].tobytes(),
                            out["goals"][j, :ng].tobytes()))
            sc = seen.get(key)
            if sc is None:
                try:
                    sc = scenario_from_arrays(out["start"][j], ents[j], ne, out["goals"][j], ng)
                    self.check_scenario(sc)
                except ValueError as e:
                    raise ValueError(f"{name('ents', j)}: the row's scenario (start, ents, "
                                     f"goals) is not a valid one: {e}") from None
                seen[key] = sc
            scenarios.append(sc)
        return out, scenarios

    def set_difficulty(self, difficulty: float) -> None:
        """Change the curriculum knob for the episodes drawn from now on (a number in
        [0, 1]; ``ValueError`` naming ``difficulty`` otherwise)."""
        d = finite_number("difficulty", difficulty)
        if not 0.0 <= d <= 1.0:
            raise ValueError(f"difficulty: must be in [0, 1], got {d}")
        self.cfg = self.cfg.replace(randomization={"difficulty": d})
        self.R = randomization_vector(self.cfg.randomization, self.cfg.vehicle)

    def scenario(self, i: int) -> Scenario:
        """The scenario of env ``i``'s current episode (rebuilt from the arrays if it was drawn)."""
        sc = self._scenarios[i]
        if sc is None:
            sc = scenario_from_arrays(self.start[i], self.ents[i], int(self.n_ent[i]),
                                      self.goals[i], int(self.n_goal[i]))
            self._scenarios[i] = sc
        return sc

    def check_scenario(self, sc: Scenario) -> None:
        """``ValueError`` if ``sc`` does not fit this simulator: a goal outside the flight box
        or below the ground, more entrances or goals than the arrays hold."""
        lo, hi = self.cfg.sim.flight_box_low, self.cfg.sim.flight_box_high
        for k, g in enumerate(sc.goals):
            if not all(lo[c] < g[c] < hi[c] for c in range(3)) or g[2] <= 0.0:
                raise ValueError(f"goals[{k}]: {list(g)} is outside the flight box {list(lo)} .. "
                                 f"{list(hi)} (sim.flight_box_low/high) or below the ground")
        if len(sc.entrances) > self.ents.shape[1] or len(sc.goals) > self.goals.shape[1]:
            raise ValueError(f"entrances: {len(sc.entrances)} entrances / {len(sc.goals)} goals "
                             f"do not fit max_entrances={self.ents.shape[1]} / "
                             f"max_goals={self.goals.shape[1]}")
        for k in range(1, len(sc.entrances)):
            a, b = sc.entrances[k - 1], sc.entrances[k]
            if (a.general or b.general) and slabs_meet(a, b, lo, hi):
                raise ValueError(f"entrances[{k}].orientation: its wall meets the wall of "
                                 f"entrances[{k - 1}] inside the flight box {list(lo)} .. "
                                 f"{list(hi)} (turned walls must not cross there)")

    def set_scenario(self, i: int, sc: Scenario, scales=None, latency=None) -> None:
        """Place env ``i`` at the start of ``sc``; ``scales`` (:data:`EPISODE_SCALES`; None: all
        1) multiply its roll and pitch lags, its servo rate and, in the rigid-body model, the
        real vehicle's masses, inertia and motor constant; ``latency`` (rigid body only; None:
        ``latency_steps``) is its latency in control steps.

        A start in collision or outside the flight box raises ``ValueError`` and leaves env ``i``
        as it was.
        """
        scales = _scales(scales, 1, self.rigid)
        latency = self._latencies(latency, 1)
        self.check_scenario(sc)
        before = self.snapshot(i)
        scenario_before = self._scenarios[i]
        self.n_ent[i] = pack_entrances(sc, self.cfg.vehicle, self.ents[i], self.cfg.limits)
        self.n_goal[i] = pack_goals(sc, self.goals[i])
        st = sc.start
        self.start[i, START["position"]] = st.position
        self.start[i, START["velocity"]] = st.velocity
        self.start[i, START["arms"]] = st.arms
        _place(i, self.base_params, scales[0], self.start[i], self.P,
               self.S, self.cmd, self.last_action, self.ent_idx, self.goal_idx, self.n_contact,
               self.active, self.terminated, self.reward)
        self._place_rigid(np.array([i]), scales, latency)
        _reset_eval(i, self.P, self.C, self.S, self.cmd, self.ents, self.n_ent, self.goals,
                    self.n_goal, self.ent_idx, self.goal_idx, self.n_contact, self.obs, self.info)
        if self.info[i, I_CLEARANCE] < 0.0 or self.info[i, I_GROUND] or self.info[i, I_OUT]:
            clearance = self.info[i, I_CLEARANCE]
            self._write(i, before)
            self._scenarios[i] = scenario_before
            raise ValueError(f"start.position: the vehicle starts in collision "
                             f"(clearance {clearance:.3f} m) or outside the flight box")
        self._scenarios[i] = sc

    def reset_random(self, idx: np.ndarray, uniforms: np.ndarray, scales: np.ndarray | None = None,
                     latency: np.ndarray | None = None) -> None:
        """Place envs ``idx`` in random scenarios drawn from rows of ``uniforms`` (len(idx) x
        ``self.draws``), with parameter scales ``scales`` (len(idx) rows, see set_scenario) and
        latencies ``latency`` (len(idx); rigid body only)."""
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        scales = _scales(scales, len(idx), self.rigid)
        latency = self._latencies(latency, len(idx))
        args = (idx, uniforms, scales, self.R, self.RO, self.LIM,
                self.base_params, self.C, self.P, self.S, self.start, self.cmd, self.last_action,
                self.ents, self.n_ent, self.goals, self.n_goal, self.ent_idx, self.goal_idx,
                self.n_contact, self.active, self.terminated, self.reward, self.obs, self.info)
        # a turned or polygon scenario costs milliseconds (its passability searches): share
        # even two of them; the standard ones only in large batches
        share = len(idx) >= (2 if self.RO.shape[0] > 0 else PARALLEL_MIN_ENVS)
        with TorchThreadGuard():
            threads = numba.get_num_threads() if share else 1
            if threads > 1:
                _reset_sampled_parallel(*args, min(len(idx), 16 * threads))
            else:
                _reset_sampled(*args)
        self._place_rigid(idx, scales, latency)
        for i in idx:
            self._scenarios[i] = None

    def step(self, actions: np.ndarray) -> None:
        """Advance every active env by one control period; results land in the arrays."""
        tail = (self.cmd, self.last_action, self.ents, self.n_ent, self.goals, self.n_goal,
                self.ent_idx, self.goal_idx, self.n_contact, self.active, actions, self.obs,
                self.reward, self.terminated, self.info)
        if self.rigid:
            serial, parallel = _step_rigid_serial, _step_rigid_parallel
            args = (self.P, self.Q, self.C, self.S, self.X, self.delay) + tail + self._rigid_args
        else:
            serial, parallel = _step_serial, _step_parallel
            args = (self.P, self.C, self.S) + tail
        if self.num_envs < PARALLEL_MIN_ENVS:
            serial(*args)
            return
        choice = getattr(self, "_threads", None)   # this simulator's serial/parallel times
        if choice is None:
            choice = self._threads = ThreadChoice(PROBE_EVERY)
        choice.run(serial, parallel, args)

    def _latencies(self, latency: Any, n: int) -> np.ndarray | None:
        """``latency`` (None: the nominal) as ``n`` checked control-step counts."""
        if latency is None:
            return None
        if not self.rigid:
            raise ValueError("latency: only dynamics.model: rigid_body has an actuation latency")
        lat = np.asarray(latency)
        lo, hi = self.latency_range
        if lat.size != n or lat.dtype.kind not in "iu" or (lat < lo).any() or (lat > hi).any():
            raise ValueError(f"latency: expected {n} integers in {lo}..{hi} control steps "
                             f"(latency_steps +- noise.latency_spread), got {lat.tolist()}")
        return lat.reshape(n).astype(np.float64)

    def _place_rigid(self, idx: np.ndarray, scales: np.ndarray, latency: np.ndarray | None
                     ) -> None:
        if self.rigid:
            lat = (np.full(len(idx), float(self.cfg.dynamics.rigid_body.latency_steps))
                   if latency is None else latency)
            _place_rigid(np.ascontiguousarray(idx, dtype=np.int64), self.start, scales, lat,
                         self.base_q, self.cfg.vehicle.gravity, self.Q, self.X, self.delay)

    def info_dict(self, i: int) -> dict[str, Any]:
        """The info of env ``i``: every key of :data:`morph_gym.layout.INFO`, numpy-typed
        (``np.bool_``, ``np.int64``, ``np.float64``), the same keys at reset and at every step."""
        row = self.info[i].tolist()   # Python floats: cheaper to cast than numpy scalars
        out = {name: cast(row[c]) for c, name, cast in _INFO_CAST}
        out.update(_derived(out["collision"], out["ground_contact"], out["out_of_bounds"],
                            out["clearance"]))
        return out

    def info_arrays(self) -> dict[str, np.ndarray]:
        """The info of every env as arrays (one entry per env), keys and types as
        :meth:`info_dict`."""
        info = self.info
        out = {f.name: info[:, c].astype(_NP_TYPES[INFO_TYPES[f.name]])
               for c, f in enumerate(INFO_KERNEL)}
        out.update(_derived(out["collision"], out["ground_contact"], out["out_of_bounds"],
                            out["clearance"]))
        return out


def _derived(collision, ground, out_of_bounds, clearance) -> dict[str, Any]:
    """The info keys derived from the kernel's columns (scalars or arrays alike): ``failed`` (the
    one failure definition: wall contact, ground contact or leaving the flight box),
    ``constraint_violation`` (1 when clearance < 0) and ``cost`` (1.0 on a step with wall contact,
    the safe-RL convention)."""
    return {"failed": collision | ground | out_of_bounds,
            "constraint_violation": np.int64(clearance < 0.0) if np.ndim(clearance) == 0
            else (clearance < 0.0).astype(np.int64),
            "cost": np.float64(collision) if np.ndim(collision) == 0
            else collision.astype(np.float64)}
