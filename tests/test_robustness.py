"""Bad input is refused with a ValueError naming the field, and a refused call changes nothing:
snapshots and start states, resets, reset options, curriculum and config bounds, scenarios and
polygon openings."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import morph_gym  # noqa: F401
from morph_gym.core import Simulator
from morph_gym.entrances import PAPER_SCENARIOS, Entrance, Scenario, resolve_scenario
from morph_gym.env import MorphEntranceEnv
from morph_gym.layout import OBS
from morph_gym.polygon import wall_frame
from morph_gym.params import load_config
from morph_gym.vector_env import MorphEntranceVectorEnv

# in front of the wall, but the arms reach into it: only the placed vehicle shows it
IN_COLLISION = {"start": {"position": [1.9, 0.6, 1.0]}, "goals": [[3.0, 0.0, 1.0]],
                "entrances": [{"type": "cylinder", "center": [2.0, 0.0, 1.0], "radius": 0.2,
                               "thickness": 0.1}]}


def sim_arrays(sim: Simulator) -> dict[str, np.ndarray]:
    return {k: getattr(sim, k).copy() for k in Simulator.STATE_ARRAYS}


def assert_unchanged(sim: Simulator, before: dict[str, np.ndarray]) -> None:
    for k, v in before.items():
        np.testing.assert_array_equal(getattr(sim, k), v, err_msg=k)


@pytest.fixture(scope="module")
def flying():
    env = MorphEntranceEnv()
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(7, np.float32))
    return env


# --- restore() and set_start_states() check what they are given ---------------------------------
@pytest.mark.parametrize("key, value, match", [
    ("goal_idx", np.array(10**9), r"snapshot\['sim'\]\['goal_idx'\]: 1000000000 is outside 0\.\.3"),
    ("n_ent", np.array(10**7), r"snapshot\['sim'\]\['n_ent'\]: 10000000 is outside 0\.\.4"),
    ("n_ent", np.array(99), r"snapshot\['sim'\]\['n_ent'\]: 99 is outside 0\.\.4"),
    ("n_ent", np.array(-1), r"\['n_ent'\]: -1 is outside"),
    ("n_goal", np.array(0), r"\['n_goal'\]: 0 is outside 1\.\.4"),
    ("n_goal", np.array(5), r"\['n_goal'\]: 5 is outside 1\.\.4"),
    ("ent_idx", np.array(7), r"\['ent_idx'\]: 7 is outside 0\.\.4"),
    ("n_contact", np.array(-3), r"\['n_contact'\]: -3 is negative"),
    ("goal_idx", np.array(1.5), r"\['goal_idx'\]: expected integers"),
    ("goal_idx", np.array("0"), r"\['goal_idx'\]: expected numbers"),
    ("active", np.array(3), r"\['active'\]: expected booleans"),
    ("S", np.full(12, np.nan), r"\['S'\]: must be finite"),
    ("obs", np.zeros(5), r"\['obs'\]: shape"),
    ("goals", np.full((4, 3), np.inf), r"\['goals'\]: the goals must be finite"),
    ("P", np.zeros(14), r"\['P'\]: not this env's vehicle parameters"),
    ("config_hash", np.array(12345), r"\['config_hash'\]: 12345 is not this env's config"),
])
def test_restore_refuses_bad_arrays_and_changes_nothing(flying, key, value, match):
    snap = flying.snapshot()
    snap["sim"] = {**snap["sim"], key: value}
    before = sim_arrays(flying.sim)
    steps = flying._steps
    with pytest.raises(ValueError, match=match):
        flying.restore(snap)
    assert_unchanged(flying.sim, before)
    assert flying._steps == steps


def test_restore_checks_the_counts_against_the_scenario(flying):
    snap = flying.snapshot()
    n_ent, n_goal = int(snap["sim"]["n_ent"]), int(snap["sim"]["n_goal"])
    bad = {**snap, "sim": {**snap["sim"], "goal_idx": np.array(n_goal)}}
    with pytest.raises(ValueError, match=rf"\['goal_idx'\]: {n_goal} is outside 0\.\.{n_goal - 1}"):
        flying.restore(bad)
    if n_ent < 4:
        bad = {**snap, "sim": {**snap["sim"], "ent_idx": np.array(n_ent + 1)}}
        with pytest.raises(ValueError, match=rf"\['ent_idx'\]: {n_ent + 1} is outside 0\.\.{n_ent}"):
            flying.restore(bad)
    # an entrance row no scenario has: a vertex count on a cylinder, a type code 7
    ents = snap["sim"]["ents"].copy()
    ents[0, 0] = 7.0
    with pytest.raises(ValueError, match=r"\['ents'\]"):
        flying.restore({**snap, "sim": {**snap["sim"], "ents": ents}})
    flying.restore(snap)                                   # the real one still restores
    flying.step(np.zeros(7, np.float32))


@pytest.mark.parametrize("key, value, match", [
    ("steps", -1, r"snapshot\['steps'\]"),
    ("steps", 2.5, r"snapshot\['steps'\]"),
    ("needs_reset", "no", r"snapshot\['needs_reset'\]"),
    ("path", [[0.0, np.nan, 1.0]], r"snapshot\['path'\]\[0\]"),
    ("rng", {"bit_generator": "MT19937"}, r"snapshot\['rng'\]"),
    ("config", "x", r"snapshot\['config'\]"),
])
def test_restore_refuses_bad_env_fields_before_writing(flying, key, value, match):
    snap = flying.snapshot()
    target = MorphEntranceEnv()
    target.reset(seed=9)
    before = sim_arrays(target.sim)
    rng = target.np_random.bit_generator.state
    with pytest.raises(ValueError, match=match):
        target.restore({**snap, key: value})
    assert_unchanged(target.sim, before)
    assert target.np_random.bit_generator.state == rng


def test_a_snapshot_of_another_config_is_refused_and_changes_nothing():
    env = MorphEntranceEnv()
    env.reset(seed=1)
    before = sim_arrays(env.sim)
    rng = env.np_random.bit_generator.state
    irregular = MorphEntranceEnv(config="irregular")
    irregular.reset(seed=1)
    with pytest.raises(ValueError, match="another config"):
        env.restore(irregular.snapshot())
    fine_dt = MorphEntranceEnv(overrides={"sim": {"dt": 0.025}})
    fine_dt.reset(seed=1)
    snap = fine_dt.snapshot()
    assert "config" in snap and "config_hash" in snap["sim"]
    with pytest.raises(ValueError, match=r"snapshot\['config'\].*another config"):
        env.restore(snap)
    with pytest.raises(ValueError, match=r"snapshot\['config_hash'\].*another config"):
        env.sim.restore(0, fine_dt.sim.snapshot(0))
    assert_unchanged(env.sim, before)
    assert env.np_random.bit_generator.state == rng
    # the curriculum knob is not part of it: a snapshot restores across set_difficulty
    snap = env.snapshot()
    env.set_difficulty(0.3)
    env.restore(snap)


def pool_of(env: MorphEntranceVectorEnv, n: int = 8) -> dict[str, np.ndarray]:
    env.reset(seed=1)
    snaps = []
    for _ in range(n):
        snaps.append(env.sim.snapshot(0))
        env.step(np.zeros((env.num_envs, 7)))
    pool = {k: np.stack([s[k] for s in snaps]) for k in snaps[0]}
    pool["steps"] = np.arange(n)
    return pool


def test_set_start_states_checks_every_row_before_storing():
    env = MorphEntranceVectorEnv(2)
    pool = pool_of(MorphEntranceVectorEnv(1))
    env.set_start_states(pool, 1.0)
    kept = env._start_states
    for key, value, match in (
            ("goal_idx", 10**9, r"start states\['goal_idx'\]\[3\]: 1000000000 is outside 0\.\.3"),
            ("n_ent", 10**7, r"start states\['n_ent'\]\[3\]: 10000000 is outside 0\.\.4"),
            ("n_ent", 99, r"start states\['n_ent'\]\[3\]: 99 is outside"),
            ("n_goal", 0, r"start states\['n_goal'\]\[3\]"),
            ("config_hash", 1, r"start states\['config_hash'\]\[3\].*another config")):
        bad = {k: v.copy() for k, v in pool.items()}
        bad[key][3] = value
        with pytest.raises(ValueError, match=match):
            env.set_start_states(bad, 1.0)
        assert env._start_states is kept                    # the previous pool stays
    bad = {k: v.copy() for k, v in pool.items()}
    bad["S"][2, 0] = np.nan
    with pytest.raises(ValueError, match=r"start states\['S'\]: must be finite"):
        env.set_start_states(bad, 1.0)
    with pytest.raises(ValueError, match=r"start states\['steps'\]\[1\]"):
        env.set_start_states({**pool, "steps": np.array([0, -1, 2, 3, 4, 5, 6, 7])}, 1.0)
    with pytest.raises(ValueError, match="probability"):
        env.set_start_states(pool, "half")
    assert env._start_states is kept
    # a pool of another config (dt) is refused; one recorded without config_hash is checked by
    # the rest (here: it is this config's and loads)
    with pytest.raises(ValueError, match="another config"):
        env.set_start_states(pool_of(MorphEntranceVectorEnv(1, overrides={"sim": {"dt": 0.025}})))
    env.set_start_states({k: v for k, v in pool.items() if k != "config_hash"}, 1.0)
    env.reset(seed=0)
    env.step(np.zeros((2, 7)))


# --- a failed reset changes nothing ---------------------------------------------------------------
def test_a_failed_reset_keeps_the_generator_and_the_state():
    env = MorphEntranceEnv()
    env.reset(seed=0)
    env.step(np.zeros(7, np.float32))
    rng = env.np_random.bit_generator.state
    before = sim_arrays(env.sim)
    for kwargs, match in (({"seed": 123, "options": {"scenario": IN_COLLISION}}, "start.position"),
                          ({"options": {"scenario": IN_COLLISION}}, "start.position"),
                          ({"seed": 5, "options": {"scenari": "spherical"}}, r"options\.scenari"),
                          ({"seed": 5, "options": {"scenario": "nowhere"}}, "scenario")):
        with pytest.raises(ValueError, match=match):
            env.reset(**kwargs)
        assert env.np_random.bit_generator.state == rng
        assert_unchanged(env.sim, before)
    # a fixed scenario that cannot start: the first reset fails and seeds nothing
    stuck = MorphEntranceEnv(scenario=IN_COLLISION)
    with pytest.raises(ValueError, match="start.position"):
        stuck.reset(seed=3)
    assert stuck._np_random is None


def test_a_failed_vector_reset_keeps_the_generators_and_the_state():
    vec = MorphEntranceVectorEnv(3)
    vec.reset(seed=0)
    vec.step(np.zeros((3, 7)))
    gens = list(vec.np_random_generators)
    states = [g.bit_generator.state for g in gens]
    before = sim_arrays(vec.sim)
    steps = vec._steps.copy()
    for kwargs, match in (({"seed": 7, "options": {"scenario": IN_COLLISION}}, "start.position"),
                          ({"options": {"scenario": IN_COLLISION}}, "start.position"),
                          ({"seed": 7, "options": {"scenario": IN_COLLISION,
                                                   "reset_mask": np.array([False, True, True])}},
                           "start.position"),
                          ({"seed": 7, "options": {"reset_masks": None}}, r"options\.reset_masks"),
                          ({"seed": 7, "options": {"reset_mask": ["a", "b", "c"]}}, "reset_mask")):
        with pytest.raises(ValueError, match=match):
            vec.reset(**kwargs)
        assert all(a is b for a, b in zip(vec.np_random_generators, gens))
        assert [g.bit_generator.state for g in gens] == states
        assert_unchanged(vec.sim, before)
        np.testing.assert_array_equal(vec._steps, steps)


# --- silent acceptance ----------------------------------------------------------------------------
@pytest.mark.parametrize("mask", [["a", "b"], [np.nan, 1.0], [1, 0], np.array([0.0, 1.0]),
                                  np.array([[True, False]]), [True]])
def test_reset_mask_must_be_booleans_of_the_batch_shape(mask):
    vec = MorphEntranceVectorEnv(2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": mask})
    vec.reset(options={"reset_mask": [False, True]})
    vec.reset(options={"reset_mask": np.array([True, False])})


def test_misspelt_reset_options_are_refused():
    env = MorphEntranceEnv()
    with pytest.raises(ValueError, match=r"options\.scenari: unknown reset option.*'scenario'"):
        env.reset(seed=0, options={"scenari": "spherical"})
    env.reset(seed=0, options={"scenario": "spherical"})
    env.reset(seed=0, options={})
    vec = MorphEntranceVectorEnv(2)
    with pytest.raises(ValueError, match=r"options\.scenari: .*'reset_mask'"):
        vec.reset(seed=0, options={"scenari": "spherical"})
    vec.reset(seed=0, options={"scenario": "spherical", "reset_mask": None})


@pytest.mark.parametrize("value", ["hard", float("nan"), float("inf"), -0.1, 1.5, None, True])
def test_set_difficulty_names_the_field(value):
    for env in (MorphEntranceEnv(), MorphEntranceVectorEnv(2)):
        cfg = env.cfg
        with pytest.raises(ValueError, match=r"^difficulty: "):
            env.set_difficulty(value)
        assert env.cfg == cfg and env.sim.cfg == cfg
    env.set_difficulty(0.25)
    assert env.cfg.randomization.difficulty == 0.25


def test_config_bounds_on_start_speed_and_observation_noise():
    with pytest.raises(ValueError, match=r"randomization\.start_speed: upper bound 1000000\.0"):
        load_config(None, {"randomization": {"start_speed": [0.0, 1e6]}})
    with pytest.raises(ValueError, match=r"randomization\.start_speed"):
        load_config(None, {"randomization": {"start_speed": [0.0, 10.5]}})
    with pytest.raises(ValueError, match=r"noise\.observation_std: 1e\+30 exceeds"):
        load_config(None, {"noise": {"observation_std": 1e30}})
    assert load_config(None, {"randomization": {"start_speed": [0.0, 10.0]},
                              "noise": {"observation_std": 1.0}})
    for name in ("default", "tight", "noisy", "paper", "sequence", "irregular", "depth"):
        load_config(name)


def test_a_goal_must_lie_behind_its_own_wall():
    wall = {"type": "cylinder", "center": [2.0, 0.0, 1.0], "radius": 0.3, "thickness": 0.1}
    with pytest.raises(ValueError, match=r"goals\[0\]: .*in front of the wall of entrances\[0\]"):
        Scenario.from_dict({"start": [0.0, 0.0, 1.0], "goals": [[1.0, 0.0, 1.0], [4.0, 0.0, 1.0]],
                            "entrances": [wall]})
    turned = {**wall, "orientation": {"yaw": 0.5}}
    with pytest.raises(ValueError, match=r"goals\[0\]: .*in front"):
        Scenario.from_dict({"start": [0.0, 0.0, 1.0], "goals": [[1.5, 0.0, 1.0]],
                            "entrances": [turned]})
    second = {**wall, "center": [4.0, 0.0, 1.0]}
    with pytest.raises(ValueError, match=r"goals\[1\]: .*entrances\[1\]"):
        Scenario.from_dict({"start": [0.0, 0.0, 1.0], "goals": [[3.0, 0.0, 1.0], [3.5, 0.0, 1.0]],
                            "entrances": [wall, second]})
    env = MorphEntranceEnv()
    with pytest.raises(ValueError, match=r"goals\[0\]"):
        env.reset(options={"scenario": {"start": [0.0, 0.0, 1.0], "goals": [[1.0, 0.0, 1.0]],
                                        "entrances": [wall]}})
    for name in PAPER_SCENARIOS:
        resolve_scenario(name)


def test_null_orientation_is_no_rotation():
    base = {"type": "rectangle", "center": [2.0, 0.0, 1.0], "width": 0.4, "height": 0.3}
    plain = Entrance.from_dict(base)
    assert Entrance.from_dict({**base, "orientation": None}) == plain
    assert Entrance.from_dict({**base, "orientation": {}}) == plain
    assert not Entrance.from_dict({**base, "orientation": None}).general


# --- polygon openings -----------------------------------------------------------------------------
def polygon_scenario(vertices, center=(2.0, 0.0, 1.0)):
    return {"start": [0.0, 0.0, 1.0], "goals": [[3.0, 0.0, 1.0]],
            "entrances": [{"type": "polygon", "center": list(center), "vertices": vertices}]}


@pytest.mark.parametrize("vertices, match", [
    ([[-1e-6, -1e-6], [1e-6, -1e-6], [0.0, 1e-6]], r"area .* below 1e-06 m\^2"),
    ([[-1e155, -1e155], [1e155, -1e155], [0.0, 1e155]], r"vertices\[0\]: .*farther than 10"),
    ([[-0.3, -0.2], [10.5, -0.2], [0.0, 0.3]], r"vertices\[1\]: .*farther than 10"),
])
def test_bad_polygon_openings_name_the_vertices(vertices, match):
    with pytest.raises(ValueError, match=r"entrances\[0\]\.vertices") as err:
        Scenario.from_dict(polygon_scenario(vertices))
    assert err.match(match)


@pytest.mark.parametrize("orientation", [{}, {"yaw": 0.3, "roll": 0.7}])
def test_polygon_openings_are_described_by_their_bounding_box(orientation):
    """A polygon given about a point off its own centre (a 0.4 m square 0.5 m beside it, or
    one wholly to the side) is the same opening in the world, re-expressed about its bounding
    box's centre: its size is 0.4 m, not twice its farthest vertex."""
    frame = np.empty((3, 3))
    wall_frame(*[orientation.get(k, 0.0) for k in ("yaw", "pitch", "roll")], frame)
    for shift in ((0.5, 0.0), (1.1, 1.1), (-0.05, 0.02)):
        sq = [[shift[0] + y, shift[1] + z] for y, z in
              ([-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2])]
        given = {"type": "polygon", "center": [2.0, 0.0, 1.0], "vertices": sq,
                 "orientation": orientation}
        e = Entrance.from_dict(given)
        assert e.opening_width == pytest.approx(0.4) and e.opening_height == pytest.approx(0.4)
        want = np.array([2.0, 0.0, 1.0]) + shift[0] * frame[:, 1] + shift[1] * frame[:, 2]
        np.testing.assert_allclose(e.center, want, atol=1e-12)
        def world(ent):
            pts = np.asarray(ent.vertices)
            return np.asarray(ent.center) + pts[:, :1] * frame[:, 1] + pts[:, 1:] * frame[:, 2]
        np.testing.assert_allclose(world(e), world(Entrance.from_dict({**given, "vertices": [
            [y - shift[0], z - shift[1]] for y, z in sq], "center": list(want)})), atol=1e-12)
        assert Entrance.from_dict(e.to_dict()) == e           # a fixed point
    env = gym.make("MorphEntrance-v0", scenario={
        "start": [0.0, 0.5, 1.0], "goals": [[4.0, 0.5, 1.0]],
        "entrances": [{"type": "polygon", "center": [2.0, 0.0, 1.0], "thickness": 0.1,
                       "vertices": [[0.3, -0.2], [0.7, -0.2], [0.7, 0.2], [0.3, 0.2]]}]})
    obs, _ = env.reset(seed=0)
    off = obs[OBS["entrance_offset"]]
    assert off[1] == pytest.approx(0.0, abs=1e-6)           # straight ahead: the real opening
    assert obs[OBS["opening_size"]][0] == pytest.approx(0.4, abs=1e-6)


