"""The simulator's collision check against an independent brute-force checker.

The checker here shares nothing with ``morph_gym.collision``: it re-derives the vehicle's shape
(``morph_gym.arms`` is used only to confirm the conventions agree), samples the body box's edges
and the arms densely (0.5 mm apart; arm samples are balls of the propeller radius), for polygon
openings also the box's faces (2.5 mm apart: a non-convex rim can reach into the box between its
edges), takes the exact signed distance of every sample to the wall's solid (slab minus opening;
a turned wall in a frame rebuilt here from its yaw, pitch and roll, a polygon by its winding
number and its edges) and follows each control
step in fine time with the simulator's own model: the dynamics' RK4 at 1/256 of the step, the
servos slewing at ``limits.servo_rate`` until they reach their targets. A coarse pass (64 poses a
step) bounds where the vehicle can come within 2 cm of the wall; there the poses are refined until
no sample moves more than 0.25 mm between two of them. So the checker's minimum overstates the true
one by at most 0.25 + 0.125 mm, and a contact it finds deeper than 0.5 mm is real.
"""

import math

import numpy as np
import pytest
from numba import njit

from morph_gym.arms import N_POINTS, vehicle_points
from morph_gym.core import Simulator, _reset_eval, action_to_command
from morph_gym.dynamics import (P_ARM, P_AX, P_AY, P_AZ, P_G, P_H, P_K_P, P_K_R, P_L, P_PROP,
                                P_TAU_P, P_TAU_R, P_W, attitude_rates, translational_accel)
from morph_gym.entrances import (E_A, E_B, E_GENERAL, E_NV, E_PITCH, E_ROLL, E_T, E_TYPE, E_VY,
                                 E_VZ, E_X, E_Y, E_YAW, E_Z, N_ECOLS, SHAPES, Scenario,
                                 pack_entrances, unit_shape)
from morph_gym.env import MorphEntranceEnv
from morph_gym.layout import (A_ARMS, I_CLEARANCE, I_COLLISION, S_ARMS, S_ATT, S_POS, S_VEL,
                              STATE_DIM)
from morph_gym.params import load_config

SPACING = 5e-4          # m between samples along a segment (fine pass)
COARSE_SPACING = 2e-3   # m between samples along a segment (coarse pass)
STEP_MOVE = 2.5e-4      # m, largest sample move between two fine poses
NEAR = 0.02             # m, the fine pass runs wherever the vehicle can come this close
N_COARSE = 64           # coarse poses per control step
N_RK4 = 256             # RK4 steps per control step for the reference trajectory
MISS_DEPTH = 5e-4       # m, a contact deeper than this must be reported
CHECKER_SLACK = SPACING / 2 + STEP_MOVE / 2   # the checker's own overstatement, at most


# --- the vehicle, re-derived --------------------------------------------------------------------

def _edges() -> np.ndarray:
    pairs = [(i, i | b) for i in range(8) for b in (1, 2, 4) if not i & b]
    return np.array(pairs + [(8 + m, 12 + m) for m in range(4)], dtype=np.int64)


EDGES = _edges()          # the box's 12 edges, then the 4 arms (root -> tip)
_accel = njit(translational_accel)
_rates = njit(attitude_rates)


@njit
def body_points(s, p, out):
    """The 16 points of state ``s`` (8 box corners, 4 arm roots, 4 tips) into ``out`` (16 x 3)."""
    w, l, h, a = p[P_W], p[P_L], p[P_H], p[P_ARM]
    d = np.zeros((16, 3))                          # drawing frame: x right, y front, z up
    for i in range(8):
        d[i, 0] = w if i & 1 else -w
        d[i, 1] = l if i & 2 else -l
        d[i, 2] = h if i & 4 else -h
    sx = (-1.0, -1.0, 1.0, 1.0)
    sy = (1.0, -1.0, -1.0, 1.0)
    for m in range(4):
        th = s[S_ARMS + m]
        d[8 + m, 0], d[8 + m, 1] = sx[m] * w, sy[m] * l
        d[12 + m, 0] = sx[m] * (w + a * math.cos(th))
        d[12 + m, 1] = sy[m] * (l + a * math.sin(th))
    phi, theta = s[S_ATT], s[S_ATT + 1]
    rx = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(phi), -math.sin(phi)],
                   [0.0, math.sin(phi), math.cos(phi)]])
    ry = np.array([[math.cos(theta), 0.0, math.sin(theta)], [0.0, 1.0, 0.0],
                   [-math.sin(theta), 0.0, math.cos(theta)]])
    rot = np.zeros((3, 3))
    for r in range(3):
        for c in range(3):
            for k in range(3):
                rot[r, c] += ry[r, k] * rx[k, c]
    for i in range(16):
        body = (d[i, 1], -d[i, 0], d[i, 2])             # drawing front = world +x
        for r in range(3):
            out[i, r] = rot[r, 0] * body[0] + rot[r, 1] * body[1] + rot[r, 2] * body[2] \
                + s[S_POS + r]


