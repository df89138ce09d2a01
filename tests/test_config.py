"""The YAML config is the single source of truth, merged one strict way, and bad values are
rejected by name."""

import gymnasium as gym
import numpy as np
import pytest

from morph_gym import load_config
from morph_gym.config import deep_merge, load_file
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


# -- the one merge convention ------------------------------------------------------------------

def test_deep_merge_is_deep_and_strict():
    base = {"sim": {"dt": 0.05, "goal_tolerance": 0.2}, "reward": {"progress": 10.0}}
    out = deep_merge(base, {"sim": {"dt": 0.02}})
    assert out == {"sim": {"dt": 0.02, "goal_tolerance": 0.2}, "reward": {"progress": 10.0}}
    assert base["sim"]["dt"] == 0.05                              # the base is not modified
    with pytest.raises(ValueError, match=r"sim\.dtt: unknown key"):
        deep_merge(base, {"sim": {"dtt": 0.02}})
    with pytest.raises(ValueError, match=r"sim: expected a mapping"):
        deep_merge(base, {"sim": 3})
    with pytest.raises(ValueError, match=r"reward\.progress: expected a value"):
        deep_merge(base, {"reward": {"progress": {"x": 1}}})
    assert deep_merge({"free": {}}, {"free": {"a": 1}}, open_keys=frozenset({"free"})) == {
        "free": {"a": 1}}


def test_make_merges_config_and_overrides_deeply():
    env = gym.make("MorphEntrance-v0", config={"sim": {"dt": 0.02}},
                   overrides={"sim": {"goal_tolerance": 0.3}})
    assert env.unwrapped.cfg.sim.dt == 0.02 and env.unwrapped.cfg.sim.goal_tolerance == 0.3
    with pytest.raises(ValueError, match=r"sim\.goal_tolerence: unknown key"):
        gym.make("MorphEntrance-v0", overrides={"sim": {"goal_tolerence": 0.3}})
    with pytest.raises(ValueError, match="overrides: expected a mapping"):
        gym.make("MorphEntrance-v0", overrides=[("sim", {})])


