"""Honest collision checking against hand-built cases: the real geometry, continuously in time
(docs/model.md, section 7). tests/test_collision_property.py compares the simulator with an
independent brute-force checker on random states and motions."""

import math

import numpy as np
import pytest

from morph_gym import load_config
from morph_gym.arms import N_POINTS, X_ANGLE, H_ANGLE, vehicle_points
from morph_gym.collision import (opening_margin, point_clearance, segment_clearance,
                                 sweep_clearance, vehicle_clearance)
from morph_gym.dynamics import vehicle_param_vector
from morph_gym.entrances import N_ECOLS, Entrance, Scenario, pack_entrances
from morph_gym.env import MorphEntranceEnv
from morph_gym.params import MIN_WALL_THICKNESS

from conftest import vehicle_state


def walls(cfg, *entrances):
    sc = Scenario.from_dict({"start": [-5.0, 0.0, 1.0], "goals": [[20.0, 0.0, 1.0]],
                             "entrances": list(entrances)})
    ents = np.zeros((4, N_ECOLS))
    n = pack_entrances(sc, cfg.vehicle, ents)
    return ents[:n].copy()


def cyl(radius, x=0.0, y=0.0, z=1.0, t=0.1):
    return {"type": "cylinder", "center": [x, y, z], "radius": radius, "thickness": t}


def sweep(cfg, s0, s1, ents, dt=0.05, p=None):
    """``[clearance, lowest z, poses checked, r_front, r_rear]`` of the motion s0 -> s1 (servos
    already at their targets)."""
    p = vehicle_param_vector(cfg.vehicle) if p is None else p
    out = np.empty(5)
    scratch = [np.empty((N_POINTS, 3)) for _ in range(3)]
    sweep_clearance(s0, s1, s1[8:].copy(), dt, p, ents, len(ents), cfg.limits.servo_rate,
                    cfg.sim.collision_tolerance, *scratch, out)
    return out


def fly_through(cfg, ents, y=0.0, z=1.0, arms=X_ANGLE, speed=1.0, dt=0.05, x0=-1.0, x1=1.0):
    """Min clearance along a straight constant-speed pass, checked step by step with sweeps."""
    best = np.inf
    xs = np.arange(x0, x1 + 1e-9, speed * dt)
    for xa, xb in zip(xs[:-1], xs[1:]):
        out = sweep(cfg, vehicle_state(xa, y, z, speed, arms), vehicle_state(xb, y, z, speed, arms), ents, dt)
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
    s0, s1 = vehicle_state(-0.4, vx=16.0), vehicle_state(0.4, vx=16.0)
    for s in (s0, s1):
        assert vehicle_clearance(s[:3], 0, 0, s[8:], p, ents) > 0.0
    out = sweep(cfg, s0, s1, ents)
    assert out[0] < -0.005 and out[2] > 2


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


@pytest.mark.parametrize("thickness", [MIN_WALL_THICKNESS, 0.001])
@pytest.mark.parametrize("speed", [5.0, 20.0, 40.0])
@pytest.mark.parametrize("x0", [0.0, 2.5e-4, 5e-4, 7.5e-4, 1e-3])
def test_thinnest_walls_are_hit_at_any_speed(thickness, speed, x0):
    """Arms straight out lie in the wall's plane: the body fits the 0.4 m opening, the 0.85 m
    arm span does not. However thin the wall (down to the minimum), fast the crossing and
    placed the start (``x0`` shifts where the control samples fall), the env reports the
    contact."""
    sc = {"start": {"position": [x0, 0.0, 1.0], "velocity": [speed, 0.0, 0.0],
                    "arms": [0.0] * 4},
          "goals": [[8.0, 0.0, 1.0]],
          "entrances": [{"type": "rectangle", "center": [1.5, 0.0, 1.0], "width": 0.4,
                         "height": 0.4, "thickness": thickness}]}
    env = MorphEntranceEnv(scenario=sc)
    env.reset(seed=0)
    hit = False
    for _ in range(40):
        obs, _, term, _, info = env.step(np.array([0, 0, 0, -1, -1, -1, -1], dtype=np.float32))
        hit |= bool(info["collision"])
        if term:
            break
    assert hit and info["clearance"] < 0


