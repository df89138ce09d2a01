"""The single env: Gymnasium and SB3 checkers, the action contract, seeding, episodes."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import morph_gym  # noqa: F401  (registers the ids)
from morph_gym.core import OBS_DIM, command_to_action
from morph_gym import load_config
from morph_gym.layout import A_PITCH, INFO, OBS


def test_gymnasium_check_env():
    check_env(gym.make("MorphEntrance-v0").unwrapped, skip_render_check=False)


def test_sb3_check_env():
    sb3_check_env(gym.make("MorphEntrance-v0"), warn=True)


def test_make_by_module_path_and_paper_ids():
    env = gym.make("morph_gym:MorphEntrance-v0")
    # the env applies its own time limit (episode_seconds / dt), no TimeLimit wrapper
    assert env.spec.max_episode_steps is None and env.unwrapped.max_episode_steps == 200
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
    assert np.isfinite(env.unwrapped.state).all()
    assert np.allclose(env.unwrapped.state[:3], [0.0, 0.5, 1.0], atol=1e-12)
    assert info["width_front"] == pytest.approx(cfg.vehicle.x_width)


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
    assert set(info) == set(INFO)
    assert obs[OBS["entrance_type"]].tolist() == [0.0, 1.0]               # a rectangle ahead
    assert obs[OBS["opening_size"]] == pytest.approx([0.4, 0.5])
    assert obs[OBS["wall_thickness"]] == pytest.approx([0.1])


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
        (goal_dx, _, goal_dz), (vx, _, vz) = obs[OBS["goal_offset"]], obs[OBS["velocity"]]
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


# -- the info contract, collisions, snapshots, bad input -----------------------------------------

def _structure(info):
    return {k: type(v) for k, v in info.items()}


def test_info_has_one_structure_at_reset_and_every_step():
    """50 episodes of both entrance types: the same keys with the same numpy types at reset and
    at every step (what Minari's DataCollector and torchrl need)."""
    env = gym.make("MorphEntrance-v0")
    seen = None
    kinds = set()
    rng = np.random.default_rng(0)
    for seed in range(50):
        _, info = env.reset(seed=seed)
        kinds.update(e.type for e in env.unwrapped.scenario.entrances)
        seen = seen or _structure(info)
        assert _structure(info) == seen and set(info) == set(INFO)
        assert all(isinstance(v, (np.bool_, np.int64, np.float64)) for v in info.values())
        for _ in range(8):
            _, _, term, trunc, info = env.step(rng.uniform(-1, 1, 7).astype(np.float32))
            assert _structure(info) == seen
            if term or trunc:
                break
    assert kinds == {"cylinder", "rectangle"}
    vec = gym.make_vec("MorphEntrance-v0", num_envs=3, vectorization_mode="vector_entry_point")
    _, vinfo = vec.reset(seed=0)
    _, *_, vinfo2 = vec.step(np.zeros((3, 7), np.float32))
    assert set(vinfo) == set(vinfo2) == set(INFO) | {"_" + k for k in INFO}
    assert vec.autoreset_mode == vec.metadata["autoreset_mode"]


def test_reward_terms_sum_to_the_reward():
    env = gym.make("MorphEntrance-v0")
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    terms = [k for k in INFO if k.startswith("reward_")]
    assert len(terms) == 8
    for _ in range(60):
        _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 7).astype(np.float32))
        assert sum(info[k] for k in terms) == pytest.approx(r, abs=1e-12)
        if term or trunc:
            assert info["reward_collision"] == (-10.0 if info["failed"] else 0.0)
            break


_GRAZE = {"start": {"position": [0.0, 0.0, 1.5]}, "goals": [[3.0, 0.0, 1.5]],
          "entrances": [{"type": "rectangle", "center": [1.5, 0.3, 1.5], "width": 0.5,
                         "height": 0.6, "thickness": 0.1}]}


def _fly_straight(env):
    env.reset(seed=0)
    a = np.zeros(7, np.float32)
    a[A_PITCH] = 0.5                   # nose down: accelerate along +x through the wall
    out = []
    for _ in range(60):
        _, _, term, trunc, info = env.step(a)
        out.append(info)
        if term or trunc:
            break
    return out