def sample_grid(p: np.ndarray, spacing: float):
    """Samples at most ``spacing`` apart on every segment: (segment, parameter along it, radius)
    per sample (segment lengths do not depend on the pose)."""
    pts = np.empty((16, 3))
    body_points(np.r_[np.zeros(S_ARMS), np.full(4, math.pi / 4)], p, pts)
    seg, s, rad = [], [], []
    for k, (i, j) in enumerate(EDGES):
        n = int(math.ceil(np.linalg.norm(pts[j] - pts[i]) / spacing)) + 1
        seg += [k] * n
        s.append(np.linspace(0.0, 1.0, n))
        rad += [p[P_PROP] if k >= 12 else 0.0] * n
    return np.array(seg, dtype=np.int64), np.concatenate(s), np.array(rad)


@njit
def rotation(yaw, pitch, roll):
    """``Rz(yaw) Ry(pitch) Rx(roll)`` as a product of the three matrices."""
    cz, sz, cy, sy, cx, sx = (math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch),
                              math.cos(roll), math.sin(roll))
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    out = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            for c in range(3):
                for d in range(3):
                    out[a, d] += rz[a, b] * ry[b, c] * rx[c, d]
    return out


@njit
def polygon_beta(y, z, wall):
    """Signed distance to a polygon's boundary: its winding number decides inside."""
    n = int(wall[E_NV])
    wind = 0
    d2 = np.inf
    for i in range(n):
        j = (i + 1) % n
        ay, az = wall[E_VY + i], wall[E_VZ + i]
        by, bz = wall[E_VY + j], wall[E_VZ + j]
        ey, ez = by - ay, bz - az
        s = min(max(((y - ay) * ey + (z - az) * ez) / (ey * ey + ez * ez), 0.0), 1.0)
        d2 = min(d2, (ay + s * ey - y) ** 2 + (az + s * ez - z) ** 2)
        side = ey * (z - az) - ez * (y - ay)
        if az <= z < bz and side > 0:
            wind += 1
        elif bz <= z < az and side < 0:
            wind -= 1
    return math.sqrt(d2) if wind != 0 else -math.sqrt(d2)


@njit
def solid_distance(x, y, z, wall):
    """Exact signed distance of a point to the wall's solid (negative inside)."""
    px, py, pz = x - wall[E_X], y - wall[E_Y], z - wall[E_Z]
    if wall[E_GENERAL] != 0:
        r = wall[N_ECOLS:N_ECOLS + 9]       # the checker's own rotation (checker_walls), by rows
        px, py, pz = (r[0] * px + r[3] * py + r[6] * pz,
                      r[1] * px + r[4] * py + r[7] * pz,
                      r[2] * px + r[5] * py + r[8] * pz)
    alpha = abs(px) - 0.5 * wall[E_T]
    dy, dz = abs(py), abs(pz)
    if wall[E_TYPE] == 0:
        beta = wall[E_A] - math.hypot(dy, dz)
    elif wall[E_TYPE] == 1:
        oy, oz = dy - wall[E_A], dz - wall[E_B]
        if oy <= 0 and oz <= 0:
            beta = -max(oy, oz)
        else:
            beta = -math.hypot(max(oy, 0.0), max(oz, 0.0))
    else:
        beta = polygon_beta(py, pz, wall)
    if alpha <= 0 and beta <= 0:
        return max(alpha, beta)
    return math.hypot(max(alpha, 0.0), max(beta, 0.0))


def checker_walls(walls: np.ndarray) -> np.ndarray:
    """Packed walls with the checker's own rotation matrix (from yaw, pitch, roll) appended."""
    walls = np.atleast_2d(walls)
    out = np.zeros((len(walls), N_ECOLS + 9))
    out[:, :N_ECOLS] = walls
    for k, w in enumerate(walls):
        out[k, N_ECOLS:] = rotation(w[E_YAW], w[E_PITCH], w[E_ROLL]).ravel()
    return out


FACE_SPACING = 2.5e-3   # m between the box-face samples (polygon walls)
# the box's faces as (corner, edge a, edge b) of the 8 corners (bit 0: +x, 1: +y, 2: +z)
FACES = np.array([[0, 1, 2], [4, 5, 6], [0, 1, 4], [2, 3, 6], [0, 2, 4], [1, 3, 5]],
                 dtype=np.int64)


def face_grid(p: np.ndarray, spacing: float = FACE_SPACING):
    """Samples on the box's six faces: (face, s, t) with s, t in [0, 1], at most ``spacing``
    apart."""
    pts = np.empty((16, 3))
    body_points(np.r_[np.zeros(S_ARMS), np.full(4, math.pi / 4)], p, pts)
    out = []
    for f, (c, a, b) in enumerate(FACES):
        na = int(math.ceil(np.linalg.norm(pts[a] - pts[c]) / spacing)) + 1
        nb = int(math.ceil(np.linalg.norm(pts[b] - pts[c]) / spacing)) + 1
        s, t = np.meshgrid(np.linspace(0, 1, na), np.linspace(0, 1, nb))
        out.append(np.stack([np.full(s.size, f), s.ravel(), t.ravel()], axis=1))
    return np.concatenate(out)


@njit
def face_minimum(s, p, walls, faces):
    """Least signed distance of the box-face samples of the vehicle at state ``s``."""
    pts = np.empty((16, 3))
    body_points(s, p, pts)
    best = np.inf
    for j in range(faces.shape[0]):
        c, a, b = FACES[int(faces[j, 0])]
        u, v = faces[j, 1], faces[j, 2]
        q = pts[c] + u * (pts[a] - pts[c]) + v * (pts[b] - pts[c])
        for k in range(walls.shape[0]):
            best = min(best, solid_distance(q[0], q[1], q[2], walls[k]))
    return best


