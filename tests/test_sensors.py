"""Onboard sensors: constructed scenes with known depths, an independent checker built on the
collision module's signed distance (it imports nothing of morph_gym.sensors), the observation
modes' contract, determinism and bad input."""

import math

import gymnasium as gym
import numpy as np
import pytest
from numba import njit

import morph_gym
from morph_gym.collision import _poly_point, point_clearance
from morph_gym.entrances import E_FRAME, E_GENERAL, E_TYPE, E_X, E_Y, E_Z, POLYGON
from morph_gym.layout import OBS_STATE, OBS_STATE_INDEX, S_ATT, S_POS

DEPTH = {"observation": {"mode": "depth"}}
MOUNT_X = 0.13              # the default camera mount (body frame), configs/env/default.yaml


def _depth_env(scenario, overrides=None, tier="MorphEntrance-v0"):
    ov = {"observation": {"mode": "depth"}, **(overrides or {})}
    return gym.make(tier, scenario=scenario, overrides=ov).unwrapped


def _rays(width=64, height=48, hfov_deg=87.0):
    """The documented pixel rays, written out here: (1, -(j + 0.5 - W/2)/f, -(i + 0.5 - H/2)/f)."""
    f = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
    j = np.arange(width)
    i = np.arange(height)
    ry = -(j + 0.5 - width / 2) / f
    rz = -(i + 0.5 - height / 2) / f
    return np.broadcast_to(ry, (height, width)), np.broadcast_to(rz[:, None], (height, width))


def _scenario(entrances, start=(0.0, 0.0, 1.0), goal=(7.0, 0.0, 1.0)):
    return {"start": list(start), "goals": [list(goal)], "entrances": entrances}


def _far_rect(x, t=0.1, **extra):
    """An upright wall at x whose opening lies far outside the view."""
    return {"type": "rectangle", "center": [x + t / 2, 3.5, 1.0], "width": 0.3, "height": 0.3,
            "thickness": t, **extra}


# -- constructed scenes ------------------------------------------------------------------------

def test_level_camera_before_a_wall_sees_the_wall_and_the_ground():
    env = _depth_env(_scenario([_far_rect(2.0)]))
    obs, _ = env.reset(seed=0)
    depth = obs["depth"][0]
    assert depth.shape == (48, 64) and depth.dtype == np.float32
    _, rz = _rays()
    wall = 2.0 - MOUNT_X
    ground = np.where(rz < 0, 1.0 / np.maximum(-rz, 1e-12), np.inf)
    want = np.minimum(wall, ground)
    np.testing.assert_allclose(depth, want, atol=1e-5)
    assert (depth[:10] == np.float32(wall)).all()        # the upper rows: the wall only


def test_the_pixels_through_a_hole_see_the_next_wall_or_nothing():
    hole = {"type": "cylinder", "center": [2.05, 0.0, 1.0], "radius": 0.4, "thickness": 0.1}
    depth = _depth_env(_scenario([hole, _far_rect(4.0)])).reset(seed=0)[0]["depth"][0]
    centre = depth[23:25, 31:33]
    np.testing.assert_allclose(centre, 4.0 - MOUNT_X, atol=1e-5)
    assert depth[0, 0] == pytest.approx(2.0 - MOUNT_X, abs=1e-5)     # a corner: the first wall
    # one wall only: the centre rays pass the hole and return nothing (up: nothing at all;
    # down: the ground beyond max_range)
    depth = _depth_env(_scenario([hole])).reset(seed=0)[0]["depth"][0]
    assert (depth[23:25, 31:33] == 0.0).all()
    # a hole to the vehicle's left (+y) shows in the image's left half (image right is -y)
    left = dict(hole, center=[2.05, 0.6, 1.0], radius=0.3)
    depth = _depth_env(_scenario([left, _far_rect(4.0)])).reset(seed=0)[0]["depth"][0]
    far = np.argwhere(np.isclose(depth, 4.0 - MOUNT_X, atol=1e-4))
    assert len(far) > 0 and far[:, 1].max() < 32


