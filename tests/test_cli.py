"""The console entry points run end to end on tiny budgets."""

import json

import pytest

from morph_gym.cli import main as cli
from morph_gym.evaluate import summarize, wilson, evaluate, RandomPolicy


def test_demo_saves_a_picture(tmp_path):
    out = tmp_path / "demo.png"
    assert cli(["demo", "--episodes", "2", "--output", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_evaluate_random_json(tmp_path):
    out = tmp_path / "ev.json"
    assert cli(["evaluate", "--policy", "random", "--episodes", "6", "--seed", "3",
                "--output", str(out)]) == 0
    data = json.loads(out.read_text())
    for k in ("episodes", "success_rate_passable", "success_rate_impassable", "collision_rate",
              "clearance_min", "time_to_goal_mean", "compute_ms_mean", "compute_ms_p95",
              "collision_rate_ci95"):
        assert k in data
    assert data["episodes"] == 6 and len(data["episode_results"]) == 6


def test_same_seed_same_episodes():
    import gymnasium as gym
    env = gym.make("MorphEntrance-v0")
    _, a = evaluate(RandomPolicy(env.action_space, 0), 4, 7, env=env, progress=False)
    _, b = evaluate(RandomPolicy(env.action_space, 1), 4, 7, env=env, progress=False)
    assert [r.passable for r in a] == [r.passable for r in b]
    assert summarize(a)["episodes"] == 4


def test_wilson_interval():
    lo, hi = wilson(50, 100)
    assert 0.40 < lo < 0.41 and 0.59 < hi < 0.60
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0


def test_unknown_command_fails():
    assert cli(["nonsense"]) == 2
    assert cli(["--help"]) == 0


def test_evaluate_takes_overrides_and_a_time_limit(tmp_path):
    out = tmp_path / "short.json"
    assert cli(["evaluate", "--policy", "random", "--episodes", "3", "--seed", "10000",
                 "--env-id", "MorphEntranceTight-v0", "--max-episode-steps", "5",
                 "--overrides", '{"reward": {"progress": 1.0}}', "--output", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["env_id"] == "MorphEntranceTight-v0" and data["overrides"] == {
        "reward": {"progress": 1.0}}
    assert all(r["steps"] <= 5 for r in data["episode_results"])
    with pytest.raises(SystemExit):
        cli(["evaluate", "--policy", "random", "--overrides", '{"rewrd": {}}'])
    with pytest.raises(SystemExit):
        cli(["evaluate", "--policy", "random", "--env-id", "CartPole-v1"])
    with pytest.raises(SystemExit):
        cli(["evaluate", "--policy", "random", "--output", "/proc/nope/x.json"])