def test_terminate_on_collision_off_flies_on_through_contacts():
    stop = _fly_straight(gym.make("MorphEntrance-v0", scenario=_GRAZE))
    assert stop[-1]["collision"] and stop[-1]["failed"] and stop[-1]["cost"] == 1.0
    fly = _fly_straight(gym.make("MorphEntrance-v0", scenario=_GRAZE,
                                 overrides={"sim": {"terminate_on_collision": False}}))
    hits = [i for i in fly if i["collision"]]
    assert len(fly) > len(stop) and len(hits) >= 1
    assert all(i["cost"] == float(i["collision"]) for i in fly)
    assert fly[-1]["entrances_passed"] == 1          # the entrance still counts after contact
    assert not any(i["is_success"] for i in fly)     # success needs a contact-free episode


def test_snapshot_restore_continues_identically():
    env = gym.make("MorphEntrance-v0", overrides={"noise": {"observation_std": 0.01}}).unwrapped
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    acts = rng.uniform(-0.3, 0.3, (30, 7)).astype(np.float32)
    for a in acts[:10]:
        env.step(a)
    snap = env.snapshot()
    first = [env.step(a) for a in acts[10:]]
    twin = gym.make("MorphEntrance-v0", overrides={"noise": {"observation_std": 0.01}}).unwrapped
    twin.reset(seed=99)
    twin.restore(snap)
    second = [twin.step(a) for a in acts[10:]]
    for (o1, r1, t1, u1, i1), (o2, r2, t2, u2, i2) in zip(first, second):
        assert np.array_equal(o1, o2) and r1 == r2 and (t1, u1) == (t2, u2) and i1 == i2
    with pytest.raises(ValueError, match="snapshot: missing"):
        twin.restore({"sim": snap["sim"]})