def test_the_inner_face_of_an_opening_is_seen_through_it():
    """A ray entering the hole near its rim leaves the prism before the back face: it hits the
    inner face, at a depth between the two faces."""
    hole = {"type": "rectangle", "center": [2.25, 0.0, 1.0], "width": 0.6, "height": 0.6,
            "thickness": 0.5}
    depth = _depth_env(_scenario([hole], goal=(4.0, 0.0, 1.0))).reset(seed=0)[0]["depth"][0]
    ry, rz = _rays()
    front, back = 2.0 - MOUNT_X, 2.5 - MOUNT_X
    inner = (depth > front + 1e-4) & (depth < back - 1e-4)
    assert inner.any()
    # where the side face |y| = 0.3 is hit: depth * |ry| = 0.3 exactly
    side = inner & (np.abs(ry) * depth > np.abs(rz) * depth)
    np.testing.assert_allclose(np.abs(ry[side]) * depth[side], 0.3, atol=1e-5)


def test_a_turned_walls_depth_follows_its_plane():
    yaw, t = 0.4, 0.1
    wall = _far_rect(2.5, t, orientation={"yaw": yaw})
    wall["center"] = [2.5, 3.5, 1.0]
    env = _depth_env(_scenario([wall], goal=(5.0, 0.0, 1.0)))
    depth = env.reset(seed=0)[0]["depth"][0]
    ry, rz = _rays()
    n = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    o = np.array([MOUNT_X, 0.0, 1.0])
    c = np.array(wall["center"])
    s_face = (-t / 2 - n @ (o - c)) / (n[0] + n[1] * ry)
    ground = np.where(rz < 0, 1.0 / np.maximum(-rz, 1e-12), np.inf)
    want = np.where(s_face > 0, np.minimum(s_face, ground), ground)
    want = np.where(want <= 10.0, want, 0.0)
    np.testing.assert_allclose(depth, want, atol=1e-5)
    # yaw turns the normal towards +y: the face is nearer on the vehicle's left, the image's left
    assert np.all(np.diff(depth[5]) > 0)


def test_the_ground_seen_from_a_rolled_and_pitched_camera():
    env = _depth_env(_scenario([_far_rect(14.0)], goal=(15.0, 0.0, 1.0)))
    env.reset(seed=0)
    phi, theta = 0.15, 0.2
    env.sim.S[0, S_ATT:S_ATT + 2] = phi, theta
    env.sensor.capture(env.sim, np.array([0]), np.ones(1, bool), np.ones(1, bool))
    depth = env.sensor.out[0, 0]
    # R = Ry(theta) Rx(phi): the body's forward, left and up axes in the world
    cp, sp, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    fwd, left, up = np.array([ct, 0, -st]), np.array([st * sp, cp, ct * sp]), \
        np.array([st * cp, -sp, ct * cp])
    o = env.sim.S[0, S_POS:S_POS + 3] + MOUNT_X * fwd
    ry, rz = _rays()
    dz = fwd[2] + ry * left[2] + rz * up[2]
    s = np.where(dz < 0, -o[2] / np.where(dz < 0, dz, -1.0), np.inf)
    want = np.where((s >= 0.2) & (s <= 10.0), s, 0.0)
    np.testing.assert_allclose(depth, want, atol=1e-5)
    assert (depth > 0).sum() > 500


def test_tof_zones_report_the_nearest_range():
    env = gym.make("MorphEntrance-v0", scenario=_scenario([_far_rect(2.0)]),
                   overrides={"observation": {"mode": "tof"}}).unwrapped
    tof = env.reset(seed=0)[0]["tof"][0]
    assert tof.shape == (8, 8)
    # 45 degrees, 8 zones of 4 x 4 rays: the nearest ray of a zone is its most central one
    f = 16 / math.tan(math.radians(22.5))
    c = np.arange(32) + 0.5 - 16
    near = np.min(np.abs(c.reshape(8, 4)), axis=1) / f
    wall = 2.0 - MOUNT_X
    want = wall * np.sqrt(1 + near[None, :] ** 2 + near[:, None] ** 2)
    np.testing.assert_allclose(tof, want, atol=1e-5)


