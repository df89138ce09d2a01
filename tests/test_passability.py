"""The passability label from the geometry (morph_gym.passability, docs/model.md section 6.2):
constructed openings, the closed forms it reproduces, the depth of a tilted slab, an opening only
asymmetric arms pass (ASYMMETRIC_T, morph_gym_baselines.irregular_report), and the clearance
ratio in the env's info."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from morph_gym.arms import H_ANGLE, X_ANGLE
from morph_gym.dynamics import vehicle_param_vector
from morph_gym.entrances import Entrance
from morph_gym.passability import (N_WITNESS, W_A, W_ARMS, W_B, W_PITCH, W_RATIO, W_ROLL,
                                   W_SYMMETRIC,
                                   search_opening)
from morph_gym_baselines.irregular_report import ASYMMETRIC_T, straight_clearance

def entrance(**d):
    return Entrance.from_dict({"center": [0.0, 0.0, 1.0], "thickness": 0.1, **d})


def ratio(e, cfg):
    return e.clearance_ratio(cfg.vehicle, cfg.limits)


def symmetric_ratio(e, cfg, angles):
    """The best clearance ratio with all four servo angles equal, over ``angles`` (the search
    with the servo range narrowed to one angle)."""
    poly = e.polygon()
    p = vehicle_param_vector(cfg.vehicle)
    out = np.zeros(N_WITNESS)
    return max(search_opening(poly[:, 0].copy(), poly[:, 1].copy(), len(poly), e.thickness,
                              e.frame, p, cfg.limits.roll_max, cfg.limits.pitch_max, th, th, out)
               for th in angles)


def test_search_reproduces_the_closed_forms(cfg):
    v = cfg.vehicle
    for w, h in ((0.4, 0.3), (0.26, 0.9), (0.9, 0.16)):
        upright = entrance(type="rectangle", width=w, height=h)
        as_polygon = entrance(type="polygon", vertices=[[-w / 2, -h / 2], [w / 2, -h / 2],
                                                        [w / 2, h / 2], [-w / 2, h / 2]])
        assert not upright.general and as_polygon.general
        assert ratio(as_polygon, cfg) == pytest.approx(upright.clearance_ratio(v), rel=1e-6)
    # a circle is searched as its inscribed 32-gon: within cos(pi / 32) of the closed form
    tilted = entrance(type="cylinder", radius=0.3, orientation={"roll": 0.3})
    closed = entrance(type="cylinder", radius=0.3).clearance_ratio(v)
    assert math.cos(math.pi / 32) * closed - 1e-6 <= ratio(tilted, cfg) <= closed + 1e-6


def test_ratio_scales_with_the_opening(cfg):
    for d in (dict(type="polygon", center=[0, 0, 1], vertices=[[-0.16, -0.3], [0.5, -0.3],
                                                               [0.5, -0.12], [0.16, -0.12],
                                                               [0.16, 0.5], [-0.16, 0.5]]),
              ASYMMETRIC_T):
        e = Entrance.from_dict(d)
        big = Entrance.from_dict({**d, "vertices": (1.7 * np.asarray(d["vertices"])).tolist()})
        assert ratio(big, cfg) == pytest.approx(1.7 * ratio(e, cfg), rel=1e-6)


def test_l_opening_labels(cfg):
    """An L whose column is 0.32 m wide: H fits it (ratio 0.16 / 0.125); 0.24 m wide it is
    impassable, whatever the foot."""
    e = entrance(type="polygon", vertices=[[-0.16, -0.3], [0.5, -0.3], [0.5, -0.12],
                                           [0.16, -0.12], [0.16, 0.5], [-0.16, 0.5]])
    assert ratio(e, cfg) == pytest.approx(0.16 / 0.125, rel=1e-6) and e.passable(cfg.vehicle,
                                                                                  cfg.limits)
    thin = entrance(type="polygon", vertices=[[-0.12, -0.3], [0.5, -0.3], [0.5, -0.25],
                                              [0.12, -0.25], [0.12, 0.5], [-0.12, 0.5]])
    assert not thin.passable(cfg.vehicle, cfg.limits)


def test_rolled_slot_within_and_beyond_the_roll_limit(cfg):
    """A 0.17 m slot: level H fits it upright; rolled by 0.2 rad the vehicle rolls with it (limit
    0.21 rad); rolled by 0.5 rad no reachable roll fits the body's section."""
    assert entrance(type="rectangle", width=0.9, height=0.17).passable(cfg.vehicle)
    rolled = entrance(type="rectangle", width=0.9, height=0.17, orientation={"roll": 0.2})
    w = rolled.search(cfg.vehicle, cfg.limits)
    assert w[W_RATIO] > 1.0 and w[W_ROLL] == pytest.approx(cfg.limits.roll_max)
    assert not entrance(type="rectangle", width=0.9, height=0.17,
                        orientation={"roll": 0.5}).passable(cfg.vehicle, cfg.limits)


