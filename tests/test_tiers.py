"""Task tiers: registered, seeded, deterministic, the vector env equal to single envs on each; the
clearance ratio on constructed openings and in the sampler; the noisy tier's servo-rate spread."""

from __future__ import annotations

import hashlib

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import morph_gym
from morph_gym.entrances import Entrance
from morph_gym.dynamics import P_SERVO, P_TAU_P, P_TAU_R
from morph_gym.layout import A_ARMS, INFO, STATE

# sha256 of seeded episodes under random actions (see _episode_digest), recorded before the servo
# rate became a per-episode parameter: configs without a spread keep their episodes bit for bit.
EPISODE_DIGESTS = {
    "MorphEntrance-v0": "70e0b3fc774bb5c622f9d350e60b6630b291e44e70db1188caa4cd4be700168b",
    "MorphEntranceSequence-v0": "fdf819775cb90e83b4e040d0544a3053057163b3176bb3acbad2603e6e50fa66",
    "MorphEntranceTight-v0": "b92e5b409c28581908fb58e6a558337353a7b8cfdeca90d66bb751165a0e8a3b",
}

TIER_IDS = sorted(morph_gym.TIERS.values())


@pytest.mark.parametrize("env_id", TIER_IDS)
def test_tier_is_a_valid_deterministic_env(env_id):
    check_env(gym.make(env_id).unwrapped, skip_render_check=True)

    def run(seed):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(30):
            obs, r, term, trunc, info = env.step(rng.uniform(-0.3, 0.3, 7).astype(np.float32))
            out.append(np.append(obs, r))
            if term or trunc:
                break
        return np.concatenate(out)
    assert np.array_equal(run(3), run(3)) and not np.array_equal(run(3), run(4))


