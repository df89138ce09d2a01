"""The YAML config is the single source of truth and bad values are rejected by name."""

import pytest

from morph_gym import load_config
from morph_gym.params import default_config_path


def test_default_config_holds_paper_values(cfg):
    v, lim = cfg.vehicle, cfg.limits
    assert (v.gravity, v.drag, v.tau_roll, v.arm_length) == (9.81, (0.1, 0.1, 0.2), 0.5, 0.3)
    assert (lim.roll_max, lim.roll_step) == (0.21, 0.1)
    assert default_config_path().is_file()


def test_overrides_merge_and_validate():
    cfg = load_config(overrides={"sim": {"dt": 0.02}, "randomization": {"difficulty": 0.3}})
    assert cfg.sim.dt == 0.02 and cfg.randomization.difficulty == 0.3
    assert cfg.sim.max_episode_steps == 500


@pytest.mark.parametrize("overrides, field", [
    ({"sim": {"dt": -1}}, "sim.dt"),
    ({"vehicle": {"arm_length": float("nan")}}, "vehicle.arm_length"),
    ({"vehicle": {"bogus": 1}}, "vehicle.bogus"),
    ({"limits": {"arm_range": [0, 2.0]}}, "limits.arm_range"),
    ({"randomization": {"impassable_share": 1.5}}, "randomization.impassable_share"),
    ({"randomization": {"radius": [0.3, 0.1]}}, "randomization.radius"),
    ({"nonsense": {}}, "nonsense"),
])
def test_invalid_config_names_the_field(overrides, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        load_config(overrides=overrides)


def test_partial_yaml_file(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("reward:\n  collision: 7.0\n")
    assert load_config(p).reward.collision == 7.0
    with pytest.raises(ValueError, match="no such file"):
        load_config(tmp_path / "missing.yaml")