def test_depth_of_a_tilted_slab_decides(cfg):
    """A 0.40 m slot yawed by 0.6 rad: the H crosses it along x when the wall is 5 cm thick; 20 cm
    thick, its depth shifts the section by another 10 cm and nothing fits."""
    thin = entrance(type="rectangle", width=0.4, height=0.5, thickness=0.05,
                    orientation={"yaw": 0.6})
    thick = entrance(type="rectangle", width=0.4, height=0.5, thickness=0.2,
                     orientation={"yaw": 0.6})
    assert thin.passable(cfg.vehicle, cfg.limits) and not thick.passable(cfg.vehicle, cfg.limits)
    w = thin.search(cfg.vehicle, cfg.limits)
    n = thin.normal
    # the witness crosses along x: d = n + a u + b v is parallel to x
    d = n + w[W_A] * thin.frame[:, 1] + w[W_B] * thin.frame[:, 2]
    assert np.allclose(d[1:] / d[0], 0.0, atol=1e-9)


def test_an_opening_only_asymmetric_arms_pass(cfg):
    """ASYMMETRIC_T is labelled passable; its witness flies level and folds the arms differently;
    every symmetric configuration (all four servo angles equal, on a 1.9 degree grid, any
    searched attitude and direction) falls short of fitting; a straight flight along the witness
    passes, and with X, H or any symmetric grid angle instead it collides."""
    e = Entrance.from_dict(ASYMMETRIC_T)
    w = e.search(cfg.vehicle, cfg.limits)
    assert w[W_RATIO] == pytest.approx(1.15, rel=1e-3) and e.passable(cfg.vehicle, cfg.limits)
    assert w[W_ROLL] == 0.0 and w[W_PITCH] == 0.0          # level
    arms = w[W_ARMS:W_ARMS + 4]
    assert np.ptp(arms) > 0.5                              # left and right folded differently
    assert w[W_SYMMETRIC] < 0.95
    angles = np.linspace(0.0, math.pi / 2, 49)
    assert symmetric_ratio(e, cfg, angles) < 0.95
    assert straight_clearance(cfg, ASYMMETRIC_T, w, arms) > 0.0
    for th in [X_ANGLE, H_ANGLE, *angles[::4]]:
        assert straight_clearance(cfg, ASYMMETRIC_T, w, np.full(4, th)) < 0.0, th


def test_clearance_ratio_in_the_info(cfg):
    e = Entrance.from_dict(ASYMMETRIC_T)
    sc = {"start": [0.0, 0.0, 3.0], "goals": [[5.5, 0.0, 1.0]], "entrances": [ASYMMETRIC_T]}
    env = gym.make("MorphEntrance-v0", scenario=sc)
    _, info = env.reset(seed=0)
    assert info["clearance_ratio"] == pytest.approx(ratio(e, cfg)) and info["passable"]
    imp = dict(ASYMMETRIC_T, vertices=(0.8 * np.asarray(ASYMMETRIC_T["vertices"])).tolist())
    _, info = gym.make("MorphEntrance-v0", scenario=dict(sc, entrances=[imp])).reset(seed=0)
    assert info["clearance_ratio"] == pytest.approx(0.8 * ratio(e, cfg), rel=1e-6)
    assert not info["passable"]
