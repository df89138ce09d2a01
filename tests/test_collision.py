"""Honest collision checking against hand-built cases: the real geometry, continuously in time
(docs/model.md, section 7)."""

import math

import numpy as np
import pytest

from morph_gym.arms import N_POINTS, X_ANGLE, H_ANGLE, vehicle_points
from morph_gym.collision import opening_margin, point_clearance, sweep_clearance, vehicle_clearance
from morph_gym.dynamics import vehicle_param_vector
from morph_gym.entrances import Scenario, pack_entrances


def walls(cfg, *entrances):
    sc = Scenario.from_dict({"start": [-5.0, 0.0, 1.0], "goals": [[20.0, 0.0, 1.0]],
                             "entrances": list(entrances)})
    ents = np.zeros((4, 8))
    n = pack_entrances(sc, cfg.vehicle, ents)
    return ents[:n].copy()


def cyl(radius, x=0.0, y=0.0, z=1.0, t=0.1):
    return {"type": "cylinder", "center": [x, y, z], "radius": radius, "thickness": t}


def state(x, y=0.0, z=1.0, vx=0.0, arms=X_ANGLE, phi=0.0, theta=0.0):
    s = np.zeros(12)
    s[:3] = x, y, z
    s[3] = vx
    s[6], s[7] = phi, theta
    s[8:] = arms
    return s


def fly_through(cfg, ents, y=0.0, z=1.0, arms=X_ANGLE, speed=1.0, dt=0.05, x0=-1.0, x1=1.0):
    """Min clearance along a straight constant-speed pass, checked step by step with sweeps."""
    p = vehicle_param_vector(cfg.vehicle)
    out = np.empty(5)
    a, b = np.empty((N_POINTS, 3)), np.empty((N_POINTS, 3))
    best = np.inf
    xs = np.arange(x0, x1 + 1e-9, speed * dt)
    for xa, xb in zip(xs[:-1], xs[1:]):
        sweep_clearance(state(xa, y, z, speed, arms), state(xb, y, z, speed, arms), dt, p, ents,
                        len(ents), cfg.sim.substep_fraction, cfg.sim.max_substeps, a, b, out)
        best = min(best, out[0])
    return best


def test_point_clearance_is_exact_on_constructed_points(cfg):
    e = walls(cfg, cyl(0.25))[0]
    assert point_clearance(-1.0, 5.0, 1.0, e) == pytest.approx(0.95)       # in front of the face
    assert point_clearance(0.0, 0.0, 1.0, e) == pytest.approx(0.25)        # hole centre
    assert point_clearance(0.0, 0.3, 1.0, e) == pytest.approx(-0.05)       # inside the solid
    assert point_clearance(-0.08, 0.28, 1.0, e) == pytest.approx(0.03)     # before the solid
    assert point_clearance(-0.08, 0.22, 1.0, e) == pytest.approx(0.03 * math.sqrt(2))  # rim edge
    assert opening_margin(0.4, 1.0, e) == pytest.approx(-0.15)
    r = walls(cfg, {"type": "rectangle", "center": [0, 0, 1], "width": 0.4, "height": 0.2,
                    "thickness": 0.1})[0]
    assert opening_margin(0.05, 1.0, r) == pytest.approx(0.1)
    assert opening_margin(0.0, 1.05, r) == pytest.approx(0.05)
    assert opening_margin(0.3, 1.2, r) == pytest.approx(math.hypot(0.1, 0.1) * -1)


def test_centred_pass_through_wide_hole_is_clear(cfg):
    assert fly_through(cfg, walls(cfg, cyl(0.5))) > 0.1


def test_x_configuration_through_half_metre_circle_collides(cfg):
    # X span 0.674 m > 0.5 m opening
    assert fly_through(cfg, walls(cfg, cyl(0.25))) < 0


def test_h_configuration_through_half_metre_circle_is_clear(cfg):
    # H span 0.25 m; the body section's corner is 0.146 m from the centre: 0.104 m margin
    c = fly_through(cfg, walls(cfg, cyl(0.25)), arms=H_ANGLE)
    assert c == pytest.approx(0.25 - math.hypot(0.125, 0.075), abs=1e-9)


@pytest.mark.parametrize("offset, collides", [(0.05, False), (0.09, False), (0.12, True),
                                              (0.2, True)])
def test_off_centre_beyond_margin_collides(cfg, offset, collides):
    c = fly_through(cfg, walls(cfg, cyl(0.25)), y=offset, arms=H_ANGLE)
    assert (c < 0) == collides


def test_rectangle_pass(cfg):
    rect = {"type": "rectangle", "center": [0, 0, 1], "width": 0.3, "height": 0.5,
            "thickness": 0.1}
    assert fly_through(cfg, walls(cfg, rect), arms=H_ANGLE) == pytest.approx(0.025)
    assert fly_through(cfg, walls(cfg, rect), arms=X_ANGLE) < 0


def test_fast_thin_wall_crossing_cannot_be_skipped(cfg):
    """16 m/s (0.8 m per step, more than the vehicle's length) through a 2 cm wall, outside the
    hole: both sampled end poses are clear of the wall, the sweep still finds the collision."""
    ents = walls(cfg, cyl(0.2, y=2.0, t=0.02))
    p = vehicle_param_vector(cfg.vehicle)
    s0, s1 = state(-0.4, vx=16.0), state(0.4, vx=16.0)
    for s in (s0, s1):
        assert vehicle_clearance(s[:3], 0, 0, s[8:], p, ents) > 0.0
    out = np.empty(5)
    sweep_clearance(s0, s1, 0.05, p, ents, 1, 0.5, 1024, np.empty((16, 3)), np.empty((16, 3)),
                    out)
    assert out[0] < 0 and out[2] >= 80


def test_tilted_vehicle_clips_the_rim(cfg):
    """Roll lifts one side of the H configuration: level passes, 0.21 rad roll does not."""
    ents = walls(cfg, {"type": "rectangle", "center": [0, 0, 1], "width": 0.27, "height": 0.17,
                       "thickness": 0.1})
    p = vehicle_param_vector(cfg.vehicle)
    assert vehicle_clearance([0, 0, 1], 0.0, 0.0, [H_ANGLE] * 4, p, ents) > 0
    assert vehicle_clearance([0, 0, 1], 0.21, 0.0, [H_ANGLE] * 4, p, ents) < 0


def test_vehicle_points_frame(cfg):
    """Drawing +y (arms 1 and 4) is world +x; the front tips span world y."""
    p = vehicle_param_vector(cfg.vehicle)
    pts = np.empty((16, 3))
    vehicle_points(0.0, 0.0, 0.0, 0.0, 0.0, np.full(4, X_ANGLE), p, pts)
    tip1, tip4 = pts[12], pts[15]
    assert tip1[0] > 0 and tip4[0] > 0                 # front
    assert tip1[1] == pytest.approx(-tip4[1])
    assert abs(tip1[1] - tip4[1]) == pytest.approx(0.674264, abs=1e-6)
    vehicle_points(0.0, 0.0, 0.0, 0.1, 0.0, np.full(4, X_ANGLE), p, pts)
    # positive roll tilts thrust towards -y (ay = -sin(phi) T): the +y side goes up
    side_up = pts[np.argmax(pts[:, 1]), 2]
    assert side_up > 0