# -- the independent checker -------------------------------------------------------------------

@njit(cache=True)
def _solid_distance(x, y, z, ents, n_ent):
    """Signed distance from a point to the nearest solid (the walls by the collision module's
    point distances; the ground z <= 0)."""
    best = z
    row = np.empty(ents.shape[1])
    for k in range(n_ent):
        e = ents[k]
        if e[E_GENERAL] == 0.0:
            d = point_clearance(x, y, z, e)
        else:
            loc = np.zeros(3)
            for r in range(3):
                loc[r] = (e[E_FRAME + 3 * r] * (x - e[E_X]) + e[E_FRAME + 3 * r + 1] * (y - e[E_Y])
                          + e[E_FRAME + 3 * r + 2] * (z - e[E_Z]))
            row[:] = e
            row[E_X] = row[E_Y] = row[E_Z] = 0.0
            d = (_poly_point(loc[0], loc[1], loc[2], row) if e[E_TYPE] == POLYGON
                 else point_clearance(loc[0], loc[1], loc[2], row))
        best = min(best, d)
    return best


@njit(cache=True)
def _check_rays(o, dirs, depth, ents, n_ent, hi, step, out):
    """Per ray: ``out[p, 0]`` the distance to the solid at the returned point (0 for an empty
    ray), ``out[p, 1]`` the least distance sampled every ``step`` before it (up to 1 mm short),
    ``out[p, 2]`` the first sampled depth inside a solid (``inf`` if none within ``hi``)."""
    for p in range(depth.shape[0]):
        d = dirs[p]
        at = 0.0
        if depth[p] > 0.0:
            q = o + depth[p] * d
            at = abs(_solid_distance(q[0], q[1], q[2], ents, n_ent))
        free = np.inf
        first = np.inf
        s = 0.0
        while s <= hi:
            q = o + s * d
            sd = _solid_distance(q[0], q[1], q[2], ents, n_ent)
            if depth[p] > 0.0 and s < depth[p] - 1e-3:
                free = min(free, sd)
            if sd < 0.0:
                first = s
                break
            s += step
        out[p, 0] = at
        out[p, 1] = free
        out[p, 2] = first


@pytest.mark.parametrize("tier", list(morph_gym.TIERS.values()))
def test_every_returning_pixel_lies_on_a_solid_surface_with_a_free_ray_before(tier):
    """Random episodes of every tier, the vehicle moved and tilted at random: every returned
    point lies within 1 mm of a solid's surface and no solid is sampled (every 2 mm) on the ray
    before it; an empty pixel's ray meets its first solid below min_range or beyond max_range."""
    clean = {**DEPTH, "sensors": {"depth": {"noise": {"enabled": False}}}}   # the noisy tier's too
    env = gym.make(tier, overrides=clean).unwrapped
    lo, hi = env.cfg.sensors.depth.min_range, env.cfg.sensors.depth.max_range
    rng = np.random.default_rng(7)
    ry, rz = _rays()
    worst_at, worst_free, returns, empty_hits = 0.0, np.inf, 0, 0
    for ep in range(6):
        env.reset(seed=100 + ep)
        sim = env.sim
        sim.S[0, S_POS] += rng.uniform(0.0, 2.5)
        sim.S[0, S_POS + 1] += rng.uniform(-0.3, 0.3)
        sim.S[0, S_ATT:S_ATT + 2] = rng.uniform(-0.3, 0.3, 2)
        env.sensor.capture(sim, np.array([0]), np.ones(1, bool), np.ones(1, bool))
        depth = env.sensor.out[0, 0].astype(float).ravel()
        phi, theta = sim.S[0, S_ATT], sim.S[0, S_ATT + 1]
        cp, sp, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        fwd, left, up = np.array([ct, 0, -st]), np.array([st * sp, cp, ct * sp]), \
            np.array([st * cp, -sp, ct * cp])
        o = sim.S[0, S_POS:S_POS + 3] + MOUNT_X * fwd
        dirs = fwd + ry.reshape(-1, 1) * left + rz.reshape(-1, 1) * up
        out = np.empty((depth.size, 3))
        _check_rays(o, np.ascontiguousarray(dirs), depth, sim.ents[0], int(sim.n_ent[0]), hi,
                    2e-3, out)
        returning = depth > 0
        returns += returning.sum()
        if returning.any():
            worst_at = max(worst_at, out[returning, 0].max())
            worst_free = min(worst_free, out[returning, 1].min())
        first = out[~returning, 2]
        empty_hits += int(((first > lo + 1e-3) & (first < hi - 1e-3)).sum())
    assert returns > 1000
    assert worst_at <= 1e-3, f"a returned point lies {worst_at * 1e3:.3f} mm off every surface"
    assert worst_free >= -1e-3, f"a ray passes {-worst_free * 1e3:.3f} mm inside a solid first"
    assert empty_hits == 0, f"{empty_hits} empty pixels have a solid within range"