def test_entrance_centres_are_bounded():
    square = [[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]]
    for center in ((1e155, 0.0, 1.0), (2.0, -2e3, 1.0)):
        with pytest.raises(ValueError, match=r"entrances\[0\]\.center: .*farther than 1000 m"):
            Scenario.from_dict(polygon_scenario(square, center))
    with pytest.raises(ValueError, match=r"entrance\.center"):
        Entrance.from_dict({"type": "cylinder", "center": [0.0, 1e155, 1.0], "radius": 0.3})


def test_centred_polygons_still_load():
    # the module docstring's L (its reflex corner at the centre) and an offset-free square
    el = [[-0.3, -0.2], [0.3, -0.2], [0.3, 0.0], [0.0, 0.0], [0.0, 0.3], [-0.3, 0.3]]
    sc = Scenario.from_dict(polygon_scenario(el))
    assert sc.entrances[0].opening_width == pytest.approx(0.6)
    tiny = [[-1e-3, -1e-3], [1e-3, -1e-3], [0.0, 1e-3]]          # 2e-6 m^2: small, not degenerate
    Scenario.from_dict(polygon_scenario(tiny))
    # what the irregular sampler draws rebuilds and restores
    vec = MorphEntranceVectorEnv(32, config="irregular")
    vec.reset(seed=0)
    for i in range(32):
        vec.sim.scenario(i)
        vec.sim.restore(i, vec.sim.snapshot(i))


@pytest.mark.parametrize("entrance, field", [
    ({"type": "cylinder", "center": [2.0, 0.0, 1.0], "radius": 1e155}, "radius"),
    ({"type": "rectangle", "center": [2.0, 0.0, 1.0], "width": 0.5, "height": 1e30}, "height"),
])
def test_openings_at_absurd_scales_are_refused(entrance, field):
    from morph_gym.entrances import Entrance

    with pytest.raises(ValueError, match=f"entrance.{field}: at most"):
        Entrance.from_dict(entrance)