@njit
def sample_distances(s, p, walls, seg, par, rad, out):
    """Signed distance of every sample (ball) of the vehicle at state ``s`` to the nearest of
    ``walls`` (rows of packed entrances)."""
    pts = np.empty((16, 3))
    body_points(s, p, pts)
    for j in range(seg.shape[0]):
        a, b = EDGES[seg[j], 0], EDGES[seg[j], 1]
        t = par[j]
        x = pts[a, 0] + t * (pts[b, 0] - pts[a, 0])
        y = pts[a, 1] + t * (pts[b, 1] - pts[a, 1])
        z = pts[a, 2] + t * (pts[b, 2] - pts[a, 2])
        d = np.inf
        for k in range(walls.shape[0]):
            d = min(d, solid_distance(x, y, z, walls[k]))
        out[j] = d - rad[j]


@njit
def pose_minima(states, p, walls, seg, par, rad):
    """Smallest sample distance per state (rows of ``states``)."""
    out = np.empty(states.shape[0])
    d = np.empty(seg.shape[0])
    for k in range(states.shape[0]):
        sample_distances(states[k], p, walls, seg, par, rad, d)
        out[k] = d.min()
    return out


@njit
def sample_moves(s0, s1, p, seg, par):
    """Largest chord any sample moves between states ``s0`` and ``s1``."""
    a0, a1 = np.empty((16, 3)), np.empty((16, 3))
    body_points(s0, p, a0)
    body_points(s1, p, a1)
    best = 0.0
    for j in range(seg.shape[0]):
        a, b = EDGES[seg[j], 0], EDGES[seg[j], 1]
        t = par[j]
        m = 0.0
        for c in range(3):
            q0 = a0[a, c] + t * (a0[b, c] - a0[a, c])
            q1 = a1[a, c] + t * (a1[b, c] - a1[a, c])
            m += (q1 - q0) ** 2
        best = max(best, math.sqrt(m))
    return best


# --- the simulator's own motion, finely ---------------------------------------------------------

@njit
def _deriv(x, u, p, out):
    ax, ay, az = _accel(x[3], x[4], x[5], x[6], x[7], u[0], p[P_G], p[P_AX], p[P_AY], p[P_AZ])
    dphi, dtheta = _rates(x[6], x[7], u[1], u[2], p[P_K_R], p[P_K_P], p[P_TAU_R], p[P_TAU_P])
    out[0], out[1], out[2] = x[3], x[4], x[5]
    out[3], out[4], out[5], out[6], out[7] = ax, ay, az, dphi, dtheta


@njit
def _rk4(x, u, p, h):
    k1, k2, k3, k4 = np.empty(8), np.empty(8), np.empty(8), np.empty(8)
    _deriv(x, u, p, k1)
    _deriv(x + 0.5 * h * k1, u, p, k2)
    _deriv(x + 0.5 * h * k2, u, p, k3)
    _deriv(x + h * k3, u, p, k4)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


@njit
def fine_states(s0, u, p, dt, rate, times):
    """States at ``times`` (in [0, dt]) of one control step from ``s0`` under the applied command
    ``u`` = [T, phi_d, theta_d, 4 servo targets]: RK4 at dt / N_RK4 (then one partial RK4 step),
    servos slewing at ``rate`` until they reach their targets."""
    h = dt / N_RK4
    grid = np.empty((N_RK4 + 1, 8))
    grid[0] = s0[:S_ARMS]
    for j in range(N_RK4):
        grid[j + 1] = _rk4(grid[j], u, p, h)
    out = np.empty((times.shape[0], STATE_DIM))
    for k in range(times.shape[0]):
        t = min(max(times[k], 0.0), dt)
        j = min(int(t / h), N_RK4 - 1)
        out[k, :S_ARMS] = _rk4(grid[j], u, p, t - j * h)
        for m in range(4):
            a0 = s0[S_ARMS + m]
            gap = u[3 + m] - a0
            out[k, S_ARMS + m] = a0 + math.copysign(min(rate * t, abs(gap)), gap)
    return out


def step_minimum(s0, u, p, dt, rate, walls, coarse, fine) -> float:
    """The smallest signed distance over a control step: exact to ``CHECKER_SLACK`` where below
    ``NEAR``, otherwise a value of at least ``NEAR`` minus that slack (or below ``-NEAR``)."""
    t = np.linspace(0.0, dt, N_COARSE + 1)
    st = fine_states(s0, u, p, dt, rate, t)
    d = pose_minima(st, p, walls, *coarse)
    move = np.array([1.1 * sample_moves(st[k], st[k + 1], p, coarse[0], coarse[1]) + 1e-6
                     for k in range(N_COARSE)])
    low = 0.5 * (d[1:] + d[:-1] - move) - 0.5 * COARSE_SPACING
    best = d.min()
    dist = np.empty(fine[0].shape[0])
    for k in np.flatnonzero(low < NEAR)[np.argsort(low[low < NEAR])]:
        if best < -NEAR:
            break                          # deep in the wall: no need to resolve it finely
        keep = np.zeros(dist.shape[0], dtype=bool)
        for e in (k, k + 1):
            sample_distances(st[e], p, walls, *fine, dist)
            keep |= dist < NEAR + move[k]
        if not keep.any():
            continue
        tt = np.linspace(t[k], t[k + 1], int(math.ceil(move[k] / STEP_MOVE)) + 1)
        sub = tuple(g[keep] for g in fine)
        best = min(best, pose_minima(fine_states(s0, u, p, dt, rate, tt), p, walls, *sub).min())
    return float(best)


