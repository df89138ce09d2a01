"""The evaluation protocol: seeded episodes, summaries with intervals, files, merging."""

import json

import gymnasium as gym
import pytest

from morph_gym.cli import main as cli
from morph_gym.evaluate import RandomPolicy, evaluate, main, summarize, wilson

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
    env = gym.make("MorphEntrance-v0")
    _, a = evaluate(RandomPolicy(env.action_space, 0), 4, 7, env=env, progress=False)
    _, b = evaluate(RandomPolicy(env.action_space, 1), 4, 7, env=env, progress=False)
    assert [r.passable for r in a] == [r.passable for r in b]
    assert summarize(a)["episodes"] == 4


def test_wilson_interval():
    lo, hi = wilson(50, 100)
    assert 0.40 < lo < 0.41 and 0.59 < hi < 0.60
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0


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


def test_merged_shards_equal_one_run(tmp_path):
    from morph_gym.cli import main as cli
    from morph_gym.evaluate import merge_results
    for seed, n, name in ((10_000, 3, "a"), (10_003, 2, "b"), (10_000, 5, "all")):
        assert cli(["evaluate", "--policy", "random", "--episodes", str(n), "--seed", str(seed),
                    "--output", str(tmp_path / f"{name}.json")]) == 0
    merged, eps = merge_results([tmp_path / "b.json", tmp_path / "a.json"])
    whole = json.loads((tmp_path / "all.json").read_text())
    assert [e.seed for e in eps] == list(range(10_000, 10_005)) and merged["episodes"] == 5
    for k in ("success_rate_passable", "collision_rate", "clearance_min", "passable_episodes"):
        assert merged[k] == whole[k]
    # timing differs between runs; the merge combines the shards' own timing exactly
    a, b = (json.loads((tmp_path / f"{n}.json").read_text()) for n in "ab")
    steps = [sum(r["steps"] for r in d["episode_results"]) for d in (a, b)]
    assert merged["compute_ms_max"] == pytest.approx(max(a["compute_ms_max"],
                                                         b["compute_ms_max"]), rel=1e-3)
    assert merged["compute_ms_mean"] == pytest.approx(
        (a["compute_ms_mean"] * steps[0] + b["compute_ms_mean"] * steps[1]) / sum(steps),
        rel=1e-3)
    assert min(a["compute_ms_p50"], b["compute_ms_p50"]) <= merged["compute_ms_p50"] <= max(
        a["compute_ms_p50"], b["compute_ms_p50"])
    assert len(whole["episode_results"]) == 5 and "compute_ms" not in whole["episode_results"][0]
    with pytest.raises(ValueError, match="distinct"):                # repeated seeds
        merge_results([tmp_path / "a.json", tmp_path / "all.json"])


def test_rollout_batch_flies_the_same_episodes_as_rollout():
    """The batched evaluation inside training meets the same seeded episodes, with the same
    outcomes, as one env per seed (the student policy passes, stops and collides on them)."""
    import numpy as np
    from gymnasium.vector import AutoresetMode

    from morph_gym.rollout import rollout, rollout_batch
    from morph_gym.vector_env import MorphEntranceVectorEnv
    from morph_gym_baselines import load_policy

    env = gym.make("MorphEntrance-v0")
    policy = load_policy("dagger", "checkpoints/dagger", env)
    seeds = list(range(9000, 9024))
    single = [rollout(env, policy, s) for s in seeds]
    venv = MorphEntranceVectorEnv(len(seeds), autoreset_mode=AutoresetMode.SAME_STEP)
    batch = rollout_batch(venv, policy, seeds)
    exact = ("seed", "passable", "success", "collision", "steps", "time_to_goal",
             "entrances_passed")
    assert [[getattr(r, k) for k in exact] for r in single] == \
        [[getattr(r, k) for k in exact] for r in batch]
    # a batched forward pass differs from a single one in the last float32 bits
    assert np.allclose([r.clearance_min for r in single], [r.clearance_min for r in batch],
                       atol=1e-5)
    assert len({r.success for r in batch}) == 2 or all(r.success for r in batch)
    with pytest.raises(ValueError, match="seeds"):
        rollout_batch(venv, policy, seeds[:3])
    with pytest.raises(ValueError, match="SAME_STEP"):
        rollout_batch(MorphEntranceVectorEnv(2), policy, [0, 1])


@pytest.mark.parametrize("args, field", [
    (["--overrides", '{"randomization": 5}', "--difficulty", "0.5"], "randomization"),
    (["--tasks", "-3", "--ray"], "--tasks"),
    (["--episodes", "0"], "--episodes"),
])
def test_bad_evaluate_arguments_are_named_before_any_work(args, field, capsys):
    with pytest.raises(SystemExit) as e:
        main(["--policy", "random", *args])
    assert e.value.code == 2 and field in capsys.readouterr().err


@pytest.mark.parametrize("kind, model", [("nmpc", None), ("dagger", "checkpoints/dagger"),
                                         ("ppo", "checkpoints/ppo")])
def test_policies_refuse_observations_that_are_not_numbers(kind, model):
    """Numeric strings would be converted silently by numpy; every policy refuses them."""
    from morph_gym.evaluate import make_env, make_policy

    env = make_env("MorphEntrance-v0")
    policy = make_policy(kind, env, model)
    obs, _ = env.reset(seed=0)
    for bad in ([str(x) for x in obs], obs.astype(bool), obs.astype(complex)):
        with pytest.raises(ValueError, match="obs: expected real numbers"):
            policy.predict(bad)
    assert policy.predict(obs)[0].shape == (7,)
