"""Irregular and tilted openings: the schema, the wall frame, packing, the sampler of
MorphEntranceIrregular-v0, and the collision check on constructed polygon and tilted walls
(docs/model.md, sections 6.1 and 7.1)."""

from __future__ import annotations

import hashlib
import json
import math

import gymnasium as gym
import numpy as np
import pytest
import yaml

from morph_gym.arms import H_ANGLE, N_POINTS, X_ANGLE
from morph_gym.collision import sweep_clearance, vehicle_clearance
from morph_gym.dynamics import vehicle_param_vector
from morph_gym.entrances import (E_GENERAL, E_PASSABLE, E_RATIO, N_ECOLS, Entrance, Scenario,
                                 pack_entrances, resolve_scenario, sample_scenario,
                                 scenario_from_arrays)
from morph_gym.params import load_config
from morph_gym.polygon import wall_frame

from conftest import vehicle_state

L_OPENING = [[-0.16, -0.3], [0.5, -0.3], [0.5, -0.12], [0.16, -0.12], [0.16, 0.5], [-0.16, 0.5]]
# a square opening with a 2 cm tongue of solid hanging from its top edge down to its centre
TONGUE = [[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [0.01, 0.3], [0.01, 0.0], [-0.01, 0.0],
          [-0.01, 0.3], [-0.3, 0.3]]


def polygon(vertices, center=(0.0, 0.0, 1.0), t=0.1, **orientation):
    d = {"type": "polygon", "center": list(center), "vertices": vertices, "thickness": t}
    if orientation:
        d["orientation"] = orientation
    return d


def rect(w, h, center=(0.0, 0.0, 1.0), t=0.1, **orientation):
    d = {"type": "rectangle", "center": list(center), "width": w, "height": h, "thickness": t}
    if orientation:
        d["orientation"] = orientation
    return d


def walls(cfg, *entrances):
    sc = Scenario.from_dict({"start": [-5.0, 0.0, 1.0], "goals": [[20.0, 0.0, 1.0]],
                             "entrances": list(entrances)})
    ents = np.zeros((4, N_ECOLS))
    n = pack_entrances(sc, cfg.vehicle, ents, cfg.limits)
    return ents[:n].copy()


def fly_through(cfg, ents, y=0.0, z=1.0, arms=X_ANGLE, speed=1.0, dt=0.05, x0=-1.0, x1=1.0,
                phi=0.0):
    """Least clearance of a straight constant-speed pass along x, checked with sweeps."""
    p = vehicle_param_vector(cfg.vehicle)
    out = np.empty(5)
    scratch = [np.empty((N_POINTS, 3)) for _ in range(3)]
    best = np.inf
    xs = np.arange(x0, x1 + 1e-9, speed * dt)
    for xa, xb in zip(xs[:-1], xs[1:]):
        s0 = vehicle_state(xa, y, z, speed, arms, phi)
        s1 = vehicle_state(xb, y, z, speed, arms, phi)
        sweep_clearance(s0, s1, s1[8:].copy(), dt, p, ents, len(ents), cfg.limits.servo_rate,
                        cfg.sim.collision_tolerance, *scratch, out)
        best = min(best, out[0])
    return best


# --- schema ------------------------------------------------------------------------------------

def test_polygon_and_orientation_round_trip(tmp_path):
    d = {"start": [0, 0, 1], "goals": [[4, 0, 1]],
         "entrances": [polygon(L_OPENING, (2.0, 0.0, 1.0), yaw=0.3, pitch=-0.2, roll=1.0),
                       rect(0.5, 0.3, (3.0, 0.0, 1.0))]}
    sc = Scenario.from_dict(d)
    e = sc.entrances[0]
    assert e.type == "polygon" and e.orientation == (0.3, -0.2, 1.0) and e.general
    assert not sc.entrances[1].general and "orientation" not in sc.entrances[1].to_dict()
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(sc.to_dict()))
    assert resolve_scenario(tmp_path / "s.yaml").entrances == sc.entrances
    assert Entrance.from_dict(json.loads(json.dumps(e.to_dict()))) == e
    # a partial orientation defaults the rest to 0; every type takes one
    c = Entrance.from_dict({"type": "cylinder", "center": [0, 0, 1], "radius": 0.3,
                            "orientation": {"pitch": 0.5}})
    assert c.orientation == (0.0, 0.5, 0.0) and c.general


