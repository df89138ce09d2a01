"""Domain randomisation of the rigid-body vehicle (``noise.mass_spread``, ``inertia_spread``,
``motor_constant_spread``, ``latency_spread``; the noisy tier's rigid-body variant): the plant
against hand-computed answers while the onboard controller keeps the nominal values, seeded
draws, the latency in effect, the paper model untouched, and bad input (angular momentum with
a scaled inertia: tests/test_rigid_body.py)."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym import load_config
from morph_gym.core import EPISODE_SCALES, SIM_CONFIG_SECTIONS, Simulator, config_hash
from morph_gym.dynamics import rigid_body as rb
from morph_gym.entrances import Scenario
from morph_gym.params import RIGID_BODY_SPREADS, EnvConfig, load_rigid_body

ROOT = Path(__file__).resolve().parents[1]
X, H = [math.pi / 4] * 4, [math.pi / 2] * 4
RIGID = {"dynamics": {"model": "rigid_body"}}
COLUMNS = {"body_mass": rb.Q_SMB, "arm_mass": rb.Q_SMA, "motor_mass": rb.Q_SMM,
           "inertia": rb.Q_SJ, "motor_constant": rb.Q_SKF}


@pytest.fixture(scope="module")
def q():
    cfg = load_config()
    params = load_rigid_body(ROOT / "configs" / "dynamics" / "rigid_body.yaml")
    return rb.param_vector(params, cfg.vehicle, cfg.limits.servo_rate)


def scaled(q, **scales):
    out = q.copy()
    for k, v in scales.items():
        out[COLUMNS[k]] = v
    return out


def test_the_plant_scales_the_masses_inertia_and_motor_constant(q):
    p = rb.plant(scaled(q, body_mass=1.2, arm_mass=0.9, motor_mass=1.1, inertia=0.8,
                        motor_constant=1.05))
    assert p[rb.Q_MB] == q[rb.Q_MB] * 1.2 and p[rb.Q_MA] == q[rb.Q_MA] * 0.9
    assert p[rb.Q_MM] == q[rb.Q_MM] * 1.1
    assert p[rb.Q_KF] == q[rb.Q_KF] * 1.05 and p[rb.Q_KM] == q[rb.Q_KM] * 1.05
    np.testing.assert_array_equal(rb.plant(p), p)              # a plant's plant is itself
    np.testing.assert_array_equal(rb.plant(q), q)              # the nominal row is its plant
    # the inertia scale multiplies the whole tensor; the mass and centre of mass stay
    M0, c0, J0 = rb.mass_properties(H, q)
    M1, c1, J1 = rb.mass_properties(H, scaled(q, inertia=0.8))
    assert M1 == M0
    np.testing.assert_array_equal(c1, c0)
    np.testing.assert_allclose(J1, 0.8 * J0, rtol=1e-15)
    M2, _, _ = rb.mass_properties(X, scaled(q, body_mass=1.2))
    assert M2 == pytest.approx(M0 + 0.2 * q[rb.Q_MB], rel=1e-15)


@pytest.mark.parametrize("s", [0.8, 1.2])
def test_the_nominal_controller_on_a_heavier_plant_sinks_by_hand(q, s):
    """All masses x s (the centre of mass stays) and the controller's nominal hover speeds: the
    thrust is M g, the mass s M, so dv_z/dt = g (1/s - 1); a motor constant x k gives g (k - 1)."""
    x = rb.hover_state(X, q)                                   # the nominal vehicle's hover
    speeds = rb.controller(x, [q[rb.Q_G], 0.0, 0.0], q)
    heavy = scaled(q, body_mass=s, arm_mass=s, motor_mass=s)
    dx = rb.derivative(x, speeds, X, heavy)
    assert dx[rb.X_VEL + 2] == pytest.approx(q[rb.Q_G] * (1.0 / s - 1.0), rel=1e-9)
    np.testing.assert_allclose(dx[rb.X_RATE:rb.X_RATE + 3], 0.0, atol=1e-9)
    strong = scaled(q, motor_constant=s)
    dx = rb.derivative(x, speeds, X, strong)
    assert dx[rb.X_VEL + 2] == pytest.approx(q[rb.Q_G] * (s - 1.0), rel=1e-9)
    # the controller reads the nominal row: its speeds do not depend on the plant scales
    np.testing.assert_array_equal(rb.controller(x, [q[rb.Q_G], 0.0, 0.0], heavy), speeds)


def _rows(env_id: str, seed: int, n: int = 1) -> np.ndarray:
    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                       overrides=RIGID)
    env.reset(seed=seed)
    return env.unwrapped.sim.Q.copy()


def test_the_noisy_tier_draws_the_rigid_body_per_episode_seeded():
    cfg = load_config("noisy", overrides=RIGID)
    Q = _rows("MorphEntranceNoisy-v0", 3, n=32)
    for name, spread in (("body_mass", cfg.noise.mass_spread), ("arm_mass", cfg.noise.mass_spread),
                         ("motor_mass", cfg.noise.mass_spread),
                         ("inertia", cfg.noise.inertia_spread),
                         ("motor_constant", cfg.noise.motor_constant_spread)):
        col = Q[:, COLUMNS[name]]
        assert spread > 0 and (np.abs(col - 1.0) <= spread).all() and np.ptp(col) > spread / 2
    lo, hi = rb.latency_range(cfg.dynamics.rigid_body, cfg.noise)
    assert set(Q[:, rb.Q_LAT]) == set(range(lo, hi + 1)) and (lo, hi) == (0, 2)
    # seeded: the same rows again, env i as a single env seeded seed + i; other seeds differ
    np.testing.assert_array_equal(_rows("MorphEntranceNoisy-v0", 3, n=32), Q)
    single = gym.make("MorphEntranceNoisy-v0", overrides=RIGID)
    single.reset(seed=4)
    np.testing.assert_array_equal(single.unwrapped.sim.Q[0], Q[1])
    assert not np.array_equal(_rows("MorphEntranceNoisy-v0", 4, n=32), Q)
    # the standard tier has no spreads: the nominal row
    np.testing.assert_array_equal(_rows("MorphEntrance-v0", 3)[0], Simulator(
        load_config(overrides=RIGID), 1).base_q)


def test_the_paper_model_draws_nothing_for_the_rigid_body_spreads():
    """The noisy tier's paper model: the same episodes and fingerprint as with the spreads off."""
    off = {"noise": {k: 0 for k in RIGID_BODY_SPREADS}}
    cfg, cfg_off = load_config("noisy"), load_config("noisy", overrides=off)
    assert cfg.noise.mass_spread > 0 and not set(RIGID_BODY_SPREADS) & set(cfg.to_dict()["noise"])
    assert config_hash(cfg, SIM_CONFIG_SECTIONS) == config_hash(cfg_off, SIM_CONFIG_SECTIONS)
    assert set(RIGID_BODY_SPREADS) <= set(load_config("noisy", overrides=RIGID).to_dict()["noise"])
    # a recorded paper dict (no rigid-body entries) loads again
    assert EnvConfig.from_dict(cfg.to_dict()).to_dict() == cfg.to_dict()
    runs = []
    for overrides in (None, off):
        env = gym.make("MorphEntranceNoisy-v0", overrides=overrides)
        obs, _ = env.reset(seed=11)
        out = [obs]
        for _ in range(30):
            out.append(env.step(np.full(7, 0.2))[0])
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_the_drawn_latency_delays_the_commands():
    """A thrust step reaches the vehicle after the episode's latency (+ nothing else: the servo
    delay is the arms' alone)."""
    cfg = load_config("noisy", overrides=RIGID)
    sc = Scenario.from_dict({"start": {"position": [0.0, 0.0, 1.5]}, "goals": [[6.0, 0.0, 1.5]],
                             "entrances": []})
    first_move = {}
    for latency in (0, 1, 2):
        sim = Simulator(cfg, 1)
        sim.set_scenario(0, sc, np.ones(len(EPISODE_SCALES)), latency)
        assert sim.Q[0, rb.Q_LAT] == latency
        a = np.zeros((1, 7))
        a[0, 0] = 0.8
        for k in range(5):
            sim.step(a)
            if abs(sim.S[0, 5]) > 1e-6:                        # vertical velocity
                first_move[latency] = k
                break
    assert first_move == {0: 0, 1: 1, 2: 2}