# --- driving the simulator ----------------------------------------------------------------------

def make_sim(n, prop_radii=(0.0,)):
    cfg = load_config()
    sim = Simulator(cfg, n)
    sim.P[:, P_PROP] = np.resize(np.asarray(prop_radii, dtype=float), n)
    return sim


def place(sim, i, state, walls):
    """Put env ``i`` in ``state`` (12) in front of ``walls`` (rows of packed entrances)."""
    walls = np.atleast_2d(walls)
    sim.S[i] = state
    sim.ents[i] = 0.0
    sim.ents[i, :len(walls)] = walls
    sim.n_ent[i] = len(walls)
    sim.goals[i] = 0.0
    sim.goals[i, 0] = [15.0, 0.0, 1.5]
    sim.n_goal[i] = 1
    sim.ent_idx[i] = sim.goal_idx[i] = sim.n_contact[i] = 0
    sim.cmd[i] = 0.0
    sim.cmd[i, A_ARMS:] = state[S_ARMS:] / (math.pi / 4) - 1.0
    sim.last_action[i] = sim.cmd[i]
    sim.active[i] = True
    sim.terminated[i] = False
    _reset_eval(i, sim.P, sim.C, sim.S, sim.cmd, sim.ents, sim.n_ent, sim.goals, sim.n_goal,
                sim.ent_idx, sim.goal_idx, sim.n_contact, sim.obs, sim.info)


def wall_row(cfg, entrance: dict) -> np.ndarray:
    sc = Scenario.from_dict({"start": [-10.0, 0.0, 1.0], "goals": [[15.0, 0.0, 1.0]],
                             "entrances": [entrance]})
    out = np.zeros((1, N_ECOLS))
    pack_entrances(sc, cfg.vehicle, out)
    return out[0]


def run_steps(sim, actions, n_steps):
    """Step every env ``n_steps`` times; per step, for every env: (s0, the applied command in
    physical units, clearance, collision, s1, active before the step)."""
    log = []
    for k in range(n_steps):
        s0 = sim.S.copy()
        act = sim.active.copy()
        sim.step(actions[k])
        u = np.array([action_to_command(c, sim.cfg) for c in sim.cmd])
        log.append((s0, u, sim.info[:, I_CLEARANCE].copy(), sim.info[:, I_COLLISION] > 0,
                    sim.S.copy(), act))
    return log


def check_steps(sim, log):
    """Compare every logged step with the checker. Returns per compared step
    ``(step, env, checker minimum, reported clearance, reported collision)``."""
    cfg = sim.cfg
    grids = {}
    rows = []
    for k, (s0, u, clear, coll, s1, act) in enumerate(log):
        for i in np.flatnonzero(act):
            p = sim.P[i]
            if p[P_PROP] not in grids:
                grids[p[P_PROP]] = (sample_grid(p, COARSE_SPACING), sample_grid(p, SPACING))
            end = fine_states(s0[i], u[i], p, cfg.sim.dt, cfg.limits.servo_rate,
                              np.array([cfg.sim.dt]))[0]
            assert np.abs(end - s1[i]).max() < 1e-6, (k, i, end - s1[i])
            walls = checker_walls(sim.ents[i, :sim.n_ent[i]])
            true = step_minimum(s0[i], u[i], p, cfg.sim.dt, cfg.limits.servo_rate, walls,
                                *grids[p[P_PROP]])
            rows.append((k, i, true, clear[i], coll[i]))
    return rows


def summarise(rows):
    """Misses (a contact deeper than MISS_DEPTH not reported), false alarms, and how far the
    reported clearance lies above / below the checker's where that is within NEAR."""
    true = np.array([r[2] for r in rows])
    clear = np.array([r[3] for r in rows])
    coll = np.array([r[4] for r in rows], dtype=bool)
    near = np.abs(true) < NEAR
    return {"steps": len(rows), "near": int(near.sum()), "contacts": int(coll.sum()),
            "grazes": int((near & (true > 0)).sum()),
            "misses": [r for r, m in zip(rows, (true < -MISS_DEPTH) & ~coll) if m],
            "alarms": [r for r, m in zip(rows, coll & (true > CHECKER_SLACK)) if m],
            "over": float((clear - true)[near].max(initial=0.0)),
            "under": float((true - CHECKER_SLACK - clear)[near].max(initial=0.0))}


# --- the tests ----------------------------------------------------------------------------------

def test_checker_geometry_matches_the_arms_module(cfg):
    rng = np.random.default_rng(0)
    p = Simulator(cfg, 1).P[0]
    ref, got = np.empty((N_POINTS, 3)), np.empty((16, 3))
    for _ in range(20):
        s = np.r_[rng.normal(size=3), np.zeros(3), rng.uniform(-0.5, 0.5, 2),
                  rng.uniform(0, math.pi / 2, 4)]
        vehicle_points(*s[:3], s[6], s[7], s[8:], p, ref)
        body_points(s, p, got)
        assert np.allclose(got, ref, atol=1e-12)