@pytest.mark.parametrize("env_id", TIER_IDS)
def test_tier_vector_env_equals_single_envs(env_id):
    n = 3
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    singles = [gym.make(env_id) for _ in range(n)]
    vobs, _ = vec.reset(seed=20)
    sobs = [e.reset(seed=20 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(vobs, np.stack(sobs))
    rng = np.random.default_rng(1)
    for _ in range(25):
        acts = rng.uniform(-0.3, 0.3, (n, 7)).astype(np.float32)
        vobs, vr, vterm, vtrunc, vinfo = vec.step(acts)
        for i, e in enumerate(singles):
            o, r, term, trunc, info = e.step(acts[i])
            np.testing.assert_array_equal(vobs[i], o)
            assert vr[i] == r and vinfo["clearance_ratio"][i] == info["clearance_ratio"]
            if term or trunc:
                return                      # autoreset semantics are tested elsewhere


def test_tiers_draw_what_they_promise():
    def scenarios(env_id, k=40):
        env = gym.make(env_id)
        for seed in range(k):
            env.reset(seed=seed)
            yield env.unwrapped.scenario, env.unwrapped.cfg.vehicle
    counts = {len(sc.entrances) for sc, _ in scenarios("MorphEntranceSequence-v0")}
    assert counts == {2, 3}
    ratios, speeds = [], []
    for sc, v in scenarios("MorphEntranceTight-v0"):
        ratios += [e.clearance_ratio(v) for e in sc.entrances if e.passable(v)]
        speeds.append(sc.start.velocity[0])
    assert ratios and min(ratios) >= 1.03 - 1e-9 and max(ratios) <= 1.35 + 1e-9
    assert min(speeds) >= 0.0 and max(speeds) <= 0.5 and np.std(speeds) > 0.05
    noisy = gym.make("MorphEntranceNoisy-v0")
    a, _ = noisy.reset(seed=0)
    b, _ = gym.make("MorphEntrance-v0").reset(seed=0)
    assert not np.array_equal(a, b) and np.abs(a - b).max() < 0.1     # the same scene, noisy


def _opening(**kw):
    return Entrance.from_dict({"center": [2.0, 0.0, 1.0], "thickness": 0.1, **kw})


def test_clearance_ratio_on_constructed_openings(cfg):
    v = cfg.vehicle
    half_diag = float(np.hypot(0.5 * v.body_width, 0.5 * v.body_height))
    exact = _opening(type="cylinder", radius=half_diag)
    assert exact.clearance_ratio(v) == pytest.approx(1.0) and not exact.passable(v)
    tight = _opening(type="cylinder", radius=0.99 * half_diag)
    assert tight.clearance_ratio(v) == pytest.approx(0.99) and not tight.passable(v)
    wide = _opening(type="cylinder", radius=0.45)
    assert wide.clearance_ratio(v) == pytest.approx(0.45 / half_diag) and wide.passable(v)
    # a rectangle is as tight as its tighter axis
    rect = _opening(type="rectangle", width=0.30, height=0.90)
    assert rect.clearance_ratio(v) == pytest.approx(0.30 / v.body_width)
    flat = _opening(type="rectangle", width=0.90, height=0.16)
    assert flat.clearance_ratio(v) == pytest.approx(0.16 / v.body_height) and flat.passable(v)
    env = gym.make("MorphEntrance-v0", scenario={"start": [0, 0, 1], "goals": [[3, 0, 1]],
                                                 "entrances": [rect.to_dict()]})
    _, info = env.reset(seed=0)
    assert info["clearance_ratio"] == pytest.approx(rect.clearance_ratio(v))
    assert set(info) == set(INFO)


def test_clearance_ratio_ranges_are_checked():
    with pytest.raises(ValueError, match="clearance_ratio"):
        gym.make("MorphEntrance-v0", overrides={"randomization": {"clearance_ratio": [0.9, 1.2]}})


def _episode_digest(env_id: str, seeds=range(6), steps: int = 80) -> str:
    h = hashlib.sha256()
    for seed in seeds:
        env = gym.make(env_id)
        obs, info = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        h.update(obs.tobytes())
        h.update(np.float64(info["clearance"]).tobytes())
        for _ in range(steps):
            obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 7).astype(np.float32))
            h.update(obs.tobytes())
            h.update(np.float64(r).tobytes())
            h.update(env.unwrapped.state.tobytes())
            if term or trunc:
                obs, info = env.reset()
                h.update(obs.tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("env_id", sorted(EPISODE_DIGESTS))
def test_tiers_without_spread_keep_their_episodes(env_id):
    assert _episode_digest(env_id) == EPISODE_DIGESTS[env_id]


def test_noisy_tier_draws_servo_rate_and_lags_per_episode():
    env = gym.make("MorphEntranceNoisy-v0")
    cfg = env.unwrapped.cfg
    nominal = cfg.limits.servo_rate
    rates, taus = [], []
    for seed in range(30):
        env.reset(seed=seed)
        p = env.unwrapped.sim.P[0]
        rates.append(p[P_SERVO])
        taus.append(p[P_TAU_R])
        assert p[P_TAU_P] != p[P_TAU_R]
    rates = np.array(rates)
    assert np.all(np.abs(rates / nominal - 1.0) <= cfg.noise.servo_rate_spread + 1e-12)
    assert rates.std() > 0.03 * nominal and np.all(np.abs(np.array(taus) / 0.5 - 1.0) <= 0.3 + 1e-12)
    # the drawn rate is the one the arms slew at: one step towards the H configuration
    env.reset(seed=5)
    rate, dt = env.unwrapped.sim.P[0, P_SERVO], cfg.sim.dt
    arms0 = env.unwrapped.state[STATE["arms"]]
    a = np.zeros(7, dtype=np.float32)
    a[A_ARMS:A_ARMS + 4] = 1.0
    env.step(a)
    moved = env.unwrapped.state[STATE["arms"]] - arms0
    np.testing.assert_allclose(moved, rate * dt, rtol=1e-12)
    standard = gym.make("MorphEntrance-v0")
    standard.reset(seed=5)
    assert standard.unwrapped.sim.P[0, P_SERVO] == nominal


@pytest.mark.parametrize("value", [-0.1, 1.0, "wide"])
def test_servo_rate_spread_is_validated(value):
    with pytest.raises(ValueError, match="noise.servo_rate_spread"):
        gym.make("MorphEntrance-v0", overrides={"noise": {"servo_rate_spread": value}})