@pytest.mark.parametrize("vertices, match", [
    ([[0, 0], [1, 0]], "3 to 16 vertices"),
    ([[0, 0], [1, 0], [1, 1], [0, 1]] * 5, "3 to 16 vertices"),
    ([[0, 0], [1, 0], [0, 1], [1, 1]], "intersect"),                  # a bow tie
    ([[0, 0], [1, 0], [1, 0], [0, 1]], "coincide"),
    ([[0, 0], [1, 0], [2, 0]], "zero area|fold back"),
    ([[0, 0], [1, 0], [0.5, 0.0], [0.5, 1.0]], "fold back|intersect"),
    ([[0, 0], [1, float("nan")], [0, 1]], r"vertices\[1\]\[1\]"),
    ([[0, 0], [1, 0, 3], [0, 1]], r"vertices\[1\]"),
    ("square", "vertices"),
    ([[0, 0], [2, 0], [2, 2], [1, 0.5], [0, 2], [1.5, -0.5]], "intersect"),
])
def test_bad_vertices_name_the_field(vertices, match):
    with pytest.raises(ValueError, match=r"entrance\.vertices") as err:
        Entrance.from_dict({"type": "polygon", "center": [0, 0, 1], "vertices": vertices})
    assert err.match(match)


@pytest.mark.parametrize("orientation, field", [
    ({"yaw": 1.1}, r"orientation\.yaw"),
    ({"pitch": -1.1}, r"orientation\.pitch"),
    ({"roll": float("inf")}, r"orientation\.roll"),
    ({"twist": 0.1}, r"orientation\.twist"),
    ({"yaw": "a lot"}, r"orientation\.yaw"),
    ([0.1, 0.2, 0.3], r"orientation"),
])
def test_bad_orientation_names_the_field(orientation, field):
    for base in ({"type": "cylinder", "radius": 0.3}, {"type": "polygon", "vertices": TONGUE}):
        with pytest.raises(ValueError, match=r"entrance\." + field):
            Entrance.from_dict({**base, "center": [0, 0, 1], "orientation": orientation})


def test_limits_are_sixty_degrees_and_roll_is_free():
    e = Entrance.from_dict(rect(0.5, 0.3, yaw=math.pi / 3, pitch=-math.pi / 3, roll=5.0))
    assert e.orientation == (math.pi / 3, -math.pi / 3, 5.0)
    with pytest.raises(ValueError, match="60 degrees"):
        Entrance.from_dict(rect(0.5, 0.3, yaw=math.pi / 3 + 1e-6))


def test_wall_frame_conventions():
    f = np.empty((3, 3))
    wall_frame(0.0, 0.0, 0.0, f)
    assert np.array_equal(f, np.eye(3))
    yaw, pitch, roll = 0.4, -0.3, 1.2
    wall_frame(yaw, pitch, roll, f)
    assert np.allclose(f.T @ f, np.eye(3)) and np.isclose(np.linalg.det(f), 1.0)
    # the normal: turned by yaw about z, then by pitch about the wall's horizontal axis
    assert np.allclose(f[:, 0], [math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch),
                                 -math.sin(pitch)])
    g = np.empty((3, 3))
    wall_frame(yaw, pitch, 0.0, g)
    assert np.allclose(g[:, 0], f[:, 0])                 # roll turns the opening about n only
    assert np.allclose(f[:, 1], math.cos(roll) * g[:, 1] + math.sin(roll) * g[:, 2])
    assert abs(g[2, 1]) < 1e-15                          # unrolled, u stays horizontal