def random_wall(rng, scale=1.0, x=2.0):
    """A wall at ``x`` 0.5 mm to 20 cm thick with a random opening (sizes times ``scale``)."""
    t = float(rng.choice([5e-4, 1e-3, 0.01, 0.05, 0.1, 0.2]))
    if rng.random() < 0.5:
        return {"type": "cylinder", "center": [x, 0.0, 1.5],
                "radius": scale * rng.uniform(0.1, 0.45), "thickness": t}
    return {"type": "rectangle", "center": [x, 0.0, 1.5], "width": scale * rng.uniform(0.2, 0.9),
            "height": scale * rng.uniform(0.2, 0.8), "thickness": t}


@pytest.mark.parametrize("prop", [0.0, 0.02, 0.05])
def test_static_clearance_is_the_true_distance(prop):
    """Random poses around a wall's rim: the reset clearance equals the sampled distance."""
    n = 1000
    rng = np.random.default_rng(int(prop * 1000))
    sim = make_sim(n, [prop])
    cfg = sim.cfg
    walls, states = [], []
    for i in range(n):
        row = wall_row(cfg, random_wall(rng))
        if i % 2:                                       # and a second wall behind, half the time
            x2 = row[E_X] + 0.5 * row[E_T] + rng.uniform(0.3, 0.8) + 0.1
            row = np.stack([row, wall_row(cfg, random_wall(rng, x=x2))])
        walls.append(np.atleast_2d(row))
        row = walls[-1][0]
        ang = rng.uniform(0, 2 * math.pi)
        r = row[E_A] if row[E_TYPE] == 0 else None
        if r is None:
            pos = [rng.uniform(-1.2, 1.2) * row[E_A], rng.uniform(-1.2, 1.2) * row[E_B]]
        else:
            pos = [r * rng.uniform(0.3, 1.2) * math.cos(ang), r * rng.uniform(0.3, 1.2) * math.sin(ang)]
        s = np.zeros(STATE_DIM)
        s[S_POS:S_POS + 3] = [row[E_X] + rng.uniform(-0.6, 0.6), pos[0], 1.5 + pos[1]]
        s[S_ATT:S_ATT + 2] = rng.uniform(-0.4, 0.4, 2)
        s[S_ARMS:] = rng.uniform(0, math.pi / 2, 4)
        states.append(s)
        place(sim, i, s, walls[i])
    grid = sample_grid(sim.P[0], SPACING)
    true = np.array([pose_minima(states[i][None], sim.P[i], walls[i], *grid)[0]
                     for i in range(n)])
    got = sim.info[:, I_CLEARANCE]
    assert (got < 0).sum() > 50 and ((got > 0) & (got < 0.05)).sum() > 50   # near the rim
    assert np.all(got <= true + 1e-9)                   # never above a real sample's distance
    assert np.all(got >= true - SPACING / 2 - 1e-9)     # nor below the sampled solid
    differ = (got < 0) != (true < 0)                    # only within the sampling's reach
    assert np.all(np.abs(true[differ]) <= SPACING / 2)


def crossing_cases(n, rng, sim):
    """Rim-grazing motions at 5-20 m/s, attitude and servos moving, past openings 5-40 cm larger
    than the vehicle's cross-section. Even cases cross the wall up to 60 degrees off its normal,
    the front starting 2-30 cm before the wall, aimed so that the vehicle's outermost point
    passes the rim within +-2 cm; odd cases slide sideways (or up, or down) towards the rim with
    the vehicle's front within +-3 cm of the wall's face. Returns (walls, states)."""
    walls, states = [], []
    pts = np.empty((16, 3))
    for c in range(n):
        p = sim.P[c]
        t = float(rng.choice([5e-4, 1e-3, 0.01, 0.05, 0.1, 0.2]))
        speed = rng.uniform(5.0, 20.0)
        s = np.zeros(STATE_DIM)
        s[S_ATT:S_ATT + 2] = rng.uniform(-0.2, 0.2, 2)
        s[S_ARMS:] = rng.uniform(0, math.pi / 2, 4)
        body_points(s, p, pts)                       # relative to the centre (s at the origin)
        oblique = c % 2 == 0
        if oblique:
            tilt, az = rng.uniform(0, math.pi / 3), rng.uniform(0, 2 * math.pi)
            d = np.array([math.cos(tilt), math.sin(tilt) * math.cos(az),
                          math.sin(tilt) * math.sin(az)])
            # where each point meets the wall, relative to where the centre does, +- the slab
            lateral = pts[:, 1:] - np.outer(pts[:, 0], d[1:] / d[0])
            spread = 0.5 * t * np.abs(d[1:]) / d[0] + p[P_PROP]
        else:
            lateral = pts[:, 1:]
            spread = np.full(2, p[P_PROP])
        size = np.abs(lateral).max(axis=0) + spread
        cylinder = rng.random() < 0.5
        if cylinder:
            r = np.linalg.norm(lateral, axis=1).max() + spread.max() + rng.uniform(0.05, 0.4)
            ang = rng.uniform(0, 2 * math.pi)
            out = np.array([math.cos(ang), math.sin(ang)])
            rim = r * out
            wall = {"type": "cylinder", "radius": r}
        else:
            half = size + rng.uniform(0.05, 0.4, 2)
            axis = rng.integers(2)
            out = np.zeros(2)
            out[axis] = rng.choice([-1.0, 1.0])
            rim = out * half
            rim[1 - axis] = rng.uniform(-1, 1) * (half[1 - axis] - size[1 - axis])
            wall = {"type": "rectangle", "width": 2 * half[0], "height": 2 * half[1]}
        row = wall_row(sim.cfg, {**wall, "center": [2.0, 0.0, 1.5], "thickness": t})
        if c % 3 == 0:                     # a second wall 0.4-1 m behind
            x2 = 2.0 + 0.5 * t + rng.uniform(0.4, 1.0) + 0.1
            walls_c = np.stack([row, wall_row(sim.cfg, random_wall(rng, 3.0, x2))])
        else:
            walls_c = row[None]
        extent = (lateral @ out).max() + abs(spread @ out)
        front = pts[:, 0].max() + p[P_PROP] + 0.5 * t
        if oblique:
            cross = rim - out * (extent + rng.uniform(-0.02, 0.02))
            ahead = front + rng.uniform(0.02, 0.3)
            pos = np.r_[row[E_X], row[E_Y] + cross[0], row[E_Z] + cross[1]] - d * ahead / d[0]
        else:
            d = np.r_[rng.uniform(-0.1, 0.3), out + rng.normal(0, 0.3, 2)]
            d /= np.linalg.norm(d)
            start = rim - out * (extent + rng.uniform(0.0, 0.05) * speed * 0.05)
            pos = np.r_[row[E_X] - front + rng.uniform(-0.03, 0.03), row[E_Y] + start[0],
                        row[E_Z] + start[1]]
        s[S_POS:S_POS + 3] = pos
        s[S_VEL:S_VEL + 3] = d * speed
        walls.append(walls_c)
        states.append(s)
    return walls, states


