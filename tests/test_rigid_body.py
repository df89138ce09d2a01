"""The rigid-body model (morph_gym.dynamics.rigid_body): physics with known answers, the
independent cross-check against drone-models' first-principles quadrotor, conservation of
angular momentum while folding, and bad parameters."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from morph_gym.dynamics import rigid_body as rb
from morph_gym.params import load_config, load_rigid_body

ROOT = Path(__file__).resolve().parents[1]
X, H = [math.pi / 4] * 4, [math.pi / 2] * 4


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def params():
    return load_rigid_body(ROOT / "configs" / "dynamics" / "rigid_body.yaml")


@pytest.fixture(scope="module")
def q(cfg, params):
    return rb.param_vector(params, cfg.vehicle, cfg.limits.servo_rate)


def hand_inertia(cfg, p, ths):
    """Inertia about the centre of mass, summed body by body by hand: the box, four rods of
    length a from the corners, four point motors at the tips (symmetric shapes: c = 0)."""
    v = cfg.vehicle
    bl, bw, bh, a = v.body_length, v.body_width, v.body_height, v.arm_length
    mb, ma, mm = p.body_mass, p.arm_mass, p.motor_mass
    J = np.diag([mb / 12 * (bw ** 2 + bh ** 2), mb / 12 * (bl ** 2 + bh ** 2),
                 mb / 12 * (bl ** 2 + bw ** 2)])
    corners = [(bl / 2, bw / 2), (-bl / 2, bw / 2), (-bl / 2, -bw / 2), (bl / 2, -bw / 2)]
    signs = [(1, 1), (-1, 1), (-1, -1), (1, -1)]
    for (cx, cy), (sx, sy), t in zip(corners, signs, ths):
        d = np.array([sx * math.sin(t), sy * math.cos(t), 0.0])
        for m, s in ((ma, a / 2), (mm, a)):
            r = np.array([cx, cy, 0.0]) + s * d
            J += m * (r @ r * np.eye(3) - np.outer(r, r))
        J += ma * a * a / 12 * (np.eye(3) - np.outer(d, d))
    return J


@pytest.mark.parametrize("shape", ["X", "H"])
def test_inertia_against_hand_computation(cfg, params, q, shape):
    ths = X if shape == "X" else H
    M, c, J = rb.mass_properties(ths, q)
    assert M == pytest.approx(params.mass) and M == pytest.approx(0.68)
    np.testing.assert_allclose(c, 0.0, atol=1e-15)
    np.testing.assert_allclose(J, hand_inertia(cfg, params, ths), rtol=1e-12, atol=1e-15)
    if shape == "X":         # the X shape: symmetric about x and y
        assert J[0, 0] == pytest.approx(J[1, 1])
    else:                    # H: the arms along x, so rolling is easier than pitching
        assert J[0, 0] < 0.2 * J[1, 1]


def test_centre_of_mass_moves_with_an_arm(q, params, cfg):
    """Folding arm 1 alone from X to H moves its rod and motor: the centre of mass moves by
    their mass times their displacement over the total."""
    a = cfg.vehicle.arm_length
    ths = [math.pi / 2, math.pi / 4, math.pi / 4, math.pi / 4]
    _, c, _ = rb.mass_properties(ths, q)
    d0 = np.array([math.sin(math.pi / 4), math.cos(math.pi / 4), 0.0])
    d1 = np.array([1.0, 0.0, 0.0])
    expect = (params.arm_mass * a / 2 + params.motor_mass * a) * (d1 - d0) / params.mass
    np.testing.assert_allclose(c, expect, atol=1e-15)


@pytest.mark.parametrize("ths", [X, H, [0.2, math.pi / 4, 1.4, 0.6]],
                         ids=["X", "H", "asymmetric"])
def test_hover_is_an_equilibrium(q, ths):
    """Level, still, rotors at the mixer's hover speeds: every derivative vanishes, also with the
    centre of mass off the body's centre (the asymmetric shape), where the rotors' thrusts
    differ; and the onboard controller asks for exactly those speeds."""
    x = rb.hover_state(ths, q)
    speeds = x[rb.X_ROTOR:rb.X_ROTOR + 4]
    np.testing.assert_allclose(rb.derivative(x, speeds, ths, q), 0.0, atol=1e-12)
    np.testing.assert_allclose(rb.controller(x, [q[rb.Q_G], 0.0, 0.0], q), speeds, rtol=1e-12)
    _, c, _ = rb.mass_properties(ths, q)
    if ths not in (X, H):
        assert np.linalg.norm(c) > 0.01 and np.ptp(speeds) > 10.0
    x1 = rb.step(x, [q[rb.Q_G], 0.0, 0.0, *ths], q, 0.05, 10)
    np.testing.assert_allclose(x1, x, atol=1e-9)


def test_motor_step_time_constant(q):
    """A rotor speed step: 1 - 1/e of the way after one motor_tau (the rotor equation alone,
    integrated finely)."""
    ths = X
    x = rb.hover_state(ths, q)
    w0 = x[rb.X_ROTOR:rb.X_ROTOR + 4].copy()
    cmd = w0 + 200.0
    tau = q[rb.Q_TM]
    n, h = 1000, tau / 1000
    for _ in range(n):
        k1 = rb.derivative(x, cmd, ths, q)
        k2 = rb.derivative(x + 0.5 * h * k1, cmd, ths, q)
        k3 = rb.derivative(x + 0.5 * h * k2, cmd, ths, q)
        k4 = rb.derivative(x + h * k3, cmd, ths, q)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    frac = (x[rb.X_ROTOR:rb.X_ROTOR + 4] - w0) / 200.0
    np.testing.assert_allclose(frac, 1 - math.exp(-1), rtol=1e-9)


def test_servo_step_with_delay():
    """An X -> H step of the arm targets through the env's command path: nothing moves for
    latency + servo_delay control steps, then the arms slew at most at limits.servo_rate and
    settle at H."""
    import gymnasium as gym

    import morph_gym  # noqa: F401

    env = gym.make("MorphEntrance-v0", scenario={
        "start": [0.0, 0.0, 1.5], "goals": [[6.0, 0.0, 1.5]], "entrances": []},
        overrides={"dynamics": {"model": "rigid_body",
                                "rigid_body": {"latency_steps": 1, "servo_delay_steps": 2}}})
    env.reset(seed=0)
    sim = env.unwrapped.sim
    rate = sim.Q[0, rb.Q_SR]
    action = np.zeros(7)
    action[3:] = 1.0                                   # H
    angles = []
    for _ in range(30):
        env.step(action)
        angles.append(sim.X[0, rb.X_ARM])
    angles = np.array(angles)
    assert np.all(angles[:3] == math.pi / 4)           # three steps of delay: still X
    assert angles[3] > math.pi / 4
    assert np.all(np.diff(np.r_[math.pi / 4, angles]) <= rate * 0.05 + 1e-9)
    assert angles[-1] == pytest.approx(math.pi / 2, abs=1e-3)
    assert angles.max() < math.pi / 2 + 0.01 * math.pi / 4     # overshoot under 1 % of the travel


@pytest.mark.parametrize("plant", [{}, {rb.Q_SJ: 1.3, rb.Q_SMB: 0.85, rb.Q_SMM: 1.15}],
                         ids=["nominal", "randomised"])
def test_angular_momentum_kept_while_folding(q, plant):
    """No gravity, drag or thrust: folding from X to H while tumbling, the world-frame angular
    momentum about the centre of mass stays put (the body's rates change as the inertia does),
    also for a randomised vehicle: its inertia scale acts on J, dJ/dt and the arms' own
    momentum alike."""
    qq = q.copy()
    for k, v in plant.items():
        qq[k] = v
    qq[rb.Q_G] = 0.0
    qq[rb.Q_DX] = qq[rb.Q_DY] = qq[rb.Q_DZ] = 0.0
    x = rb.hover_state(X, qq)
    x[rb.X_ROTOR:rb.X_ROTOR + 4] = 0.0
    x[rb.X_RATE:rb.X_RATE + 3] = [0.8, -0.5, 1.2]
    L0 = rb.world_momentum(x, qq)
    w0 = x[rb.X_RATE:rb.X_RATE + 3].copy()
    zero = np.zeros(4)
    h = 1e-4
    for _ in range(5000):                 # 0.5 s, the arms travel most of the way
        k1 = rb.derivative(x, zero, H, qq)
        k2 = rb.derivative(x + 0.5 * h * k1, zero, H, qq)
        k3 = rb.derivative(x + 0.5 * h * k2, zero, H, qq)
        k4 = rb.derivative(x + h * k3, zero, H, qq)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert x[rb.X_ARM] > math.pi / 4 + 0.5
    np.testing.assert_allclose(rb.world_momentum(x, qq), L0, rtol=1e-9, atol=1e-12)
    assert np.abs(x[rb.X_RATE:rb.X_RATE + 3] - w0).max() > 0.1   # the rates did change


def test_cross_check_against_drone_models(q, params):
    """Arms fixed, the same parameters: our derivative equals drone-models' first-principles
    model's (pos, quat, vel, ang_vel, rotor speeds) on random states and rotor commands.

    The mapping of conventions: its quaternion is (x, y, z, w) body to world, as ours; its
    motor speeds are RPM (ours rad/s: thrust k_f w^2 is rpm2thrust = [0, 0, k_f (2 pi / 60)^2]);
    its torques are ``mixing @ f * [L, L, 0]`` and ``mixing[2] @ tau_drag``, so with L = 1 the
    mixing rows are our rotors' (y, -x) relative to the centre of mass and their spin signs; its
    drag matrix acts in the body frame on body velocity, ``-M diag(drag)``; its rotor dynamics
    with coefficients [1/tau, 0, 1/tau, 0] is our first-order response; its propeller inertia
    (gyroscopic terms) is 0, as our model has none; its quaternion kinematics is scalar-first
    (below)."""
    fp = pytest.importorskip("drone_models.first_principles")
    rng = np.random.default_rng(0)
    rpm = 60.0 / (2 * math.pi)
    drag = q[[rb.Q_DX, rb.Q_DY, rb.Q_DZ]]
    for trial in range(20):
        ths = rng.uniform(0.0, math.pi / 2, 4)
        M, c, J = rb.mass_properties(ths, q)
        motors = rb.rotor_positions(ths, q)
        x = np.zeros(rb.N_STATE)
        x[rb.X_POS:rb.X_POS + 3] = rng.normal(0, 2, 3)
        x[rb.X_VEL:rb.X_VEL + 3] = rng.normal(0, 2, 3)
        quat = rng.normal(size=4)
        x[rb.X_QUAT:rb.X_QUAT + 4] = quat / np.linalg.norm(quat)
        x[rb.X_RATE:rb.X_RATE + 3] = rng.normal(0, 2, 3)
        x[rb.X_ROTOR:rb.X_ROTOR + 4] = rng.uniform(100, 800, 4)
        x[rb.X_ARM:rb.X_ARM + 4] = ths
        cmd = rng.uniform(0, 838, 4)
        ours = rb.derivative(x, cmd, ths, q)            # servo targets = angles: arms at rest
        mixing = np.stack([motors[:, 1], -motors[:, 0], rb.SPIN])
        out = fp.dynamics(
            x[rb.X_POS:rb.X_POS + 3], x[rb.X_QUAT:rb.X_QUAT + 4], x[rb.X_VEL:rb.X_VEL + 3],
            x[rb.X_RATE:rb.X_RATE + 3], cmd * rpm, x[rb.X_ROTOR:rb.X_ROTOR + 4] * rpm,
            mass=M, L=1.0, prop_inertia=0.0, gravity_vec=np.array([0.0, 0.0, -q[rb.Q_G]]),
            J=J, J_inv=np.linalg.inv(J),
            rpm2thrust=np.array([0.0, 0.0, params.k_thrust / rpm ** 2]),
            rpm2torque=np.array([0.0, 0.0, params.k_torque / rpm ** 2]),
            mixing_matrix=mixing, drag_matrix=-M * np.diag(drag),
            rotor_dyn_coef=np.array([1 / params.motor_tau, 0.0, 1 / params.motor_tau, 0.0]))
        pos_d, quat_d, vel_d, rate_d, rotor_d = out
        np.testing.assert_allclose(ours[rb.X_POS:rb.X_POS + 3], pos_d, atol=1e-9)
        # drone-models 0.1.0 documents its quaternion as (x, y, z, w) and rotates with it so,
        # but its kinematics (utils.rotation.ang_vel2quat_dot) is the scalar-first formula: fed
        # (x, y, z, w) it is not the derivative (its docstring warns against integrating it).
        # The quaternion's derivative is checked against that formula on the scalar-first
        # reordering, and against a finite difference of SciPy's rotations.
        from drone_models.utils.rotation import ang_vel2quat_dot
        from scipy.spatial.transform import Rotation

        quat = x[rb.X_QUAT:rb.X_QUAT + 4]
        wxyz = ang_vel2quat_dot(np.r_[quat[3], quat[:3]], x[rb.X_RATE:rb.X_RATE + 3])
        np.testing.assert_allclose(ours[rb.X_QUAT:rb.X_QUAT + 4], np.r_[wxyz[1:], wxyz[0]],
                                   atol=1e-9)
        step = 1e-7
        q1 = (Rotation.from_quat(quat)
              * Rotation.from_rotvec(x[rb.X_RATE:rb.X_RATE + 3] * step)).as_quat()
        q1 = q1 if q1 @ quat > 0 else -q1
        np.testing.assert_allclose(ours[rb.X_QUAT:rb.X_QUAT + 4], (q1 - quat) / step, atol=1e-5)
        assert not np.allclose(quat_d, ours[rb.X_QUAT:rb.X_QUAT + 4], atol=1e-3)
        np.testing.assert_allclose(ours[rb.X_VEL:rb.X_VEL + 3], vel_d, atol=1e-9)
        np.testing.assert_allclose(ours[rb.X_RATE:rb.X_RATE + 3], rate_d, atol=1e-9)
        np.testing.assert_allclose(ours[rb.X_ROTOR:rb.X_ROTOR + 4], rotor_d / rpm, atol=1e-9)


def test_attitude_loop_follows_the_paper_lag(q):
    """Through the whole cascade (rate loop, mixer, motors), a roll command settles as the
    paper's first-order lag: within 2 % of K_phi phi_d (1 - exp(-t / tau_roll)) after 1 s."""
    x = rb.hover_state(X, q)
    phi_d, tau = 0.15, q[rb.Q_TR]
    for _ in range(20):
        x = rb.step(x, [q[rb.Q_G], phi_d, 0.0, *X], q, 0.05, 10)
    phi, theta, psi = rb.euler(x[rb.X_QUAT:rb.X_QUAT + 4])
    assert phi == pytest.approx(q[rb.Q_GR] * phi_d * (1 - math.exp(-1.0 / tau)), rel=0.02)
    assert abs(theta) < 1e-3 and abs(psi) < 1e-3


@pytest.mark.parametrize("field, value, match", [
    ("body_mass", 0.0, "body_mass: must be > 0"),
    ("arm_mass", -0.1, "arm_mass: must be > 0"),
    ("motor_tau", 0.0, "motor_tau: must be > 0"),
    ("rate_gains", [20.0, 0.0, 10.0], "rate_gains: must be > 0"),
    ("substeps", 0, "substeps: expected an integer >= 1"),
    ("latency_steps", 1.5, "latency_steps: expected an integer"),
    ("nope", 1.0, "nope: unknown key"),
])
def test_bad_parameters_name_the_field(field, value, match):
    with pytest.raises(ValueError, match=f"dynamics.rigid_body.{match}"):
        rb_from({field: value})


def rb_from(extra):
    from morph_gym.config import load_file
    from morph_gym.params import RigidBodyParams

    data = {**load_file(ROOT / "configs" / "dynamics" / "rigid_body.yaml"), **extra}
    return RigidBodyParams.from_dict(data, where="dynamics.rigid_body")


def test_parameters_checked_against_the_task(cfg):
    base = ROOT / "configs" / "dynamics" / "rigid_body.yaml"
    rb.check_params(load_rigid_body(base), cfg)
    with pytest.raises(ValueError, match="rotor_speed.*cannot hover the vehicle in X"):
        rb.check_params(load_rigid_body(base, {"rotor_speed": [0.0, 400.0]}), cfg)
    with pytest.raises(ValueError, match="rotor_speed.*below limits.thrust"):
        rb.check_params(load_rigid_body(base, {"rotor_speed": [0.0, 560.0]}), cfg)
    with pytest.raises(ValueError, match="latency_steps.*not shorter than the episode"):
        rb.check_params(load_rigid_body(base, {"latency_steps": 200}), cfg)