def test_turned_walls_in_order_and_apart():
    base = {"start": [0, 0, 1], "goals": [[5, 0, 1]]}
    with pytest.raises(ValueError, match=r"entrances\[1\]\.center"):
        Scenario.from_dict({**base, "entrances": [rect(0.5, 0.5, (2, 0, 1), yaw=0.5),
                                                  rect(0.5, 0.5, (2.03, 0, 1), yaw=0.5)]})
    with pytest.raises(ValueError, match=r"goals\[0\]"):
        # the goal lies on the turned wall's slab, although not at its centre's x
        Scenario.from_dict({"start": [0, 0, 1], "goals": [[1.0, 1.0, 1.0]],
                            "entrances": [rect(0.5, 0.5, (2, 0, 1), yaw=math.pi / 4)]})
    with pytest.raises(ValueError, match=r"start\.position"):
        Scenario.from_dict({"start": [0, 3, 1], "goals": [[5, 0, 1]],
                            "entrances": [rect(0.5, 0.5, (2, 0, 1), yaw=math.pi / 4)]})
    # two turned walls far apart at their centres still cross inside the flight box
    crossing = {"start": [0, 0, 1], "goals": [[3.5, 0, 1], [7, 0, 1]],
                "entrances": [rect(0.5, 0.5, (2, 0, 1), yaw=0.6),
                              rect(0.5, 0.5, (5, 0, 1), yaw=-0.6)]}
    Scenario.from_dict(crossing)                          # locally in order
    with pytest.raises(ValueError, match=r"entrances\[1\]\.orientation"):
        gym.make("MorphEntrance-v0", scenario=crossing)
    parallel = dict(crossing, entrances=[rect(0.5, 0.5, (2, 0, 1), yaw=0.6),
                                         rect(0.5, 0.5, (5, 0, 1), yaw=0.6)])
    gym.make("MorphEntrance-v0", scenario=parallel).reset(seed=0)


# --- the standard task keeps its episodes -------------------------------------------------------

def test_standard_tiers_keep_their_scenarios():
    """The scenarios of seeds 0-19 of the standard, sequence and tight tiers, hashed before polygon
    and tilted openings were added (the sampler is arithmetic only, so the hash is portable)."""
    h = hashlib.sha256()
    for env_id in ("MorphEntrance-v0", "MorphEntranceSequence-v0", "MorphEntranceTight-v0"):
        env = gym.make(env_id)
        for seed in range(20):
            env.reset(seed=seed)
            h.update(env.unwrapped.scenario.to_json().encode())
    assert h.hexdigest() == "bca47c4970e537c230d3d4de50bf51f1b3078ca0d4e92b4a40223846bb7edb0f"


# --- packing and sampling -----------------------------------------------------------------------

def test_packed_polygon_round_trips(cfg):
    sc = Scenario.from_dict({"start": [0, 0, 1], "goals": [[4, 0, 1]],
                             "entrances": [polygon(L_OPENING, (2, 0.1, 1.2), yaw=0.2, roll=0.3)]})
    ents = np.zeros((2, N_ECOLS))
    assert pack_entrances(sc, cfg.vehicle, ents, cfg.limits) == 1
    assert ents[0, E_GENERAL] == 1.0 and ents[0, E_RATIO] > 1.0 and ents[0, E_PASSABLE] == 1.0
    back = scenario_from_arrays(np.r_[sc.start.position, 0, 0, 0, [X_ANGLE] * 4], ents, 1,
                                np.array(sc.goals), 1)
    assert back.entrances == sc.entrances
    with pytest.raises(ValueError, match="limits"):
        pack_entrances(sc, cfg.vehicle, ents)


def level_ratio(e, cfg):
    """The clearance ratio flying level (the search with roll and pitch bounds of 0)."""
    from morph_gym.passability import search_opening, N_WITNESS
    poly = e.polygon()
    out = np.zeros(N_WITNESS)
    return search_opening(poly[:, 0].copy(), poly[:, 1].copy(), len(poly), e.thickness, e.frame,
                          vehicle_param_vector(cfg.vehicle), 0.0, 0.0, *cfg.limits.arm_range,
                          out)