def grazing_actions(rng, states, n_steps):
    """Actions that keep the aim roughly (thrust near hover, attitude commands near the start
    attitude) while the servos move to targets up to 0.2 rad away, often reached mid-step."""
    states = np.asarray(states)
    n = len(states)
    act = np.empty((n_steps, n, 7))
    act[:, :, 0] = rng.uniform(-0.2, 0.2, (n_steps, n))
    lim = 0.21
    for c in (1, 2):
        act[:, :, c] = np.clip(states[:, S_ATT + c - 1] / lim + rng.uniform(-0.3, 0.3, (n_steps, n)),
                               -1, 1)
    target = states[:, S_ARMS:] + rng.uniform(-0.2, 0.2, (n_steps, n, 4))
    act[:, :, 3:] = np.clip(target / (math.pi / 4) - 1.0, -1, 1)
    return act


def test_crossings_miss_no_contact_and_report_the_true_clearance():
    n, n_steps = 500, 3
    rng = np.random.default_rng(7)
    sim = make_sim(n, [0.0, 0.02, 0.05])
    walls, states = crossing_cases(n, rng, sim)
    for i in range(n):
        place(sim, i, states[i], walls[i])
    actions = grazing_actions(rng, states, n_steps)
    res = summarise(check_steps(sim, run_steps(sim, actions, n_steps)))
    print({k: v if not isinstance(v, list) else len(v) for k, v in res.items()})
    assert res["near"] > 200 and res["contacts"] > 200 and res["grazes"] > 80
    assert not res["misses"] and not res["alarms"]
    assert res["over"] < 2e-4 and res["under"] < 1e-6


# --- reproducers: each failed before the collision check was made exact -----------------------

def _start(position, velocity=(0.0, 0.0, 0.0), arms=(math.pi / 4,) * 4):
    s = np.zeros(STATE_DIM)
    s[S_POS:S_POS + 3], s[S_VEL:S_VEL + 3], s[S_ARMS:] = position, velocity, arms
    return s


def _replay(state, wall, action, prop=0.0, n_steps=6):
    sim = make_sim(1, [prop])
    row = wall_row(sim.cfg, wall)
    place(sim, 0, state, row)
    log = run_steps(sim, np.tile(np.asarray(action, dtype=float), (n_steps, 1, 1)), n_steps)
    return sim, check_steps(sim, log)


def test_oblique_descent_past_the_top_rim_is_a_collision():
    """10 m/s descending at 27 degrees past a rectangle's top rim: between two sub-steps sized
    to the wall's thickness along the motion, a point dipped 10.9 mm into the wall."""
    start = {"position": [3.60077, 0, 2.72611], "velocity": [8.94427, 0, -4.47214],
             "arms": [math.pi / 2] * 4}
    wall = {"type": "rectangle", "center": [5.0, 0.0, 2.0], "width": 0.9, "height": 0.5,
            "thickness": 0.1}
    action = [0, 0, 0, 1, 1, 1, 1]
    _, rows = _replay(_start(**start), wall, action)
    assert min(r[2] for r in rows) < -0.01
    for _, _, true, clear, coll in rows:
        assert coll == (true < 0) and abs(clear - true) <= CHECKER_SLACK
    env = MorphEntranceEnv(scenario={"start": start, "goals": [[7.0, 0.0, 1.5]],
                                     "entrances": [wall]})
    env.reset(seed=0)
    for _ in range(6):
        _, _, term, _, info = env.step(np.asarray(action, dtype=np.float32))
        if term:
            break
    assert term and info["collision"]


