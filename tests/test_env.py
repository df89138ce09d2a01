"""The single env: Gymnasium and SB3 checkers, the action contract, seeding, episodes."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.core import OBS_DIM, command_to_action


def test_gymnasium_check_env():
    check_env(gym.make("MorphEntrance-v0").unwrapped, skip_render_check=False)


def test_sb3_check_env():
    sb3_check_env(gym.make("MorphEntrance-v0"), warn=True)


def test_make_by_module_path_and_paper_ids():
    assert gym.make("morph_gym:MorphEntrance-v0").spec.max_episode_steps == 200
    for name in ("spherical", "rectangular", "impassable", "impassable-1", "impassable-2",
                 "impassable-3"):
        env = gym.make("MorphEntrancePaper-v0", scenario=name)
        obs, info = env.reset(seed=0)
        assert obs.shape == (OBS_DIM,) and env.unwrapped.scenario.name.startswith(name)


def test_zero_action_is_hover_level_x(cfg):
    env = gym.make("MorphEntrancePaper-v0", scenario="spherical")
    obs0, _ = env.reset(seed=0)
    for _ in range(50):
        obs, r, term, trunc, info = env.step(np.zeros(7, np.float32))
    assert np.array_equal(env.unwrapped.state, env.unwrapped.state)  # no NaN
    assert np.allclose(env.unwrapped.state[:3], [0.0, 0.5, 1.0], atol=1e-12)
    assert info["width_front"] == pytest.approx(cfg.vehicle.x_width)


@pytest.mark.parametrize("bad", [np.zeros(6), np.zeros((1, 7)), [np.nan] * 7, [np.inf] + [0] * 6])
def test_bad_actions_raise(bad):
    env = gym.make("MorphEntrance-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)


def test_step_after_termination_raises():
    env = gym.make("MorphEntrancePaper-v0", scenario="spherical").unwrapped
    env.reset(seed=0)
    a = np.zeros(7)
    a[0] = -1.0                             # cut the thrust: it hits the ground
    term = False
    for _ in range(200):
        _, r, term, _, info = env.step(a)
        if term:
            break
    assert term and info["ground_contact"] and not info["is_success"]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(a)


def test_same_seed_same_actions_identical_trajectories():
    def run(seed):
        env = gym.make("MorphEntrance-v0")
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(300):
            obs, r, term, trunc, _ = env.step(env.action_space.sample())
            out.append(np.append(obs, r))
            if term or trunc:
                out.append(env.reset()[0])
        return np.concatenate(out)
    assert np.array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_reset_options_scenario_and_info_keys():
    env = gym.make("MorphEntrance-v0")
    obs, info = env.reset(seed=0, options={"scenario": "rectangular"})
    assert env.unwrapped.scenario.name == "rectangular"
    for key in ("is_success", "collision", "passable", "entrances_passed", "clearance",
                "width_front", "width_rear", "distance_to_goal", "scenario"):
        assert key in info
    assert obs[15:17].tolist() == [0.0, 1.0]               # a rectangle ahead
    assert obs[17:20] == pytest.approx([0.4, 0.5, 0.1])


def test_scripted_pass_through_wide_entrance(cfg):
    """A hand-written controller (fold to H, fly straight) passes a centred wide opening and
    reaches the goal: passing, goal switching, success and time-limit are wired up."""
    sc = {"start": [0, 0, 1], "goals": [[3.0, 0, 1]],
          "entrances": [{"type": "cylinder", "center": [1.5, 0, 1], "radius": 0.3,
                         "thickness": 0.1}]}
    env = gym.make("MorphEntrance-v0", scenario=sc)
    obs, info = env.reset(seed=0)
    total, passed_at = 0.0, None
    for t in range(200):
        goal_dx, goal_dz, vx, vz = obs[0], obs[2], obs[3], obs[5]
        pitch = np.clip(0.5 * goal_dx - 1.2 * vx, -1, 1)
        thrust = np.clip(0.5 * goal_dz - 0.5 * vz, -1, 1)
        a = np.array([thrust, 0, pitch, 1, 1, 1, 1], np.float32)
        obs, r, term, trunc, info = env.step(a)
        total += r
        if info["entrances_passed"] and passed_at is None:
            passed_at = t
        if term or trunc:
            break
    assert not info["collision"] and passed_at is not None
    assert info["is_success"] and term and info["distance_to_goal"] <= cfg.sim.goal_tolerance
    assert total > 0


def test_fast_crossing_in_env_is_a_collision():
    """15 m/s at a 2 cm wall whose hole is elsewhere: terminated with a collision."""
    sc = {"start": {"position": [0, 0, 1], "velocity": [15.0, 0, 0]}, "goals": [[5.0, 2.0, 1]],
          "entrances": [{"type": "cylinder", "center": [0.9, 2.0, 1], "radius": 0.3,
                         "thickness": 0.02}]}
    env = gym.make("MorphEntrance-v0", scenario=sc)
    env.reset(seed=0)
    for _ in range(5):
        _, _, term, _, info = env.step(np.zeros(7))
        if term:
            break
    assert term and info["collision"] and info["clearance"] < 0


def test_impassable_hold_is_success():
    env = gym.make("MorphEntrancePaper-v0", scenario="impassable-1")
    obs, info = env.reset(seed=0)
    assert not info["passable"]
    for _ in range(210):
        obs, r, term, trunc, info = env.step(np.zeros(7))   # hover in front: a safe stop
        if term or trunc:
            break
    assert trunc and info["is_success"] and info["held"]


def test_observation_noise_and_tau_randomisation_change_with_seed():
    kw = {"overrides": {"noise": {"observation_std": 0.01, "tau_spread": 0.2}}}
    env = gym.make("MorphEntrance-v0", **kw)
    o1, _ = env.reset(seed=1)
    o2, _ = env.reset(seed=1)
    assert np.array_equal(o1, o2)
    clean = gym.make("MorphEntrance-v0")
    c1, _ = clean.reset(seed=1)
    assert not np.array_equal(o1, c1)
    taus = env.unwrapped.sim.P[0, 4:6]
    assert np.all(np.abs(taus - 0.5) <= 0.1) and not np.allclose(taus, 0.5)


def test_command_round_trip(cfg):
    from morph_gym.core import action_to_command
    a = np.array([0.3, -0.5, 1.0, -1, 0, 0.5, 1])
    assert np.allclose(command_to_action(action_to_command(a, cfg), cfg), a)
    u = action_to_command(np.zeros(7), cfg)
    assert u[0] == cfg.vehicle.gravity and np.allclose(u[3:], np.pi / 4)