@pytest.fixture(scope="module")
def irregular_cfg():
    return load_config("irregular")


def test_irregular_sampler_draws_what_it_promises(irregular_cfg):
    cfg = irregular_cfg
    lo, hi = cfg.sim.flight_box_low, cfg.sim.flight_box_high
    reach = cfg.vehicle.reach
    kinds, ratios, level, counts, tilted = set(), [], [], set(), 0
    n = 60
    for seed in range(n):
        sc = sample_scenario(np.random.default_rng(seed), cfg.randomization, cfg.vehicle,
                             cfg.openings, cfg.limits)
        counts.add(len(sc.entrances))
        normals = [tuple(np.round(e.normal, 12)) for e in sc.entrances]
        assert len(set(normals)) == 1                      # a scenario's walls are parallel
        tilted += normals[0] != (1.0, 0.0, 0.0)
        e0 = sc.entrances[0]
        assert e0.depth(sc.start.position) < -0.5 * e0.thickness - reach
        for k, e in enumerate(sc.entrances):
            assert e.type == "polygon"
            kinds.add(len(e.vertices))
            assert e.depth(sc.goals[k]) > 0.5 * e.thickness + reach
            ratios.append(e.clearance_ratio(cfg.vehicle, cfg.limits))
            level.append(level_ratio(e, cfg))
        for g in sc.goals:
            assert all(lo[c] < g[c] < hi[c] for c in range(3))
    ratios = np.array(ratios)
    passable = ratios > 1.0
    assert counts == {1, 2, 3} and 0.45 * n < tilted < 0.95 * n
    assert {4, 6, 8, 12} <= kinds                      # slots, L, T/U, cross; polygons besides
    assert 0.08 < 1.0 - passable.mean() < 0.35         # about 20 % impassable
    lo_r, hi_r = cfg.openings.clearance_ratio
    level = np.array(level)
    assert ratios[passable].min() >= lo_r - 1e-6
    assert level[passable].min() >= lo_r - 1e-6 and level[passable].max() <= hi_r + 1e-6
    assert ratios[~passable].min() >= cfg.openings.impassable_ratio[0] - 1e-6
    assert ratios[~passable].max() <= cfg.openings.impassable_ratio[1] + 1e-6


def test_irregular_curriculum(irregular_cfg):
    easy = irregular_cfg.replace(randomization={"difficulty": 0.0})
    for seed in range(15):
        sc = sample_scenario(np.random.default_rng(seed), easy.randomization, easy.vehicle,
                             easy.openings, easy.limits)
        for e in sc.entrances:
            assert e.orientation[:2] == (0.0, 0.0)
            assert e.clearance_ratio(easy.vehicle, easy.limits) >= easy.openings.easy_ratio - 1e-6


# --- collisions on constructed walls ------------------------------------------------------------

def test_l_opening_x_reaches_into_the_notch_h_passes(cfg):
    """Centred in the L's 32 cm column above its foot, the X configuration's arms (0.674 m) reach
    into the solid on both sides of the column, the notch included; H (0.25 m) passes. Low in
    the foot, which extends to +y only, the left arms (+y) may stay spread, the right ones not."""
    ents = walls(cfg, polygon(L_OPENING))
    assert fly_through(cfg, ents, z=1.2, arms=X_ANGLE) < -0.04       # the slab is 10 cm thick
    h = fly_through(cfg, ents, z=1.2, arms=H_ANGLE)
    assert h == pytest.approx(0.16 - 0.125, abs=1e-9)
    assert fly_through(cfg, ents, z=0.8, arms=[0.2, 0.2, H_ANGLE, H_ANGLE]) > 0
    assert fly_through(cfg, ents, z=0.8, arms=[H_ANGLE, H_ANGLE, 0.2, 0.2]) < 0
    assert fly_through(cfg, ents, z=0.8, arms=X_ANGLE) < 0