@pytest.mark.parametrize("thickness", [MIN_WALL_THICKNESS * 0.8, 1e-12, 0.0, -0.1])
def test_walls_thinner_than_the_minimum_are_rejected(thickness):
    with pytest.raises(ValueError, match="thickness"):
        Entrance.from_dict({"type": "cylinder", "center": [1, 0, 1], "radius": 0.2,
                            "thickness": thickness})


def test_randomised_walls_respect_the_minimum():
    with pytest.raises(ValueError, match="randomization.thickness"):
        load_config(overrides={"randomization": {"thickness": [1e-4, 0.2]}})


@pytest.mark.parametrize("value", [0.0, -1e-4, True, "x", float("nan"), 1e-3,
                                   0.5 * MIN_WALL_THICKNESS * 1.01])
def test_bad_collision_tolerance_is_rejected(value):
    with pytest.raises(ValueError, match="sim.collision_tolerance"):
        load_config(overrides={"sim": {"collision_tolerance": value}})


@pytest.mark.parametrize("key, value", [("substep_fraction", 100), ("max_substeps", True)])
def test_the_old_substep_settings_are_gone(key, value):
    with pytest.raises(ValueError, match=f"sim.{key}"):
        load_config(overrides={"sim": {key: value}})


def _front_right_tip(cfg, arms):
    """The front arm tip on the -y side (arm 4) of the level vehicle at (0, 0, 1)."""
    p = vehicle_param_vector(cfg.vehicle)
    pts = np.empty((N_POINTS, 3))
    vehicle_points(0.0, 0.0, 1.0, 0.0, 0.0, np.asarray(arms, dtype=float), p, pts)
    return p, pts[15]


def test_clearance_is_the_penetration_depth(cfg):
    """An arm tip 1 mm into the wall's face, 16 mm beside the opening: the depth is 1 mm (the
    sideways margin at the face, 15 mm, is not a depth)."""
    p, tip = _front_right_tip(cfg, [X_ANGLE] * 4)
    face = tip[0] - 0.001
    rim = tip[1] + 0.016            # the opening ends 16 mm short of the tip, towards +y
    ents = walls(cfg, {"type": "rectangle", "center": [face + 0.05, rim + 1.0, 1.0],
                       "width": 2.0, "height": 1.0, "thickness": 0.1})
    c = vehicle_clearance([0, 0, 1], 0, 0, [X_ANGLE] * 4, p, ents)
    assert c == pytest.approx(-0.001, abs=1e-9)


def test_positive_clearance_is_the_distance_to_a_mid_arm_point(cfg):
    """An arm pointing at the wall near the rim: the nearest point is in the middle of the arm,
    at the perpendicular distance from the rim line (the tip is farther). The other front arm is
    folded sideways, away from the wall."""
    arms = [0.0, X_ANGLE, X_ANGLE, X_ANGLE]
    p, tip = _front_right_tip(cfg, arms)
    face = tip[0] + 0.001           # the tip 1 mm in front of the face ...
    rim = tip[1] + 0.05             # ... and 5 cm inside the opening, which ends towards +y
    ents = walls(cfg, {"type": "rectangle", "center": [face + 0.05, rim - 1.0, 1.0],
                       "width": 2.0, "height": 1.0, "thickness": 0.1})
    c = vehicle_clearance([0, 0, 1], 0, 0, arms, p, ents)
    # the arm runs at 45 degrees in x-y: distance from the rim line (face, rim) to the arm's line
    d = np.array([1.0, -1.0]) / math.sqrt(2.0)
    rel = np.array([face, rim]) - tip[:2]
    expected = abs(rel[0] * d[1] - rel[1] * d[0])
    assert c == pytest.approx(expected, abs=1e-9)
    assert c < math.hypot(0.001, 0.05) - 0.01        # well below the tip's own distance


