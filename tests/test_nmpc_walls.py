"""The exact NMPC on turned walls and polygon openings (morph_gym.nmpc.walls, docs/nmpc.md
"Walls"): constructed L, T and cross openings in turned walls, an impassable polygon, the opening
only asymmetric arms pass, the wall rows against the geometry, and the opening's search order."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from morph_gym.entrances import Entrance
from morph_gym.layout import OBS_WALL_DIM
from morph_gym.nmpc import NMPCPolicy
from morph_gym.nmpc.model import NMPC_STATE, NX, PW_CROSS, PW_DIR
from morph_gym.passability import W_ARMS, W_PITCH, W_ROLL

OBSERVE = {"openings": {"observe": True}}

# level clearance ratio 1.2 each (the search with roll and pitch at 0)
CASES = {
    "L": ({"yaw": 0.4, "roll": 0.3},
          [[-0.3631, -0.3631], [0.3631, -0.3631], [0.3631, -0.0799], [-0.0799, -0.0799],
           [-0.0799, 0.3631], [-0.3631, 0.3631]]),
    "T": ({"pitch": 0.3, "roll": -0.4},
          [[-0.5901, 0.2065], [-0.1711, 0.2065], [-0.1711, -0.5311], [0.1711, -0.5311],
           [0.1711, 0.2065], [0.5901, 0.2065], [0.5901, 0.5311], [-0.5901, 0.5311]]),
    "cross": ({"yaw": -0.3, "roll": 0.5},
              [[-0.1836, -0.6798], [0.1836, -0.6798], [0.1836, -0.1632], [0.6798, -0.1632],
               [0.6798, 0.1632], [0.1836, 0.1632], [0.1836, 0.6798], [-0.1836, 0.6798],
               [-0.1836, 0.1632], [-0.6798, 0.1632], [-0.6798, -0.1632], [-0.1836, -0.1632]]),
}


def scenario(orientation, vertices, start=(0.0, 0.3, 1.2), centre=(2.2, 0.0, 1.3),
             goal=(4.0, -0.2, 1.3), t=0.1):
    return {"start": list(start), "goals": [list(goal)],
            "entrances": [{"type": "polygon", "center": list(centre), "thickness": t,
                           "orientation": orientation, "vertices": vertices}]}


def fly(sc, steps=400):
    env = gym.make("MorphEntrance-v0", scenario=sc, overrides=OBSERVE)
    pol = NMPCPolicy(env, verbose=False)
    obs, info = env.reset(seed=0)
    assert obs.shape == (OBS_WALL_DIM,)
    low = np.inf
    arms = []
    for _ in range(steps):
        a, _ = pol.predict(obs)
        obs, _, term, trunc, info = env.step(a)
        low = min(low, info["clearance"])
        arms.append(env.unwrapped.state[8:].copy())
        if term or trunc:
            break
    return info, low, np.array(arms), pol


@pytest.mark.parametrize("name", sorted(CASES))
def test_expert_passes_constructed_openings(name):
    info, low, _, pol = fly(scenario(*CASES[name]))
    assert info["is_success"] and not info["collision"], (name, info["entrances_passed"])
    assert 0.0 < low < 0.2                                    # it went through the opening
    assert pol.stats["fallbacks"] == 0


def test_expert_stops_before_an_impassable_polygon():
    orientation, vertices = CASES["L"]
    small = (0.6 * np.asarray(vertices)).tolist()
    sc = scenario(orientation, small)
    e = Entrance.from_dict(sc["entrances"][0])
    from morph_gym import load_config
    cfg = load_config()
    assert not e.passable(cfg.vehicle, cfg.limits)
    info, low, _, _ = fly(sc, steps=300)
    assert info["held"] and info["is_success"] and low > 0.0


def test_wall_rows_hold_along_the_crossing_line():
    """At the witness's attitude and servo angles, every point on the crossing line through the
    band satisfies every wall row (they encode the witness's fit, with margin)."""
    orientation, vertices = CASES["T"]
    env = gym.make("MorphEntrance-v0", scenario=scenario(orientation, vertices),
                   overrides=OBSERVE)
    pol = NMPCPolicy(env, verbose=False)
    obs, _ = env.reset(seed=0)
    x0, ps = pol.problem(obs)
    op = pol.walls.opening(obs)
    x = np.zeros(NX)
    x[NMPC_STATE["attitude"]] = op.witness[W_ROLL], op.witness[W_PITCH]
    x[NMPC_STATE["arms"]] = op.witness[W_ARMS:W_ARMS + 4]
    for s in np.linspace(-0.8, 0.8, 9):
        x[:3] = ps[PW_CROSS:PW_CROSS + 3] + s * ps[PW_DIR:PW_DIR + 3]
        assert np.array(pol.ocp.G(x, ps)).max() < 0.0, s
    # 20 cm off the line inside the band some row is violated
    x[:3] = ps[PW_CROSS:PW_CROSS + 3] + np.cross(ps[PW_DIR:PW_DIR + 3], [0, 0, 1]) * 0.2
    assert np.array(pol.ocp.G(x, ps)).max() > 0.0


def test_wall_observation_is_checked():
    orientation, vertices = CASES["L"]
    env = gym.make("MorphEntrance-v0", scenario=scenario(orientation, vertices),
                   overrides=OBSERVE)
    pol = NMPCPolicy(env, verbose=False)
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        pol.predict(obs[:27])
    bad = obs.copy()
    bad[-1] = math.nan
    with pytest.raises(ValueError, match="opening_vertices"):
        pol.predict(bad)


def test_expert_passes_the_asymmetric_only_opening():
    """The opening only asymmetric arms pass (tests/test_passability.py: X, H and every
    symmetric configuration collide there): the expert dives through it along the wall's normal
    with its left and right arms folded differently, without contact."""
    from morph_gym_baselines.irregular_report import ASYMMETRIC_T

    e = Entrance.from_dict(ASYMMETRIC_T)
    c, n = np.asarray(e.center), e.normal
    sc = {"start": (c - 2.0 * n).tolist(), "goals": [(c + 1.6 * n).tolist()],
          "entrances": [ASYMMETRIC_T]}
    info, low, arms, _ = fly(sc)
    assert info["is_success"] and not info["collision"] and low > 0.0
    assert np.ptp(arms, axis=1).max() > 1.0              # one arm spread, another folded


def test_the_opening_search_order_gives_the_full_searchs_label():
    """An opening runs the preferred narrower searches first and the full one only when neither
    fits: on random irregular openings its label is still the full search's, and its witness the
    first preferred configuration that leaves its ratio (else the full search's)."""
    from morph_gym.dynamics import vehicle_param_vector
    from morph_gym.nmpc.config import load_nmpc_config
    from morph_gym.nmpc.walls import WallPlanner
    from morph_gym.passability import N_DIRECTIONS, N_WITNESS, W_RATIO, search_opening

    env = gym.make("MorphEntranceIrregular-v0")
    cfg, nmpc = env.unwrapped.cfg, load_nmpc_config()
    planner = WallPlanner(cfg, nmpc)
    p, lim = vehicle_param_vector(cfg.vehicle), cfg.limits
    prefer = (float(nmpc.exact["prefer_x_ratio"]), float(nmpc.exact["prefer_level_ratio"]))
    kinds = set()
    for seed in range(40):
        obs, _ = env.reset(seed=seed)
        op = planner.opening(obs)
        if op is None:
            continue
        ys, zs = op.poly[:, 0].copy(), op.poly[:, 1].copy()
        args = (ys, zs, len(ys), op.thickness, op.frame, p)
        full, level_x, level = (np.zeros(N_WITNESS) for _ in range(3))
        search_opening(*args, lim.roll_max, lim.pitch_max, *lim.arm_range, full)
        search_opening(*args, 0.0, 0.0, *lim.arm_range, level_x, 1, 1 << (N_DIRECTIONS - 1))
        search_opening(*args, 0.0, 0.0, *lim.arm_range, level, 1)
        assert op.passable == (full[W_RATIO] > 1.0)
        if level_x[W_RATIO] >= prefer[0]:
            expect, kind = level_x, "x"
        elif level[W_RATIO] >= prefer[1]:
            expect, kind = level, "level"
        else:
            expect, kind = full, "full"
        np.testing.assert_array_equal(op.witness, expect)
        kinds.add(kind)
    assert kinds == {"x", "level", "full"}        # every branch met