# a square opening with a thin V-notch of solid from its top edge down to 3 cm below the centre
V_NOTCH = [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [0.33, 0.5], [0.3, -0.03], [0.27, 0.5],
           [-0.5, 0.5]]


def test_segment_with_both_ends_in_the_opening_can_cut_the_notch(cfg):
    """The front left arm spread sideways (servo angle 0) lies in the slab, both its ends in the
    opening, and crosses the notch: contact, though no point the convexity argument would check
    (the segment's ends) is in the solid. 5 cm lower it passes under the notch's tip, 2 cm away."""
    ents = walls(cfg, polygon(V_NOTCH))
    p = vehicle_param_vector(cfg.vehicle)
    arms = [0.0, H_ANGLE, H_ANGLE, 0.0]
    # the front arms lie at x = centre + l: in the slab's mid-plane for a centre at -l
    x = -cfg.vehicle.half_length
    assert vehicle_clearance([x, 0.0, 1.0], 0.0, 0.0, arms, p, ents) < 0
    assert vehicle_clearance([x, 0.0, 0.95], 0.0, 0.0, arms, p, ents) == \
        pytest.approx(0.02, abs=1e-9)


def test_rim_tongue_inside_the_body_box_is_a_collision(cfg):
    """A 2 cm tongue of solid reaches into the body box through its top face, between its edges:
    no edge or arm touches the solid, the box does. 10 cm lower the box clears the tongue's tip by
    2.5 cm, which only the rim's corners against the box's faces measure."""
    ents = walls(cfg, polygon(TONGUE))
    p = vehicle_param_vector(cfg.vehicle)
    assert vehicle_clearance([0.0, 0.0, 1.05], 0.0, 0.0, [H_ANGLE] * 4, p, ents) < -0.005
    c = vehicle_clearance([0.0, 0.0, 0.9], 0.0, 0.0, [H_ANGLE] * 4, p, ents)
    assert c == pytest.approx(0.1 - 0.075, abs=1e-9)


def test_yawed_wall_h_along_x_collides_where_upright_passes(cfg):
    """H (0.25 m) along x through a 0.32 m slot: upright it passes; yawed by 0.6 rad the slot's
    width seen along x shrinks to 0.26 m and the slab's depth shifts the body by 6.8 cm."""
    assert fly_through(cfg, walls(cfg, rect(0.32, 0.5)), arms=H_ANGLE) > 0.03
    assert fly_through(cfg, walls(cfg, rect(0.32, 0.5, yaw=0.6)), arms=H_ANGLE) < 0
    assert fly_through(cfg, walls(cfg, rect(0.6, 0.5, yaw=0.6)), arms=H_ANGLE) > 0


def test_pitched_wall_h_along_x_collides_where_upright_passes(cfg):
    assert fly_through(cfg, walls(cfg, rect(0.6, 0.2)), arms=H_ANGLE) > 0.02
    assert fly_through(cfg, walls(cfg, rect(0.6, 0.2, pitch=0.5)), arms=H_ANGLE) < 0
    assert fly_through(cfg, walls(cfg, rect(0.6, 0.32, pitch=0.5)), arms=H_ANGLE) > 0


def test_rolled_slot_needs_a_rolled_vehicle(cfg):
    """A 0.16 m slot rolled by 0.2 rad: the level H's body corners stick out of it, the vehicle
    rolled by 0.2 rad passes."""
    ents = walls(cfg, rect(0.9, 0.17, roll=0.2))
    assert fly_through(cfg, ents, arms=H_ANGLE) < 0
    assert fly_through(cfg, ents, arms=H_ANGLE, phi=0.2) > 0
    # the same slot upright: level passes, rolled does not
    up = walls(cfg, rect(0.9, 0.17))
    assert fly_through(cfg, up, arms=H_ANGLE) > 0 > fly_through(cfg, up, arms=H_ANGLE, phi=0.2)