# -- the observation modes ---------------------------------------------------------------------

@pytest.mark.parametrize("mode", ["depth", "tof"])
def test_sensor_modes_pass_the_env_checkers_on_every_tier(mode):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    for tier in morph_gym.TIERS.values():
        env = gym.make(tier, overrides={"observation": {"mode": mode}})
        space = env.observation_space
        assert set(space.spaces) == {mode, "state"}
        assert space["state"].shape == (OBS_STATE.dim,) == (19,)
        check_env(env.unwrapped, skip_render_check=True)
        with pytest.warns(UserWarning):       # SB3 notes the float frame is not an image
            sb3_check_env(env.unwrapped)


def test_an_sb3_multi_input_policy_trains_on_depth():
    from stable_baselines3 import PPO

    env = gym.make("MorphEntranceDepth-v0")
    model = PPO("MultiInputPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0)
    model.learn(64)
    obs, _ = env.reset(seed=0)
    assert model.predict(obs, deterministic=True)[0].shape == (7,)


def test_depth_mode_flies_the_same_episode_and_keeps_the_privileged_vector_apart():
    ref = gym.make("MorphEntranceTight-v0")
    dep = gym.make("MorphEntranceTight-v0",
                   overrides={"observation": {"mode": "depth", "privileged": True}})
    assert "privileged" in dep.observation_space.spaces
    a, _ = ref.reset(seed=3)
    b, _ = dep.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(40):
        np.testing.assert_array_equal(b["privileged"], a)
        np.testing.assert_array_equal(b["state"], a[OBS_STATE_INDEX])
        act = rng.uniform(-1, 1, 7).astype(np.float32)
        a, ra, ta, tra, _ = ref.step(act)
        b, rb, tb, trb, _ = dep.step(act)
        assert (ra, ta, tra) == (rb, tb, trb)
        if ta or tra:
            break
    # without the opt-in no key holds the opening
    plain = gym.make("MorphEntranceIrregular-v0", overrides=DEPTH)
    assert set(plain.observation_space.spaces) == {"depth", "state"}


def test_the_default_mode_is_the_privileged_vector_bit_for_bit():
    a = gym.make("MorphEntranceNoisy-v0")
    b = gym.make("MorphEntranceNoisy-v0", overrides={"observation": {"mode": "privileged"}})
    assert a.observation_space == b.observation_space
    assert isinstance(a.observation_space, gym.spaces.Box)
    oa, _ = a.reset(seed=11)
    ob, _ = b.reset(seed=11)
    for _ in range(30):
        np.testing.assert_array_equal(oa, ob)
        oa, *_ = a.step(np.full(7, 0.1, np.float32))
        ob, *_ = b.step(np.full(7, 0.1, np.float32))


def test_vector_env_frames_equal_the_single_envs_with_rate_latency_and_noise():
    ov = {"observation": {"mode": "depth"},
          "sensors": {"depth": {"latency_steps": 2, "rate_hz": 15.0, "noise": {"enabled": True}}}}
    n = 66                                      # above the parallel threshold
    vec = gym.make_vec("MorphEntranceNoisy-v0", num_envs=n, vectorization_mode="vector_entry_point",
                       overrides=ov)
    obs, _ = vec.reset(seed=5)
    acts = np.random.default_rng(1).uniform(-1, 1, (30, n, 7)).astype(np.float32)
    frames = [obs["depth"]]
    for a in acts:
        frames.append(vec.step(a)[0]["depth"])
    for i in (0, 41, n - 1):
        env = gym.make("MorphEntranceNoisy-v0", overrides=ov)
        o, _ = env.reset(seed=5 + i)
        np.testing.assert_array_equal(o["depth"], frames[0][i])
        for k, a in enumerate(acts):
            o, _, term, trunc, _ = env.step(a[i])
            np.testing.assert_array_equal(o["depth"], frames[k + 1][i])
            if term or trunc:
                break


def test_rate_holds_frames_and_latency_delays_them():
    sc = _scenario([_far_rect(3.0)])
    fwd = np.zeros(7, np.float32)
    fwd[2] = 0.5                                            # pitch forward: the wall approaches
    live = _depth_env(sc)
    slow = _depth_env(sc, {"sensors": {"depth": {"rate_hz": 10.0}}})       # every second step
    late = _depth_env(sc, {"sensors": {"depth": {"latency_steps": 3}}})
    seen = {k: [e.reset(seed=0)[0]["depth"].copy()] for k, e in
            (("live", live), ("slow", slow), ("late", late))}
    for _ in range(12):
        for k, e in (("live", live), ("slow", slow), ("late", late)):
            seen[k].append(e.step(fwd)[0]["depth"].copy())
    for k in range(13):
        np.testing.assert_array_equal(seen["slow"][k], seen["live"][k - k % 2])
        np.testing.assert_array_equal(seen["late"][k], seen["live"][max(k - 3, 0)])
    assert not np.array_equal(seen["live"][12], seen["live"][0])


def test_sensor_noise_is_seeded_and_shaped_like_a_stereo_camera():
    ov = {"sensors": {"depth": {"noise": {"enabled": True}}}}
    sc = _scenario([_far_rect(2.0)])
    a, b = _depth_env(sc, ov), _depth_env(sc, ov)
    clean = _depth_env(sc).reset(seed=0)[0]["depth"]
    da, db = a.reset(seed=4)[0]["depth"], b.reset(seed=4)[0]["depth"]
    np.testing.assert_array_equal(da, db)
    assert not np.array_equal(a.reset(seed=5)[0]["depth"], da)
    valid = (da > 0) & (clean > 0)
    # 1 mm quantisation, errors of the order of 0.01 z^2
    np.testing.assert_allclose(da[valid] * 1000, np.round(da[valid] * 1000), atol=1e-3)
    err = (da[valid] - clean[valid]) / (0.01 * clean[valid] ** 2)
    assert 0.7 < err.std() < 1.3
    dropped = (da == 0) & (clean > 0)
    assert 0.002 < dropped.mean() < 0.1


def test_snapshot_restores_the_sensor_too():
    ov = {"sensors": {"depth": {"latency_steps": 2, "noise": {"enabled": True}}}}
    env = _depth_env(None, ov)
    env.reset(seed=1)
    act = np.zeros(7, np.float32)
    act[2] = 0.3
    for _ in range(4):
        env.step(act)
    snap = env.snapshot()
    ref = [env.step(act)[0]["depth"] for _ in range(4)]
    twin = _depth_env(None, ov)
    twin.reset(seed=99)
    twin.restore(snap)
    for r in ref:
        np.testing.assert_array_equal(twin.step(act)[0]["depth"], r)


def test_depth_id_and_the_cli_override():
    env = gym.make("MorphEntranceDepth-v0")
    assert env.unwrapped.cfg.observation.mode == "depth"
    assert env.observation_space["depth"].shape == (1, 48, 64)
    assert morph_gym.TIERS["standard"] == "MorphEntrance-v0"


# -- bad input ---------------------------------------------------------------------------------

@pytest.mark.parametrize("bad, field", [
    ({"observation": {"mode": "rgb"}}, "observation.mode"),
    ({"sensors": {"depth": {"width": 0}}}, "sensors.depth.width"),
    ({"sensors": {"depth": {"height": -3}}}, "sensors.depth.height"),
    ({"sensors": {"depth": {"hfov_deg": 180.0}}}, "sensors.depth.hfov_deg"),
    ({"sensors": {"depth": {"hfov_deg": 0.0}}}, "sensors.depth.hfov_deg"),
    ({"sensors": {"tof": {"fov_deg": -5.0}}}, "sensors.tof.fov_deg"),
    ({"sensors": {"depth": {"min_range": 10.0}}}, "sensors.depth.min_range"),
    ({"sensors": {"tof": {"min_range": 5.0}}}, "sensors.tof.min_range"),
    ({"sensors": {"depth": {"noise": {"std_coeff": -0.01}}}}, "sensors.depth.noise.std_coeff"),
    ({"sensors": {"depth": {"noise": {"dropout": 1.5}}}}, "sensors.depth.noise.dropout"),
    ({"sensors": {"tof": {"noise": {"range_std": -1.0}}}}, "sensors.tof.noise.range_std"),
    ({"sensors": {"depth": {"latency_steps": -1}}}, "sensors.depth.latency_steps"),
    ({"sensors": {"depth": {"rate_hz": 0.0}}}, "sensors.depth.rate_hz"),
])
def test_bad_sensor_configs_name_the_field(bad, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        gym.make("MorphEntrance-v0", overrides=bad)


def test_frames_that_do_not_fit_in_memory_are_refused():
    big = {"observation": {"mode": "depth"}, "sensors": {"depth": {"width": 4096, "height": 4096}}}
    with pytest.raises(ValueError, match=r"sensors\.depth\.width/height"):
        gym.make_vec("MorphEntrance-v0", num_envs=100_000, vectorization_mode="vector_entry_point",
                     overrides=big)


def test_depth_datasets_open_with_minari_alone(tmp_path):
    """Depth episodes recorded as a Minari dataset (Dict observations, the expert reading the
    privileged key) open with plain minari.load_dataset in a process that never imports us."""
    import os
    import subprocess
    import sys

    from morph_gym_baselines import dataset as ds

    env = gym.make("MorphEntranceSequence-v0",
                   overrides={"observation": {"mode": "depth", "privileged": True}})
    d = ds.generate_dataset(ds.ScriptedExpert(env), 2, 0, "test/depth-v0", env=env,
                            root=tmp_path, progress=False)
    obs, labels, _, _ = ds.transitions(d)
    assert obs["depth"].shape[1:] == (1, 48, 64) and obs["state"].shape[1:] == (19,)
    assert len(labels) == len(obs["depth"])
    code = ("import sys, minari\n"
            "d = minari.load_dataset('test/depth-v0')\n"
            "ep = next(d.iterate_episodes())\n"
            "print(sorted(ep.observations), ep.observations['depth'].shape[1:])\n"
            "print(sorted(m for m in sys.modules if m.startswith('morph')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "MINARI_DATASETS_PATH": str(tmp_path)}, check=True)
    keys, modules = out.stdout.strip().splitlines()
    assert keys == "['depth', 'privileged', 'state'] (1, 48, 64)"
    assert modules == "[]"
    plain = gym.make("MorphEntranceSequence-v0", overrides=DEPTH)
    with pytest.raises(ValueError, match="privileged"):
        ds.expert_view(plain.reset(seed=0)[0])