def test_a_randomised_snapshot_restores_and_a_foreign_row_is_refused():
    env = gym.make("MorphEntranceNoisy-v0", overrides=RIGID)
    env.reset(seed=8)
    for _ in range(5):
        env.step(np.full(7, 0.1))
    sim = env.unwrapped.sim
    snap = sim.snapshot(0)
    twin = gym.make("MorphEntranceNoisy-v0", overrides=RIGID)
    twin.reset(seed=21)
    twin.unwrapped.sim.restore(0, snap)
    np.testing.assert_array_equal(twin.unwrapped.sim.Q[0], sim.Q[0])
    for bad_lat in (3.0, -1.0, 0.5):
        bad = {k: v.copy() for k, v in snap.items()}
        bad["Q"][rb.Q_LAT] = bad_lat
        with pytest.raises(ValueError, match=r"\['Q'\].*latency"):
            twin.unwrapped.sim.restore(0, bad)
    bad = {k: v.copy() for k, v in snap.items()}
    bad["Q"][rb.Q_SMB] = -1.0
    with pytest.raises(ValueError, match=r"\['Q'\]"):
        twin.unwrapped.sim.restore(0, bad)


@pytest.mark.parametrize("noise, match", [
    ({"mass_spread": 1.0}, "noise.mass_spread: must be < 1"),
    ({"inertia_spread": -0.1}, "noise.inertia_spread: must be >= 0"),
    ({"motor_constant_spread": float("nan")}, "noise.motor_constant_spread"),
    ({"latency_spread": 1.5}, "noise.latency_spread: expected an integer"),
    ({"latency_spread": -1}, "noise.latency_spread: expected an integer"),
    ({"latency_spread": True}, "noise.latency_spread: expected an integer"),
])
def test_bad_spreads_name_the_field(noise, match):
    with pytest.raises(ValueError, match=match):
        load_config("noisy", overrides={**RIGID, "noise": noise})


