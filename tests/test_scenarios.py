"""Scenarios: the same data in Python, YAML and JSON; invalid ones raise naming the field."""

import json
import math

import numpy as np
import pytest
import yaml

from morph_gym.entrances import (PAPER_SCENARIOS, Scenario, paper_scenario, resolve_scenario,
                                 sample_scenario)

GOOD = {
    "start": [0.0, 0.5, 1.0],
    "goals": [[3.0, 0.0, 1.0], [5.0, 0.5, 1.5]],
    "entrances": [
        {"type": "cylinder", "center": [2.0, 0.0, 1.0], "radius": 0.15, "thickness": 0.1},
        {"type": "rectangle", "center": [4.0, 0.0, 1.0], "width": 0.3, "height": 0.5,
         "thickness": 0.1},
    ],
}


def test_python_yaml_json_round_trip(tmp_path):
    sc = Scenario.from_dict(GOOD)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(GOOD))
    (tmp_path / "s.json").write_text(json.dumps(GOOD))
    for spec in (GOOD, tmp_path / "s.yaml", str(tmp_path / "s.json"), sc.to_dict()):
        other = resolve_scenario(spec)
        assert other.entrances == sc.entrances and other.goals == sc.goals
        assert other.start == sc.start


def test_start_mapping_form():
    d = dict(GOOD, start={"position": [0, 0.5, 1], "velocity": [1, 0, 0], "arms": [1.0] * 4})
    sc = Scenario.from_dict(d)
    assert sc.start.velocity == (1.0, 0.0, 0.0) and sc.start.arms == (1.0,) * 4


def _with(path, value):
    d = json.loads(json.dumps(GOOD))
    target = d
    for k in path[:-1]:
        target = target[k]
    target[path[-1]] = value
    return d


@pytest.mark.parametrize("bad, field", [
    (_with(["entrances", 0, "radius"], -0.1), r"entrances\[0\]\.radius"),
    (_with(["entrances", 0, "type"], "hexagon"), r"entrances\[0\]\.type"),
    (_with(["entrances", 1, "center"], [2.02, 0, 1]), r"entrances\[1\]\.center"),
    (_with(["goals", 0], [2.0, 0.0, 1.0]), r"goals\[0\]"),
    (_with(["goals", 1, 2], float("nan")), r"goals\[1\]\[2\]"),
    (_with(["start"], [2.0, 0, 1]), r"start\.position"),
    (_with(["entrances", 0, "thickness"], 0.0), r"entrances\[0\]\.thickness"),
    (_with(["start"], {"position": [0, 0, 1], "arms": [2.0] * 4}), r"start\.arms\[0\]"),
    (_with(["goals"], []), r"goals"),
    (dict(GOOD, extra=1), r"scenario\.extra"),
])
def test_invalid_scenarios_raise_naming_the_field(bad, field):
    with pytest.raises(ValueError, match=field):
        Scenario.from_dict(bad)


def test_unknown_name_or_file():
    with pytest.raises(ValueError, match="paper scenario"):
        resolve_scenario("nowhere")
    with pytest.raises(ValueError, match="no such file"):
        resolve_scenario("missing.yaml")


def test_paper_scenarios(cfg):
    assert set(PAPER_SCENARIOS) >= {"spherical", "rectangular", "impassable", "impassable-1",
                                    "impassable-2", "impassable-3"}
    assert paper_scenario("spherical").passable(cfg.vehicle)
    assert paper_scenario("rectangular").passable(cfg.vehicle)
    for k in (1, 2, 3):
        assert not paper_scenario(f"impassable-{k}").passable(cfg.vehicle)


@pytest.mark.parametrize("kind", [0, 1])
def test_opening_room_is_positive_exactly_when_passable(kind, cfg):
    from morph_gym.entrances import opening_passable, opening_room

    v = cfg.vehicle
    hw, hh = v.half_width, 0.5 * v.body_height
    rng = np.random.default_rng(0)
    for a, b in rng.uniform(0.02, 0.5, size=(200, 2)):
        for rp in (0.0, 0.02):
            room = opening_room(kind, a, b, hw, hh, rp)
            assert (room > 0) == opening_passable(kind, a, b, hw, hh, rp)
            if room > 1e-6:        # shrinking every half size by the room just stops fitting
                tight = room + 1e-9
                assert not opening_passable(kind, a - tight, b - tight, hw, hh, rp)
                assert opening_passable(kind, a - 0.99 * room, b - 0.99 * room, hw, hh, rp)


def test_passable_threshold_is_the_h_cross_section(cfg):
    half_diag = math.hypot(0.125, 0.075)
    mk = lambda r: Scenario.from_dict(_with(["entrances", 0, "radius"], r)).entrances[0]
    assert not mk(half_diag - 1e-3).passable(cfg.vehicle)
    assert mk(half_diag + 1e-3).passable(cfg.vehicle)


def test_random_scenarios_are_valid_and_seeded(cfg):
    rand = cfg.randomization
    a = [sample_scenario(np.random.default_rng(s), rand, cfg.vehicle) for s in range(300)]
    b = [sample_scenario(np.random.default_rng(s), rand, cfg.vehicle) for s in range(300)]
    assert a == b
    impassable = np.mean([not sc.passable(cfg.vehicle) for sc in a])
    assert 0.1 < impassable < 0.3                     # about the configured 20 %
    kinds = {sc.entrances[0].type for sc in a}
    assert kinds == {"cylinder", "rectangle"}


def test_difficulty_zero_is_easy(cfg):
    easy = cfg.replace(randomization={"difficulty": 0.0, "n_entrances": [1, 3]})
    for s in range(100):
        sc = sample_scenario(np.random.default_rng(s), easy.randomization, cfg.vehicle)
        assert sc.passable(cfg.vehicle)
        for e in sc.entrances:
            assert min(e.opening_width, e.opening_height if e.type == "cylinder" else 9) \
                > cfg.vehicle.x_width
            assert e.center[1] == sc.start.position[1]
