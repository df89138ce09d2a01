"""The inputs a student computes itself from a wall observation (morph_gym_baselines.features):
the plan features on constructed walls (a wide square opening ahead, an impassable one), their
checks, the wall-frame features of a turned wall, the one-step compiled path equal to the batch
features, and a policy with them surviving a save and load."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import morph_gym_baselines.imitation as il
from morph_gym.layout import OBS, OBS_DIM, OBS_WALL, OBS_WALL_DIM
from morph_gym.nmpc.config import load_nmpc_config
from morph_gym_baselines.features import (PLAN, WALL_FEATURES, PlanFeatures, expand_wall_row,
                                          wall_features)

OBSERVE = {"openings": {"observe": True}}
CENTRE = (2.2, 0.0, 1.3)
START = (0.0, 0.3, 1.2)


def wall_obs(half: float, thickness: float = 0.1) -> tuple[np.ndarray, gym.Env]:
    """The first observation before an upright square opening of half-size ``half``."""
    sq = [[-half, -half], [half, -half], [half, half], [-half, half]]
    sc = {"start": list(START), "goals": [[4.0, 0.0, 1.3]],
          "entrances": [{"type": "polygon", "center": list(CENTRE), "thickness": thickness,
                         "vertices": sq}]}
    env = gym.make("MorphEntrance-v0", scenario=sc, overrides=OBSERVE)
    obs, _ = env.reset(seed=0)
    return obs, env


def band(env: gym.Env, thickness: float) -> float:
    ex = load_nmpc_config().exact
    return 0.5 * thickness + float(ex["slab_margin"]) + env.unwrapped.cfg.vehicle.reach


def test_plan_of_a_wide_opening_ahead():
    obs, env = wall_obs(0.45)
    f = PlanFeatures(env.unwrapped.cfg)(obs[None])[0]
    assert f[PLAN["passable"]][0] == 1.0
    d = f[PLAN["crossing_direction"]]
    np.testing.assert_allclose(d, [1.0, 0.0, 0.0], atol=1e-9)   # level along x: room to spare
    cross = f[PLAN["crossing_point"]]
    rel = cross - (np.array(CENTRE) - np.array(START))         # crossing point - wall centre
    assert abs(rel[0]) < 1e-6 and np.all(np.abs(rel[1:]) < 0.45)
    # 0.3 m off the crossing line and in front of the band: the aim is the approach point on the
    # line, before the band
    aim = f[PLAN["aim"]]
    ex = load_nmpc_config().exact
    np.testing.assert_allclose(aim, cross - (band(env, 0.1) + float(ex["approach_gap"])) * d,
                               atol=1e-5)
    np.testing.assert_allclose(f[PLAN["arm_reference"]], np.pi / 4)  # far from the wall: X
    # where the vehicle (at the origin) is relative to the crossing line
    np.testing.assert_allclose(f[PLAN["line_offset"]], [0.0, -cross[1], -cross[2]], atol=1e-6)
    np.testing.assert_allclose(f[PLAN["line_position"]], -cross[0], atol=1e-6)
    assert 0.0 < f[PLAN["room"]][0] < 0.45


def test_plan_of_an_impassable_opening_is_a_hold_point():
    obs, env = wall_obs(0.08)                  # narrower than the H cross-section
    f = PlanFeatures(env.unwrapped.cfg)(obs[None])[0]
    assert f[PLAN["passable"]][0] == 0.0
    for name in ("crossing_point", "crossing_direction", "line_offset", "line_position", "room"):
        assert np.all(f[PLAN[name]] == 0.0), name
    ex = load_nmpc_config().exact
    wall = np.array(CENTRE) - np.array(START)
    hold = wall - (band(env, 0.1) + float(ex["hold_gap"])) * np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(f[PLAN["aim"]], hold, atol=1e-6)


@pytest.mark.parametrize("radius", [0.45, 0.1])
def test_plan_of_a_standard_observation(radius):
    sc = {"start": list(START), "goals": [[4.0, 0.0, 1.3]],
          "entrances": [{"type": "cylinder", "center": list(CENTRE), "radius": radius,
                         "thickness": 0.1}]}
    env = gym.make("MorphEntrance-v0", scenario=sc)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (OBS_DIM,)
    f = PlanFeatures(env.unwrapped.cfg)(obs[None])[0]
    wall = np.array(CENTRE) - np.array(START)
    if radius > 0.3:                          # wider than the X configuration
        assert f[PLAN["passable"]][0] == 1.0
        np.testing.assert_allclose(f[PLAN["crossing_point"]], wall, atol=1e-6)
        np.testing.assert_allclose(f[PLAN["crossing_direction"]], [1.0, 0.0, 0.0])
        np.testing.assert_allclose(f[PLAN["line_offset"]], [0.0, -wall[1], -wall[2]], atol=1e-6)
    else:                                     # narrower than the H configuration
        assert f[PLAN["passable"]][0] == 0.0
        ex, v = load_nmpc_config().exact, env.unwrapped.cfg.vehicle
        stand = 0.05 + float(ex["slab_margin"]) + v.front_extent + float(ex["hold_gap"])
        np.testing.assert_allclose(f[PLAN["aim"]], wall - [stand, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(f[PLAN["arm_reference"]], np.pi / 4)  # 2.2 m away: no fold yet


def test_plan_features_refuse_bad_input():
    obs, env = wall_obs(0.45)
    pf = PlanFeatures(env.unwrapped.cfg)
    with pytest.raises(ValueError, match="67"):
        pf(obs[None, :OBS_DIM + 3])
    bad = obs.copy()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        pf(bad[None])
    with pytest.raises(ValueError, match="sim"):
        PlanFeatures({"sim": {}})


def test_policy_with_plan_features_survives_save_and_load(tmp_path):
    obs, env = wall_obs(0.45)
    rng = np.random.default_rng(0)
    o = obs[None] + rng.normal(0.0, 0.01, (64, OBS_WALL_DIM)).astype(np.float32)
    a = rng.uniform(-1, 1, (64, 7)).astype(np.float32)
    network = {"hidden": [8], "activation": "tanh", "wall_features": True, "plan_features": True}
    torch.manual_seed(0)
    pol = il._new_policy(o, a, network, il.DEFAULTS["training"], env.unwrapped.cfg)
    assert pol.obs_norm.mean.size == OBS_WALL_DIM + WALL_FEATURES + PLAN.dim
    cfg = il.resolve_config({"network": network})
    path = il._save("dagger", pol, cfg, 0, tmp_path, {})
    back = il.load("dagger", path, env)
    np.testing.assert_allclose(back.predict(obs)[0], pol.predict(obs)[0], atol=1e-5)
    np.testing.assert_allclose(back.predict(o)[0], pol.predict(o)[0], atol=1e-5)
    with pytest.raises(ValueError, match="shape"):
        back.predict(obs[:OBS_DIM])


def test_wall_features_are_the_offsets_in_a_turned_walls_frame():
    obs, _ = wall_obs(0.45)
    o = obs.copy()
    yaw = 0.4
    n = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    u = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    o[OBS_WALL["wall_normal"]], o[OBS_WALL["wall_axis"]] = n, u
    o[OBS["velocity"]] = [1.0, 0.5, -0.2]
    f = wall_features(o[None])[0]
    np.testing.assert_array_equal(f[:OBS_WALL_DIM], o)
    frame = np.stack([n, u, [0.0, 0.0, 1.0]])               # rows n, u, v = n x u
    expect = np.concatenate([frame @ -o[OBS["entrance_offset"]], frame @ o[OBS["goal_offset"]],
                             frame @ o[OBS["velocity"]]])
    np.testing.assert_allclose(f[OBS_WALL_DIM:], expect, atol=1e-6)


def test_one_step_features_equal_the_batch_features():
    """expand_wall_row (one compiled call per step) = wall_features + PlanFeatures, bit for bit:
    before and inside turned walls of irregular openings and with no opening left."""
    env = gym.make("MorphEntranceIrregular-v0")
    rows = []
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        for _ in range(40):
            rows.append(obs)
            obs, _, term, trunc, _ = env.step(rng.uniform(-0.3, 0.3, 7).astype(np.float32))
            if term or trunc:
                break
    passed, _ = wall_obs(0.45)
    passed[OBS["entrance_type"]] = 0.0                       # no opening left
    passed[OBS_WALL["opening_polygon"]] = 0.0
    rows.append(passed)
    pf = PlanFeatures(env.unwrapped.cfg)
    out = np.empty(OBS_WALL_DIM + WALL_FEATURES + PLAN.dim, np.float32)
    passable = []
    for o in rows:
        assert expand_wall_row(o, pf, out)
        batch = np.concatenate([wall_features(o[None]), pf(o[None])], axis=1)[0]
        np.testing.assert_array_equal(out, batch)
        passable.append(out[OBS_WALL_DIM + WALL_FEATURES + PLAN.start("passable")])
    assert 0.0 < np.mean(passable[:-1]) and passable[-1] == 0.0   # openings met, none left
    bad = rows[0].copy()
    bad[3] = np.inf
    assert not expand_wall_row(bad, pf, out)
    with pytest.raises(ValueError, match="expand_wall_row"):
        expand_wall_row(rows[0][:OBS_DIM], pf, out)


def test_a_students_single_step_is_its_compiled_pass_on_the_batch_features():
    obs, env = wall_obs(0.45)
    rng = np.random.default_rng(1)
    o = obs[None] + rng.normal(0.0, 0.01, (64, OBS_WALL_DIM)).astype(np.float32)
    a = rng.uniform(-1, 1, (64, 7)).astype(np.float32)
    network = {"hidden": [16, 16], "activation": "tanh", "wall_features": True,
               "plan_features": True}
    torch.manual_seed(0)
    pol = il._new_policy(o, a, network, il.DEFAULTS["training"], env.unwrapped.cfg)
    fast = pol._compiled_forward()
    if not fast:
        pytest.skip("no C compiler")
    for x in o[:8]:
        np.testing.assert_array_equal(pol.predict(x)[0], fast(pol.expand(x[None])[0]))
    np.testing.assert_allclose(pol.predict(o[:8])[0], [pol.predict(x)[0] for x in o[:8]],
                               atol=1e-5)                 # the numpy pass of a batch
    bad = obs.copy()
    bad[0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        pol.predict(bad)