def test_spreads_the_vehicle_cannot_fly_are_refused():
    heavy = load_config("noisy", overrides={**RIGID, "noise": {"mass_spread": 0.9,
                                                               "motor_constant_spread": 0.9}})
    with pytest.raises(ValueError, match="rotor_speed.*cannot hover.*noise.mass_spread"):
        Simulator(heavy, 1)
    long = load_config("noisy", overrides={**RIGID, "noise": {"latency_spread": 1000}})
    with pytest.raises(ValueError, match="noise.latency_spread.*episode"):
        Simulator(long, 1)


def test_rigid_body_draws_are_refused_by_the_paper_model():
    sim = Simulator(load_config(), 1)
    sc = Scenario.from_dict({"start": [0.0, 0.0, 1.5], "goals": [[6.0, 0.0, 1.5]],
                             "entrances": []})
    scales = np.ones(len(EPISODE_SCALES))
    scales[EPISODE_SCALES.index("body_mass")] = 1.1
    with pytest.raises(ValueError, match="scales: .*paper model has no masses"):
        sim.set_scenario(0, sc, scales)
    with pytest.raises(ValueError, match="latency: only dynamics.model: rigid_body"):
        sim.set_scenario(0, sc, None, 1)
    rigid = Simulator(load_config(overrides=RIGID), 1)
    with pytest.raises(ValueError, match=r"latency: expected 1 integers in 1\.\.1"):
        rigid.set_scenario(0, sc, None, 2)


def _true_efficiency(sim, i: int = 0) -> float:
    """The vehicle's vertical acceleration per unit of thrust command against the nominal's:
    the onboard controller asks for ``M_nom T`` of thrust from rotors ``k`` times as strong."""
    row = sim.Q[i]
    nominal = row.copy()
    nominal[list(rb.PLANT_SCALES)] = 1.0
    m_true, _, _ = rb.mass_properties(X, row)
    m_nom, _, _ = rb.mass_properties(X, nominal)
    return m_nom / m_true * row[rb.Q_SKF]


@pytest.mark.parametrize("seed", [3, 4])
def test_the_thrust_adaptation_learns_the_drawn_vehicle(seed):
    """The expert's thrust-efficiency estimate (``thrust_adaptation``) converges to the drawn
    vehicle's within a few seconds of flight; off, it stays 1 and the commands are the model's."""
    from morph_gym.nmpc import NMPCPolicy, load_nmpc_config   # noqa: PLC0415

    for bad in (1.0, -0.1, "0.1", True):
        with pytest.raises(ValueError, match="thrust_adaptation"):
            load_nmpc_config("rigid_body", thrust_adaptation=bad)
    spread = {"noise": {"mass_spread": 0.25, "motor_constant_spread": 0.1}}
    env = gym.make("MorphEntrance-v0", overrides={**RIGID, **spread},
                   scenario={"start": [0.0, 0.0, 1.5], "goals": [[4.0, 0.0, 1.5]],
                             "entrances": []})
    for gain, steps in ((0.0, 20), (0.1, 60)):
        policy = NMPCPolicy.from_config("rigid_body", env, verbose=False,
                                        thrust_adaptation=gain)
        obs, _ = env.reset(seed=seed)
        truth = _true_efficiency(env.unwrapped.sim)
        assert abs(truth - 1.0) > 0.05                           # a vehicle unlike the nominal
        for _ in range(steps):
            obs, *_ = env.step(policy.predict(obs)[0])
        if gain:
            assert policy._eff == pytest.approx(truth, abs=0.03)
        else:
            assert policy._eff == 1.0
