"""The expert under declared observation noise: the observation filter, the noise margins, the
axis approach, and closed-loop flights of the noisy tier."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import morph_gym  # noqa: F401  (registers the env ids)
from morph_gym.layout import OBS, OBS_DIM
from morph_gym.nmpc import NMPCPolicy, load_nmpc_config, obs_to_problem
from morph_gym.nmpc.estimator import FILTER_KEYS, ObservationFilter
from morph_gym.nmpc.model import NMPC_PARAMS, PS_A, PS_B
from morph_gym.params import load_config

SETTINGS = {"gain_position": 0.2, "gain_velocity": 0.5, "gain_attitude": 0.5, "gain_arms": 0.5,
            "jump": 0.3}


def _obs(rng, std, x=1.0):
    o = np.zeros(OBS_DIM)
    o[OBS["goal_offset"]] = (x + 1.0, 0.1, 0.0)
    o[OBS["entrance_offset"]] = (x, 0.05, -0.02)
    o[OBS["entrance_type"]] = (0.0, 1.0)
    o[OBS["opening_size"]] = (0.40, 0.50)
    o[OBS["wall_thickness"]] = 0.1
    o[OBS["arms"]] = np.pi / 4
    return o + rng.normal(0.0, std, OBS_DIM)


def test_filter_averages_constants_tracks_offsets_and_knows_its_command():
    rng = np.random.default_rng(0)
    f = ObservationFilter(SETTINGS)
    raw, est = [], []
    action = np.full(7, 0.3)
    for k in range(60):            # hovering: the model predicts no displacement
        o = _obs(rng, 0.01)
        e = f.update(o)
        raw.append(o)
        est.append(e)
        f.predict(action, np.zeros(3), np.zeros(3), np.zeros(2), np.full(4, np.pi / 4))
    raw, est = np.array(raw[20:]), np.array(est[20:])
    size = OBS["opening_size"]
    assert np.abs(est[:, size] - (0.40, 0.50)).max() < 0.005 < np.abs(raw[:, size] - (0.40, 0.50)).max()
    ent = OBS["entrance_offset"]
    assert np.std(est[:, ent] - (1.0, 0.05, -0.02)) < 0.5 * np.std(raw[:, ent] - (1.0, 0.05, -0.02))
    assert np.array_equal(est[-1, OBS["last_command"]], action)
    # the vehicle moves 0.1 m along x: the prediction carries the offsets along
    f.predict(action, np.array([0.1, 0.0, 0.0]), np.zeros(3), np.zeros(2), np.full(4, np.pi / 4))
    e = f.update(_obs(rng, 0.0, x=0.9))
    assert abs(e[OBS["entrance_offset"]][0] - 0.9) < 0.01
    # a jump is a new entrance: taken as observed, its constants restart
    f.predict(action, np.zeros(3), np.zeros(3), np.zeros(2), np.full(4, np.pi / 4))
    o = _obs(rng, 0.0, x=2.5)
    o[OBS["opening_size"]] = (0.3, 0.3)
    e = f.update(o)
    assert np.array_equal(e[OBS["entrance_offset"]], o[OBS["entrance_offset"]])
    assert np.array_equal(e[OBS["opening_size"]], o[OBS["opening_size"]])


@pytest.mark.parametrize("key,value", [("gain_position", 0.0), ("gain_arms", 1.5), ("jump", -1)])
def test_filter_settings_are_validated(key, value):
    with pytest.raises(ValueError, match=f"exact.filter.{key}"):
        ObservationFilter({**SETTINGS, key: value})
    with pytest.raises(ValueError, match=f"exact.filter.{key}"):
        load_nmpc_config(exact={"filter": {key: value}})
    with pytest.raises(ValueError, match="missing"):
        ObservationFilter({k: SETTINGS[k] for k in FILTER_KEYS[1:]})


def test_noise_settings_are_validated():
    with pytest.raises(ValueError, match="exact.noise_room"):
        load_nmpc_config(exact={"noise_room": 0.8})          # with margin_room 0.3: over 1
    with pytest.raises(ValueError, match="exact.noise_margin"):
        load_nmpc_config(exact={"noise_margin": -1.0})


def test_margins_grow_with_the_declared_noise_only():
    cfg = load_nmpc_config()
    o = _obs(np.random.default_rng(0), 0.0)
    clean = load_config()
    noisy = load_config(overrides={"noise": {"observation_std": 0.01}})
    _, ps0 = obs_to_problem(o, clean, cfg)
    _, ps1 = obs_to_problem(o, noisy, cfg)
    k = cfg.exact["noise_margin"]
    assert ps0[PS_A] - ps1[PS_A] == pytest.approx(k * 0.01)
    assert ps0[PS_B] - ps1[PS_B] == pytest.approx(k * 0.01)
    # capped by a share of the room: a 2 cm std does not close a tight opening
    tight = o.copy()
    tight[OBS["opening_size"]] = (2 * (0.125 + 0.004), 0.5)
    loud = load_config(overrides={"noise": {"observation_std": 0.02}})
    _, pt0 = obs_to_problem(tight, clean, cfg)
    _, pt1 = obs_to_problem(tight, loud, cfg)
    assert 0.0 < pt0[PS_A] - pt1[PS_A] <= cfg.exact["noise_room"] * 0.004 + 1e-12


def test_axis_approach_aims_at_the_opening_while_it_is_ahead():
    cfg = load_nmpc_config()
    env_cfg = load_config()
    o = _obs(np.random.default_rng(0), 0.0)
    _, ps = obs_to_problem(o, env_cfg, cfg)
    goal = ps[NMPC_PARAMS["goal"]]
    assert goal[0] == pytest.approx(2.0) and np.allclose(goal[1:], (0.05, -0.02))
    _, off = obs_to_problem(o, env_cfg, cfg.replace(exact={"axis_approach": False}))
    assert np.allclose(off[NMPC_PARAMS["goal"]], (2.0, 0.1, 0.0))
    behind = o.copy()
    behind[OBS["entrance_offset"]] = (-0.05, 0.05, -0.02)     # its centre is behind: the goal
    _, pb = obs_to_problem(behind, env_cfg, cfg)
    assert np.allclose(pb[NMPC_PARAMS["goal"]], (2.0, 0.1, 0.0))


def test_filter_only_with_declared_noise():
    assert NMPCPolicy(gym.make("MorphEntrance-v0"), verbose=False).filter is None
    noisy = NMPCPolicy(gym.make("MorphEntranceNoisy-v0"), verbose=False)
    assert isinstance(noisy.filter, ObservationFilter)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [20040, 20063, 20065])
def test_noisy_episodes_that_used_to_collide_pass(seed):
    """Validation episodes where the expert, fed the raw noisy observation, hit the wall."""
    from morph_gym.rollout import rollout

    env = gym.make("MorphEntrance-v0", overrides={"noise": {"observation_std": 0.01,
                                                            "tau_spread": 0.3}})
    r = rollout(env, NMPCPolicy(env, verbose=False), seed)
    assert r.success and not r.collision


def test_a_labeller_keeps_its_warm_start_when_another_policy_acts():
    env = gym.make("MorphEntrance-v0")
    for keep in (False, True):
        pol = NMPCPolicy(env, verbose=False, new_episode_on_command=not keep)
        obs, _ = env.reset(seed=3)
        pol.reset()
        for _ in range(3):
            a, _ = pol.predict(obs)
            obs, *_ = env.step(np.clip(a + 0.2, -1, 1))      # not the expert's action
        assert pol._is_new_episode(obs) is (not keep)