def test_capsule_side_inside_the_wall_is_seen_at_reset():
    """Propeller radius 5 cm: the side of an arm's capsule is 8.7 mm inside the rim of the wall
    although every checked point of it used to be 53.5 mm clear."""
    start = {"position": [1.92, -0.06, 1.48], "arms": [0.41] * 4}
    wall = {"type": "rectangle", "center": [2.0, 0.0, 1.5], "width": 0.6, "height": 0.5,
            "thickness": 0.1}
    sim = make_sim(1, [0.05])
    row = wall_row(sim.cfg, wall)
    place(sim, 0, _start(**start), row)
    grid = sample_grid(sim.P[0], SPACING)
    true = pose_minima(sim.S[:1], sim.P[0], row[None], *grid)[0]
    assert true < -0.008
    assert true - SPACING / 2 <= sim.info[0, I_CLEARANCE] <= true + 1e-12
    env = MorphEntranceEnv(overrides={"vehicle": {"prop_radius": 0.05}},
                           scenario={"start": start, "goals": [[4.0, 0.0, 1.5]],
                                     "entrances": [wall]})
    with pytest.raises(ValueError, match="collision"):
        env.reset(seed=0)


def test_servo_reaching_its_target_mid_step():
    """19 m/s through a 31 cm hole, arm 4 commanded 0.117 rad away: the servo gets there after
    0.023 s and stops; the sweep follows that path, not a straight line over the step."""
    start = _start([0.935, 0.0, 1.5], [19.0, 0.0, 0.0], [math.pi / 2] * 4)
    wall = {"type": "cylinder", "center": [2.0, 0.0, 1.5], "radius": 0.155, "thickness": 0.1}
    _, rows = _replay(start, wall, [0, 0, 0, 1, 1, 1, 0.851], n_steps=4)
    assert min(r[2] for r in rows) < -0.004
    for _, _, true, clear, coll in rows:
        assert coll == (true < 0) and (abs(true) > NEAR or abs(clear - true) <= CHECKER_SLACK)


# --- turned walls and polygon openings ------------------------------------------------------------

def random_general_wall(rng, x=2.0):
    """A turned wall (|yaw|, |pitch| <= 0.6, any roll), 0.5 mm to 20 cm thick, with a rectangle,
    a circle or one of the irregular tier's shapes (slot, L, T, cross, U, star polygon), 0.4-1.2 m
    across."""
    t = float(rng.choice([5e-4, 0.01, 0.05, 0.1, 0.2]))
    o = {"yaw": rng.uniform(-0.6, 0.6), "pitch": rng.uniform(-0.6, 0.6),
         "roll": rng.uniform(-math.pi, math.pi)}
    kind = rng.integers(len(SHAPES) + 2)
    base = {"center": [x, 0.0, 1.5], "thickness": t, "orientation": o}
    if kind == len(SHAPES):
        return {**base, "type": "cylinder", "radius": rng.uniform(0.2, 0.5)}
    if kind == len(SHAPES) + 1:
        return {**base, "type": "rectangle", "width": rng.uniform(0.3, 0.9),
                "height": rng.uniform(0.2, 0.8)}
    py, pz = np.empty(16), np.empty(16)
    n = unit_shape(int(kind), rng.random(4), rng.random(), rng.random(20), np.array([5.0, 10.0]),
                   py, pz)
    scale = rng.uniform(0.4, 1.2)
    return {**base, "type": "polygon",
            "vertices": np.stack([py[:n], pz[:n]], axis=1).__mul__(scale).tolist()}


def rim_pose(rng, row, wall):
    """A state whose centre lies near the opening's rim (in the wall's plane, +-0.6 m along its
    normal), at a random attitude and servo angles."""
    if wall["type"] == "polygon":
        v = np.asarray(wall["vertices"])
        k = rng.integers(len(v))
        q = v[k] + rng.uniform(0, 1) * (v[(k + 1) % len(v)] - v[k])
        q = q + rng.normal(0, 0.15, 2)
    else:
        ang = rng.uniform(0, 2 * math.pi)
        q = np.array([row[E_A] * math.cos(ang), row[E_B] * math.sin(ang)]) * rng.uniform(0.3, 1.2)
    r = rotation(row[E_YAW], row[E_PITCH], row[E_ROLL])
    pos = np.array([row[E_X], row[E_Y], row[E_Z]]) + r @ np.r_[rng.uniform(-0.6, 0.6), q]
    s = np.zeros(STATE_DIM)
    s[S_POS:S_POS + 3] = pos
    s[S_ATT:S_ATT + 2] = rng.uniform(-0.4, 0.4, 2)
    s[S_ARMS:] = rng.uniform(0, math.pi / 2, 4)
    return s


def general_wall_row(cfg, entrance):
    sc = Scenario.from_dict({"start": [-10.0, 0.0, 1.0], "goals": [[15.0, 0.0, 1.0]],
                             "entrances": [entrance]})
    out = np.zeros((1, N_ECOLS))
    pack_entrances(sc, cfg.vehicle, out, cfg.limits)
    return out[0]