@pytest.mark.parametrize("dt", [0.05, 0.025])
def test_episode_length_is_seconds_for_every_env(dt):
    """sim.episode_seconds is the one source: the single env and the vector env truncate after
    episode_seconds / dt steps, whatever dt is."""
    over = {"sim": {"dt": dt}, "randomization": {"impassable_share": 1.0}}
    steps = round(10.0 / dt)
    env = gym.make("MorphEntrance-v0", overrides=over)
    assert env.unwrapped.max_episode_steps == steps
    vec = gym.make_vec("MorphEntrance-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       overrides=over)
    assert vec.unwrapped.max_episode_steps == steps
    env.reset(seed=0)
    vec.reset(seed=0)
    hover = np.zeros(7, np.float32)
    for k in range(1, steps + 1):
        _, _, term, trunc, _ = env.step(hover)
        _, _, vterm, vtrunc, _ = vec.step(np.zeros((2, 7), np.float32))
        assert not term and not vterm.any()      # hovering at the start ends nothing
        assert trunc == (k == steps) and vtrunc.tolist() == [k == steps] * 2
    assert gym.make("MorphEntrancePaper-v0").unwrapped.max_episode_steps == 210


def test_extends_states_differences_only(tmp_path):
    (tmp_path / "base.yaml").write_text("extends: default\nsim: {dt: 0.02}\n")
    (tmp_path / "child.yaml").write_text("extends: base.yaml\nsim: {goal_tolerance: 0.3}\n")
    cfg = load_config(tmp_path / "child.yaml")
    assert cfg.sim.dt == 0.02 and cfg.sim.goal_tolerance == 0.3
    assert cfg.reward == load_config().reward
    (tmp_path / "loop.yaml").write_text("extends: loop.yaml\n")
    with pytest.raises(ValueError, match="extends cycle"):
        load_config(tmp_path / "loop.yaml")
    (tmp_path / "typo.yaml").write_text("extends: base.yaml\nsim: {dtt: 0.3}\n")
    with pytest.raises(ValueError, match=r"typo\.yaml.*sim\.dtt: unknown key"):
        load_config(tmp_path / "typo.yaml")
    assert load_config("paper").sim.episode_seconds == 10.5


def test_files_load_safely_and_errors_name_the_file(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    lines = ["a: &a [x, x, x, x, x, x, x, x, x]"]
    for prev, name in zip("abcdefg", "bcdefgh"):
        lines.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]")
    bomb.write_text("\n".join(lines) + "\nname: *h\n")
    with pytest.raises(ValueError, match=r"bomb\.yaml.*alias"):
        load_file(bomb)
    binary = tmp_path / "blob.yaml"
    binary.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(ValueError, match=r"blob\.yaml"):
        load_file(binary)
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(ValueError, match=r"broken\.json"):
        load_file(broken)
    with pytest.raises(ValueError, match=r"no such file .*missing\.yaml"):
        load_config(tmp_path / "missing.yaml")
    aliases = tmp_path / "ok.yaml"
    aliases.write_text("a: &x {b: 1}\nc: *x\n")
    assert load_file(aliases) == {"a": {"b": 1}, "c": {"b": 1}}


def test_terminate_on_collision_must_be_a_bool():
    with pytest.raises(ValueError, match=r"sim\.terminate_on_collision"):
        load_config(overrides={"sim": {"terminate_on_collision": "no"}})


def test_training_configs_state_only_their_differences():
    from pathlib import Path

    from morph_gym_baselines import load_training_config

    root = Path(__file__).resolve().parents[1] / "configs" / "train"
    base = load_training_config(root / "ppo.yaml")
    resets = load_training_config(root / "ppo_expert_resets.yaml")
    assert {k: v for k, v in resets.items() if k != "start_states"} == base
    assert load_training_config(root / "dagger_3x256.yaml")["network"]["hidden"] == [256] * 3
    assert "extends" in (root / "ppo_penalty50.yaml").read_text()
    # the SAC-from-scratch variants: one change each against sac.yaml (docs/rl.md)
    sac = load_training_config(root / "sac.yaml")
    for name, section, change in (
            ("sac_low_entropy", "hyperparams", {"target_entropy": -21.0}),
            ("sac_lr", "hyperparams", {"learning_rate": 0.001}),
            ("sac_nstep", "hyperparams", {"n_steps": 5}),
            ("sac_task_share", "env", {"overrides": {"randomization": {"impassable_share": 0.2}}}),
            ("sac_expert_resets", "start_states", {"dataset": "morph/nmpc-states-4000-v0",
                                                   "root": "data/rl", "probability": 0.5})):
        cfg = load_training_config(root / f"{name}.yaml")
        want = {**sac, section: {**sac.get(section, {}), **change}}
        assert cfg == want, name


def test_imitation_child_config_may_set_a_default_its_base_leaves_out(tmp_path):
    from pathlib import Path

    from morph_gym_baselines import imitation as il
    from morph_gym_baselines import load_training_config

    base = Path(__file__).resolve().parents[1] / "configs" / "train" / "dagger.yaml"
    assert "loss" not in load_training_config(base)["training"]
    (tmp_path / "huber.yaml").write_text(f"extends: {base}\ntraining: {{loss: huber}}\n")
    cfg = il.resolve_config(load_training_config(tmp_path / "huber.yaml"))
    assert cfg["training"]["loss"] == "huber"
    assert cfg["training"]["lr"] == load_training_config(base)["training"]["lr"]
    (tmp_path / "typo.yaml").write_text(f"extends: {base}\ntraining: {{los: huber}}\n")
    with pytest.raises(ValueError, match="training.los"):
        il.resolve_config(load_training_config(tmp_path / "typo.yaml"))


def test_a_key_stated_twice_is_an_error_naming_the_file_and_line(tmp_path):
    from morph_gym.config import load_file

    y = tmp_path / "dup.yaml"
    y.write_text("sim:\n  dt: 0.05\n  dt: 0.02\n")
    with pytest.raises(ValueError, match=r"dup\.yaml.*line 3: duplicate key 'dt' \(first on line 2\)"):
        load_file(y)
    j = tmp_path / "dup.json"
    j.write_text('{"a": 1, "a": 2}')
    with pytest.raises(ValueError, match=r"dup\.json.*duplicate key 'a'"):
        load_file(j)
    ok = tmp_path / "anchors.yaml"
    ok.write_text("base: &b {x: 1}\nother:\n  <<: *b\n  y: 2\n")
    assert load_file(ok)["other"] == {"x": 1, "y": 2}