def test_segment_clearance_exact_against_dense_sampling():
    """The exact segment minimum never exceeds the densest samples' and lies within their
    spacing, for random segments around both opening types and thin and thick walls."""
    rng = np.random.default_rng(3)
    s = np.linspace(0.0, 1.0, 4001)
    for k in range(400):
        cyl = k % 2 == 0
        e = np.array([0.0 if cyl else 1.0, 0.0, 0.0, 0.0, rng.uniform(0.1, 0.4),
                      rng.uniform(0.1, 0.4), rng.choice([5e-4, 0.01, 0.2]), 1.0])
        if cyl:
            e[5] = e[4]
        a = rng.normal(0, 0.3, 3)
        b = a + rng.normal(0, 0.3, 3)
        exact = segment_clearance(*a, *b, e, np.inf)
        q = a + s[:, None] * (b - a)
        dense = min(point_clearance(x, y, z, e) for x, y, z in q)
        step = np.linalg.norm(b - a) / (len(s) - 1)
        assert exact <= dense + 1e-12 and exact >= dense - step


@pytest.mark.parametrize("yaw", [0.0, math.pi / 4])
def test_a_step_leaving_a_wall_reports_its_closest_pose(cfg, yaw):
    """The vehicle in X, an arm tip pointing along the wall's normal (a 45-degree turned wall
    lets it reach its full ``max_reach`` that way), starts 1 cm clear and leaves at 10 m/s. The
    reported clearance is the closest pose's, not the far end pose's: a step is judged by its end
    pose alone only when every point stays ACCURACY_RANGE or more from every wall."""
    from morph_gym.arms import max_reach
    from morph_gym.collision import ACCURACY_RANGE

    p = vehicle_param_vector(cfg.vehicle)
    # the opening is 1.5 m above the vehicle's path: it faces solid wall
    wall = {"type": "rectangle", "center": [0.0, 0.0, 2.5], "width": 0.5, "height": 0.5,
            "thickness": 0.1}
    if yaw:
        wall["orientation"] = {"yaw": yaw}
    sc = Scenario.from_dict({"start": [-3.0, 0.0, 1.0], "goals": [[5.0, 0.0, 1.0]],
                             "entrances": [wall]})
    ents = np.zeros((1, N_ECOLS))
    pack_entrances(sc, cfg.vehicle, ents, cfg.limits)
    n = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    pts = np.empty((N_POINTS, 3))
    vehicle_points(0.0, 0.0, 1.0, 0.0, 0.0, np.full(4, X_ANGLE), p, pts)
    # how far the vehicle reaches along n (the propeller disc's radius beyond the tip)
    ext = float(np.max(pts @ n)) + cfg.vehicle.prop_radius
    if yaw:
        assert ext == pytest.approx(max_reach(p), abs=1e-9)
    face = np.array([0.0, 0.0, 1.0]) - 0.05 * n
    centre = face - n * (ext + 0.01)
    v = -10.0 * n
    s0 = vehicle_state(*centre, arms=X_ANGLE)
    s0[3:6] = v
    s1 = s0.copy()
    s1[0:3] = centre + 0.05 * v
    out = sweep(cfg, s0, s1, ents)
    still = s0.copy()
    still[3:6] = 0.0
    start = sweep(cfg, still, still, ents)[0]
    assert start == pytest.approx(0.01, abs=1e-3)
    assert out[0] <= start + 1e-12 and out[2] > 1
    # leaving with the centre farther than max_reach + ACCURACY_RANGE, the end pose alone decides
    far0 = vehicle_state(*(face - n * (max_reach(p) + ACCURACY_RANGE + 0.01)), arms=X_ANGLE)
    far0[3:6] = v
    far1 = far0.copy()
    far1[0:3] = far0[0:3] + 0.05 * v
    out = sweep(cfg, far0, far1, ents)
    assert out[2] == 1 and out[0] > ACCURACY_RANGE