def test_failed_reset_leaves_the_env_needing_reset():
    env = gym.make("MorphEntrance-v0").unwrapped
    env.reset(seed=0)
    before = env.state
    # in front of the wall, but the arms reach into it: only the placed vehicle shows it
    inside = {"start": {"position": [1.9, 0.6, 1.0]}, "goals": [[3.0, 0.0, 1.0]],
              "entrances": [{"type": "cylinder", "center": [2.0, 0.0, 1.0], "radius": 0.2,
                             "thickness": 0.1}]}
    with pytest.raises(ValueError, match="start.position"):
        env.reset(seed=1, options={"scenario": inside})
    assert np.array_equal(env.state, before)              # the simulator is as it was
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(7, np.float32))
    vec = gym.make_vec("MorphEntrance-v0", num_envs=2, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    rows = vec.unwrapped.sim.S.copy()
    with pytest.raises(ValueError, match="start.position"):
        vec.reset(seed=0, options={"scenario": inside})
    assert np.array_equal(vec.unwrapped.sim.S[1], rows[1])


@pytest.mark.parametrize("action, match", [
    (np.zeros((1, 7)), "shape"),
    ([np.inf] + [0] * 6, "NaN or inf"),
    (np.ones(7, dtype=bool), "real numbers"),
    (np.ones(7, dtype=complex), "real numbers"),
    (["0.1"] * 7, "real numbers"),
    (np.zeros(6), "shape"),
    (np.full(7, np.nan), "NaN"),
])
def test_bad_actions_raise(action, match):
    env = gym.make("MorphEntrance-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize("seed", [1.5, True, "3", -1])
def test_bad_seeds_raise(seed):
    with pytest.raises(ValueError, match="seed"):
        gym.make("MorphEntrance-v0").unwrapped.reset(seed=seed)


def test_bad_constructor_arguments_raise():
    with pytest.raises(ValueError, match="max_entrances"):
        gym.make("MorphEntrance-v0", max_entrances="4")
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec("MorphEntrance-v0", num_envs=2.7, vectorization_mode="vector_entry_point")
    vec = gym.make_vec("MorphEntrance-v0", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(RuntimeError, match="before reset"):
        vec.step(np.zeros((2, 7), np.float32))


def test_nonsense_scenarios_and_configs_raise(tmp_path):
    far = {"start": [0, 0, 1], "goals": [[1e9, 0, 1]], "entrances": []}
    with pytest.raises(ValueError, match=r"goals\[0\].*flight box"):
        gym.make("MorphEntrance-v0", scenario=far)
    low = {"start": [0, 0, 1], "goals": [[3, 0, -0.5]], "entrances": []}
    with pytest.raises(ValueError, match=r"goals\[0\]"):
        gym.make_vec("MorphEntrance-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     scenario=low)
    with pytest.raises(ValueError, match=r"randomization\.start_height"):
        gym.make("MorphEntrance-v0", overrides={"randomization": {"start_height": [-1.0, 0.5]}})
    with pytest.raises(ValueError, match=r"sim\.dt.*number"):
        gym.make("MorphEntrance-v0", overrides={"sim": {"dt": "0.05"}})
    bad = tmp_path / "bad.yaml"
    bad.write_text("start: [0, 0\n")
    with pytest.raises(ValueError, match=r"bad\.yaml"):
        gym.make("MorphEntrance-v0", scenario=str(bad))
    blob = tmp_path / "blob.json"
    blob.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ValueError, match=r"blob\.json"):
        gym.make("MorphEntrance-v0", scenario=str(blob))


def _fly_two_gates(rule: str):
    """A hand-written controller flies two centred wide gates in a row; the per-step goal index,
    entrances passed, distance to goal 1 and the observed entrance offset along x."""
    sc = {"start": [0, 0, 1], "goals": [[2.5, 0, 1], [4.5, 0, 1]],
          "entrances": [{"type": "cylinder", "center": [1.5, 0, 1], "radius": 0.3,
                         "thickness": 0.1},
                        {"type": "cylinder", "center": [3.5, 0, 1], "radius": 0.3,
                         "thickness": 0.1}]}
    env = gym.make("MorphEntrance-v0", scenario=sc, overrides={"sim": {
        "goal_sequencing": rule, "episode_seconds": 20.0}})
    obs, info = env.reset(seed=0)
    goal1 = np.array(sc["goals"][0])
    rows = []
    for _ in range(400):
        (goal_dx, _, goal_dz), (vx, _, vz) = obs[OBS["goal_offset"]], obs[OBS["velocity"]]
        pitch = np.clip(0.5 * goal_dx - 1.2 * vx, -1, 1)
        thrust = np.clip(0.5 * goal_dz - 0.5 * vz, -1, 1)
        obs, r, term, trunc, info = env.step(np.array([thrust, 0, pitch, 1, 1, 1, 1], np.float32))
        rows.append((info["goal_index"], info["entrances_passed"],
                     float(np.linalg.norm(env.unwrapped.position - goal1)),
                     float(obs[OBS["entrance_offset"]][0])))
        if term or trunc:
            break
    return rows, info, env.unwrapped.cfg


def test_goal_sequencing_entrance_rule_retires_a_goal_with_its_entrance():
    rows, info, cfg = _fly_two_gates("entrance")
    assert load_config().sim.goal_sequencing == "entrance"      # MorphEntrance-v0's rule
    assert all(g == min(k, 1) for g, k, _, _ in rows)           # goal k once k are passed
    first = next(i for i, (_, k, _, _) in enumerate(rows) if k == 1)
    assert rows[first][2] > cfg.sim.goal_tolerance              # goal 1 not reached yet
    assert rows[first][3] > 0.0                                 # entrance 2 is observed
    assert info["is_success"]


def test_goal_sequencing_goal_rule_keeps_goal_1_until_it_is_reached():
    rows, info, cfg = _fly_two_gates("goal")
    assert gym.make("MorphEntrancePaper-v0").unwrapped.cfg.sim.goal_sequencing == "goal"
    switch = next(i for i, (g, _, _, _) in enumerate(rows) if g == 1)
    passed = next(i for i, (_, k, _, _) in enumerate(rows) if k == 1)
    assert passed < switch                                      # goal 1 outlives entrance 1
    assert rows[switch][2] <= cfg.sim.goal_tolerance < rows[switch - 1][2]
    # on the way back to goal 1 no entrance is ahead; entrance 2 appears with goal 2
    assert all(off == 0.0 for _, _, _, off in rows[passed:switch])
    assert rows[switch][3] > 0.0
    assert info["is_success"] and info["entrances_passed"] == 2


def test_goal_sequencing_is_validated():
    with pytest.raises(ValueError, match=r"sim\.goal_sequencing"):
        load_config(overrides={"sim": {"goal_sequencing": "entrances"}})