@pytest.mark.parametrize("prop", [0.0, 0.03])
def test_static_clearance_at_turned_and_polygon_walls(prop):
    """Random poses at the rims of turned walls and polygon openings: apart, the reset clearance
    is the true distance (between the sampled one and the samples' reach below it); in contact it
    is negative (in contact its size is a penetration depth, of the vehicle into the solid or of
    the rim into the body box, at most the deepest: docs/model.md, section 7.1)."""
    n = 600
    rng = np.random.default_rng(11 + int(prop * 100))
    sim = make_sim(n, [prop])
    cfg = sim.cfg
    walls, states, polys = [], [], []
    for i in range(n):
        w = random_general_wall(rng)
        row = general_wall_row(cfg, w)
        walls.append(row[None])
        polys.append(w["type"] == "polygon")
        states.append(rim_pose(rng, row, w))
        place(sim, i, states[i], walls[i])
    grid = sample_grid(sim.P[0], SPACING)
    faces = face_grid(sim.P[0])
    cw = [checker_walls(w) for w in walls]
    true = np.array([min(pose_minima(states[i][None], sim.P[i], cw[i], *grid)[0],
                         face_minimum(states[i], sim.P[i], cw[i], faces) if polys[i] else np.inf)
                     for i in range(n)])
    got = sim.info[:, I_CLEARANCE]
    slack = max(SPACING / 2, FACE_SPACING / math.sqrt(2))
    assert (got < 0).sum() > 60 and ((got > 0) & (got < 0.05)).sum() > 60 and sum(polys) > 250
    polys = np.array(polys)
    apart = true > slack
    # never above a real sample's distance (in contact at a polygon the depth may be the rim's)
    assert np.all((got <= true + 1e-9)[apart | ~polys])
    assert np.all(got[apart] >= true[apart] - slack - 1e-9)
    assert np.all(got[true < -slack] < 0)               # every sampled contact is reported
    edges_only = np.array([pose_minima(states[i][None], sim.P[i], cw[i], *grid)[0]
                           for i in range(n)])
    # the box's faces matter: some polygon rims are nearer to a face than to any edge
    assert np.any(polys & (true < edges_only - 0.002))


def general_crossings(n, rng, sim):
    """Motions at 1-10 m/s through turned walls and polygon openings: the centre aimed at a
    random point near the rim, along the wall's normal or along x, the front starting 2-30 cm
    before the wall, attitude and servos moving."""
    walls, states, polys = [], [], []
    for c in range(n):
        w = random_general_wall(rng)
        row = general_wall_row(sim.cfg, w)
        s = rim_pose(rng, row, w)
        r = rotation(row[E_YAW], row[E_PITCH], row[E_ROLL])
        d = r[:, 0] if c % 2 else np.array([1.0, 0.0, 0.0])
        centre = np.array([row[E_X], row[E_Y], row[E_Z]])
        # move the centre back along d until it is 2-30 cm + the reach in front of the slab
        depth = (s[S_POS:S_POS + 3] - centre) @ r[:, 0]
        back = (depth + 0.5 * row[E_T] + sim.cfg.vehicle.reach + rng.uniform(0.02, 0.3)) \
            / (d @ r[:, 0])
        s[S_POS:S_POS + 3] -= back * d
        s[S_ATT:S_ATT + 2] = rng.uniform(-0.2, 0.2, 2)
        s[S_VEL:S_VEL + 3] = d * rng.uniform(1.0, 10.0)
        walls.append(row[None])
        states.append(s)
        polys.append(w["type"] == "polygon")
    return walls, states, polys


@pytest.mark.slow
def test_crossings_of_turned_and_polygon_walls():
    """No missed contact, no false alarm, and apart the reported clearance within the checker's
    slack of the truth, over steps through turned walls and polygon openings. The checker samples
    the box's faces too (its slack is the faces' spacing)."""
    n, n_steps = 200, 3
    rng = np.random.default_rng(3)
    sim = make_sim(n, [0.0, 0.02])
    walls, states, polys = general_crossings(n, rng, sim)
    for i in range(n):
        place(sim, i, states[i], walls[i])
    actions = grazing_actions(rng, states, n_steps)
    log = run_steps(sim, actions, n_steps)
    rows = check_steps(sim, log)
    faces = face_grid(sim.P[0], 5e-3)
    cfg = sim.cfg
    slack = CHECKER_SLACK + 5e-3 / math.sqrt(2)
    misses = alarms = near = contacts = 0
    over = under = 0.0
    for (k, i, true, clear, coll) in rows:
        if polys[i]:
            # the box's faces at the poses of the step (fine in time where the edges were near)
            s0, u = log[k][0][i], log[k][1][i]
            times = np.linspace(0.0, cfg.sim.dt, 65)
            st = fine_states(s0, u, sim.P[i], cfg.sim.dt, cfg.limits.servo_rate, times)
            cw = checker_walls(walls[i])
            true = min(true, min(face_minimum(q, sim.P[i], cw, faces) for q in st))
        near += abs(true) < NEAR
        contacts += bool(coll)
        misses += bool(true < -max(MISS_DEPTH, slack) and not coll)
        alarms += bool(coll and true > slack)
        if 0.0 < true < NEAR:
            over = max(over, clear - true)
            under = max(under, true - slack - clear)
    print({"steps": len(rows), "near": near, "contacts": contacts, "misses": misses,
           "alarms": alarms, "over": over, "under": under})
    assert near > 45 and contacts > 100
    assert misses == 0 and alarms == 0
    assert over < 2e-4 and under < 1e-6
