"""The rigid-body model flown by the env (``dynamics.model: rigid_body``): the Gymnasium and SB3
checkers, hover, determinism, the vector env against single envs, snapshots, the collision
sweep along its substep poses (yaw included), and bad input."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym import load_config
from morph_gym.arms import H_ANGLE, N_POINTS, X_ANGLE, quat_matrix, rotated_points
from morph_gym.collision import _path_pose, path_speed, pose_clearance, sweep_path
from morph_gym.core import SIM_CONFIG_SECTIONS, config_hash
from morph_gym.dynamics import P_PROP, vehicle_param_vector
from morph_gym.dynamics import rigid_body as rb
from morph_gym.entrances import N_ECOLS, Scenario, pack_entrances
from morph_gym.layout import OBS, PO_ARMS, PO_POS, PO_QUAT, PO_VEL, POSE_DIM, STATE

RIGID = {"dynamics": {"model": "rigid_body"}}


def make(env_id: str = "MorphEntrance-v0", **kw):
    return gym.make(env_id, overrides=RIGID, **kw)


def test_checkers_pass_on_the_rigid_body():
    check_env(make().unwrapped, skip_render_check=True)
    sb3_check_env(make(), warn=True)


def test_the_zero_action_hovers_in_x_and_h():
    for arms in (X_ANGLE, H_ANGLE):
        env = make(scenario={"start": {"position": [0.0, 0.0, 1.5], "arms": [arms] * 4},
                             "goals": [[6.0, 0.0, 1.5]], "entrances": []})
        env.reset(seed=0)
        s0 = env.unwrapped.sim.S[0].copy()
        action = np.zeros(7)
        action[3:] = arms / (math.pi / 4) - 1.0
        for _ in range(40):                       # 2 s
            env.step(action)
        s = env.unwrapped.sim.S[0]
        np.testing.assert_allclose(s, s0, atol=1e-9)


def test_a_rigid_body_episode_is_deterministic_under_a_seed():
    def roll(seed):
        env = make()
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(1)
        for _ in range(60):
            obs, r, te, tr, info = env.step(rng.uniform(-0.4, 0.4, 7))
            out += [obs, [r, info["clearance"]]]
            if te or tr:
                break
        return np.concatenate([np.ravel(o) for o in out])
    np.testing.assert_array_equal(roll(4), roll(4))


def test_vector_env_equals_single_envs_on_the_rigid_body():
    n, steps = 3, 50
    rng = np.random.default_rng(2)
    acts = rng.uniform(-0.3, 0.3, (steps, n, 7))
    vec = gym.make_vec("MorphEntrance-v0", num_envs=n, vectorization_mode="vector_entry_point",
                       overrides=RIGID)
    vobs, _ = vec.reset(seed=20)
    singles = [make() for _ in range(n)]
    sobs = [e.reset(seed=20 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(vobs, np.stack(sobs))
    done = [False] * n
    for t in range(steps):
        vobs, vrew, vterm, vtrunc, _ = vec.step(acts[t])
        for i, env in enumerate(singles):
            if done[i]:
                continue
            o, r, te, tr, _ = env.step(acts[t, i])
            np.testing.assert_array_equal(vobs[i], o)
            assert vrew[i] == r and vterm[i] == te
            done[i] = te or tr


def test_snapshots_carry_the_rigid_state_and_refuse_the_paper_model():
    env = make()
    env.reset(seed=5)
    for _ in range(10):
        env.step(np.full(7, 0.1))
    sim = env.unwrapped.sim
    snap = sim.snapshot(0)
    assert {"Q", "X", "delay"} <= set(snap)
    twin = make()
    twin.reset(seed=99)
    twin.unwrapped.sim.restore(0, snap)
    for _ in range(10):
        a, b = env.step(np.full(7, -0.1)), twin.step(np.full(7, -0.1))
        np.testing.assert_array_equal(a[0], b[0])
    paper = gym.make("MorphEntrance-v0")
    paper.reset(seed=5)
    with pytest.raises(ValueError, match="config_hash"):
        paper.unwrapped.sim.restore(0, snap)


def test_a_paper_config_is_fingerprinted_as_before():
    cfg = load_config()
    assert "dynamics" not in cfg.to_dict()
    assert config_hash(cfg, SIM_CONFIG_SECTIONS) != config_hash(
        load_config(overrides=RIGID), SIM_CONFIG_SECTIONS)
    # the paper model ignores the rigid-body parameters, so they do not change its identity
    assert cfg == load_config(overrides={"dynamics": {"model": "paper"}})


def _wall(cfg, entrance):
    sc = Scenario.from_dict({"start": [-5.0, 0.0, 1.0], "goals": [[20.0, 0.0, 1.0]],
                             "entrances": [entrance]})
    ents = np.zeros((4, N_ECOLS))
    n = pack_entrances(sc, cfg.vehicle, ents)
    return ents[:n].copy()


def _pose(x, yaw=0.0, arms=H_ANGLE, vx=0.0):
    row = np.zeros(POSE_DIM)
    row[PO_POS:PO_POS + 3] = (x, 0.0, 1.0)
    row[PO_VEL] = vx
    row[PO_QUAT + 2], row[PO_QUAT + 3] = math.sin(yaw / 2), math.cos(yaw / 2)
    row[PO_ARMS:PO_ARMS + 4] = arms
    return row


def _sweep(cfg, path, ents, dt=0.05):
    p = vehicle_param_vector(cfg.vehicle, cfg.limits.servo_rate)
    out = np.empty(5)
    scratch = [np.empty((N_POINTS, 3)) for _ in range(3)]
    sweep_path(np.ascontiguousarray(path), dt, p, ents, len(ents), cfg.sim.collision_tolerance,
               *scratch, out)
    return out


def test_yaw_turns_the_collision_geometry():
    """In H the vehicle is 0.25 m wide and 0.85 m long: its arms fit a 0.4 m square opening in
    the wall they cross, not once it is turned a quarter about z."""
    cfg = load_config()
    ents = _wall(cfg, {"type": "rectangle", "center": [0.0, 0.0, 1.0], "width": 0.4, "height": 0.4,
                       "thickness": 0.05})
    for yaw, fits in ((0.0, True), (math.pi / 2, False), (0.1, True)):
        row = _pose(-0.125, yaw)             # one pair of arm tips' x in the wall's plane
        path = np.stack([row] * 3)
        assert (_sweep(cfg, path, ents)[0] > 0.0) == fits, yaw


def test_the_sweep_catches_a_wall_between_substep_poses():
    """Both sampled poses are clear of a thin closed wall; the motion between them is not."""
    cfg = load_config()
    ents = _wall(cfg, {"type": "rectangle", "center": [0.0, 0.0, 1.0], "width": 0.3, "height": 0.3,
                       "thickness": 0.02})
    speed = 30.0
    path = np.stack([_pose(-0.75, arms=X_ANGLE, vx=speed), _pose(0.75, arms=X_ANGLE, vx=speed)])
    p = vehicle_param_vector(cfg.vehicle, cfg.limits.servo_rate)
    pts, geo = np.empty((N_POINTS, 3)), np.empty((N_POINTS, 3))
    for row in path:
        rotated_points(*row[PO_POS:PO_POS + 3], *quat_matrix(*row[PO_QUAT:PO_QUAT + 4]),
                       row[PO_ARMS:PO_ARMS + 4], p, pts)
        assert pose_clearance(pts, p[P_PROP], ents, 1, row[0], 2.0, geo) > 0.0
    assert _sweep(cfg, path, ents, dt=0.05)[0] < 0.0


def test_path_speed_bounds_every_point():
    """Finite differences of the points along a turning, folding, accelerating path stay below
    :func:`path_speed`."""
    cfg = load_config()
    p = vehicle_param_vector(cfg.vehicle, cfg.limits.servo_rate)
    rng = np.random.default_rng(3)
    rows = []
    for k in range(6):
        r = _pose(0.1 * k, yaw=0.3 * k, arms=X_ANGLE + 0.1 * k, vx=2.0 + rng.normal())
        r[PO_VEL + 1:PO_VEL + 3] = rng.normal(size=2)
        q = rng.normal(size=4) * 0.05 + r[PO_QUAT:PO_QUAT + 4]
        r[PO_QUAT:PO_QUAT + 4] = q / np.linalg.norm(q)
        rows.append(r)
    path = np.stack(rows)
    h = 0.005
    bound = path_speed(path, h, p)
    arms = np.empty(4)
    a, b = np.empty((N_POINTS, 3)), np.empty((N_POINTS, 3))
    ts = np.linspace(0.0, 5 * h, 2001)
    fastest = 0.0
    for t0, t1 in zip(ts[:-1], ts[1:]):
        _path_pose(t0, path, h, p, arms, a)
        _path_pose(t1, path, h, p, arms, b)
        fastest = max(fastest, np.linalg.norm(b - a, axis=1).max() / (t1 - t0))
    assert 0.5 * bound < fastest <= bound


def test_the_expert_flies_the_rigid_body_through_an_opening():
    """The NMPC expert (its model the paper's) on the rigid body through a 0.5 m circle, which
    only a folded vehicle passes."""
    from morph_gym.nmpc import NMPCPolicy   # noqa: PLC0415
    env = make(scenario={"start": [-1.5, 0.0, 1.0], "goals": [[4.0, 0.0, 1.0]],
                         "entrances": [{"type": "cylinder", "center": [0.0, 0.0, 1.0],
                                        "radius": 0.25, "thickness": 0.1}]})
    policy = NMPCPolicy(env, verbose=False)
    obs, info = env.reset(seed=0)
    policy.reset()
    narrowest = np.inf
    for _ in range(env.unwrapped.max_episode_steps):
        obs, r, te, tr, info = env.step(policy.predict(obs, deterministic=True)[0])
        narrowest = min(narrowest, info["width_front"])
        if te or tr:
            break
    assert info["is_success"] and not info["failed"]
    assert narrowest < 0.5


def test_bad_dynamics_input_names_the_field():
    with pytest.raises(ValueError, match="dynamics.model"):
        gym.make("MorphEntrance-v0", overrides={"dynamics": {"model": "quadrotor"}})
    for bad, field in (({"motor_tau": 0.0}, "motor_tau"), ({"body_mass": -1.0}, "body_mass"),
                       ({"mass": 1.0}, "mass")):
        with pytest.raises(ValueError, match=f"dynamics.rigid_body.{field}"):
            load_config(overrides={"dynamics": {"model": "rigid_body", "rigid_body": bad}})
    # what the task asks of them, when an env is built on them
    for bad, field in (({"rotor_speed": [0.0, 300.0]}, "rotor_speed"),
                       ({"latency_steps": 500}, "latency_steps"),
                       ({"arm_height": 0.02}, "arm_height")):
        with pytest.raises(ValueError, match=f"dynamics.rigid_body.{field}"):
            gym.make("MorphEntrance-v0",
                     overrides={"dynamics": {"model": "rigid_body", "rigid_body": bad}})


def test_state_reads_the_box_centre_roll_and_pitch():
    """The env's 12-entry state of a rigid body is its box's centre, that point's velocity, roll
    and pitch (ZYX), and the servo angles, consistent with the rigid-body state."""
    env = make()
    env.reset(seed=8)
    for _ in range(15):
        env.step(np.array([0.3, 0.5, -0.4, 0.6, -0.2, 0.4, 0.0]))
    sim = env.unwrapped.sim
    x, s = sim.X[0], sim.S[0]
    pose = np.empty(POSE_DIM)
    rb.pose(x, sim.Q[0], pose)
    np.testing.assert_allclose(s[STATE["position"]], pose[PO_POS:PO_POS + 3], atol=1e-12)
    phi, theta, _ = rb.euler(x[rb.X_QUAT:rb.X_QUAT + 4])
    np.testing.assert_allclose(s[STATE["attitude"]], [phi, theta], atol=1e-12)
    np.testing.assert_allclose(s[STATE["arms"]], x[rb.X_ARM:rb.X_ARM + 4], atol=1e-12)


def test_the_latency_compensated_expert_plans_from_the_predicted_state(monkeypatch):
    """With ``latency_steps`` the expert solves from the model's state that many steps ahead under
    the commands in flight: at an episode's start the held one, then the ones it sent."""
    from morph_gym.nmpc import NMPCPolicy, load_nmpc_config   # noqa: PLC0415
    from morph_gym.nmpc.model import NMPC_STATE                # noqa: PLC0415

    with pytest.raises(ValueError, match="latency_steps"):
        load_nmpc_config(latency_steps=-1)
    env = make()
    policy = NMPCPolicy.from_config("rigid_body", env, verbose=False,
                                    new_episode_on_command=False, thrust_adaptation=0.0)
    L = policy.cfg.latency_steps
    assert L == 2
    seen = []
    solve = policy.backend.solve
    monkeypatch.setattr(policy.backend, "solve",
                        lambda x0, ps, guess: seen.append(np.array(x0)) or solve(x0, ps, guess))
    from morph_gym.core import action_to_command                # noqa: PLC0415

    def ahead(x, commands):
        for u in commands:
            x = np.ravel(policy.ocp.F(x, u))
        return x

    obs, _ = env.reset(seed=3)
    policy.reset()
    x_obs, _ = policy.problem(obs)
    a0, _ = policy.predict(obs)
    held = np.concatenate([x_obs[NMPC_STATE["last_command"]], x_obs[NMPC_STATE["arms"]]])
    np.testing.assert_allclose(seen[0], ahead(x_obs, [held] * L), atol=1e-12)
    obs, *_ = env.step(a0)
    x_obs, _ = policy.problem(obs)
    policy.predict(obs)
    sent = action_to_command(a0, env.unwrapped.cfg)
    np.testing.assert_allclose(seen[-1], ahead(x_obs, [held] * (L - 1) + [sent]), atol=1e-12)
    # another policy flies (DAgger, whose labeller keeps its episode: new_episode_on_command
    # false): the command in flight is the one observed, not the label
    other = np.zeros(7, dtype=np.float32)
    other[3:] = 0.5
    obs, *_ = env.step(other)
    x_obs, _ = policy.problem(obs)
    policy.predict(obs)
    given = action_to_command(obs[OBS["last_command"]], env.unwrapped.cfg)
    np.testing.assert_allclose(seen[-1], ahead(x_obs, ([held] * L + [sent, given])[-L:]),
                               atol=1e-12)


def test_the_dynamics_bench_runs_both_models_and_renders(tmp_path, capsys):
    from morph_gym import bench                                 # noqa: PLC0415

    out = tmp_path / "bench.json"
    assert bench.main(["--only", "dynamics", "--sizes", "64", "--vector-steps", "2560",
                       "--output", str(out)]) == 0
    assert "target rigid_body >= 0.5x paper" in capsys.readouterr().out
    import json                                                 # noqa: PLC0415
    result = json.loads(out.read_text())
    assert [r["model"] for r in result["dynamics"]] == ["paper", "rigid_body"]
    assert all(r["steps_per_s"] > 0 for r in result["dynamics"])
    table = bench.dynamics_markdown(result)
    assert "| rigid_body | 64 |" in table and "rigid_body >= 0.5x paper" in table


def test_the_depth_camera_turns_with_the_rigid_bodys_yaw():
    """The sensors read the rigid body's attitude, yaw included: yawed by psi in front of a
    closed stretch of wall (its opening 3.5 m to the right), every pixel's depth (along the optical axis) is the plane's,
    ``(x_face - o_x) / (cos psi - sin psi * r_y)`` with ``r_y`` the pixel ray's left slope."""
    wall_x, t = 3.0, 0.1
    env = gym.make("MorphEntrance-v0", overrides={**RIGID, "observation": {"mode": "depth"}},
                   scenario={"start": [1.0, 0.0, 1.5], "goals": [[6.0, 0.0, 1.5]],
                             "entrances": [{"type": "cylinder", "center": [wall_x, -3.5, 1.5],
                                            "radius": 0.3, "thickness": t}]})
    env.reset(seed=0)
    u = env.unwrapped
    rig, sim = u.sensor, u.sim
    frames = {}
    for yaw in (0.0, 0.3):
        sim.X[0, rb.X_QUAT:rb.X_QUAT + 4] = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
        rig.capture(sim, np.array([0]), np.array([True]), np.array([True]))
        frames[yaw] = rig.out[0, 0].astype(float).ravel()
        ox = sim.S[0, 0] + rig.mount[0] * math.cos(yaw)
        want = (wall_x - t / 2 - ox) / (math.cos(yaw) - math.sin(yaw) * rig.ry)
        wall = sim.S[0, 2] + want * rig.rz > 0.05          # the rays that meet the wall first
        assert wall.mean() > 0.9
        np.testing.assert_allclose(frames[yaw][wall], want[wall], atol=1.5e-3)   # 1 mm units
    assert np.abs(frames[0.3] - frames[0.0]).max() > 0.1
