"""The benchmark's report writer on real (tiny) evaluations, including a reused JSON result."""

import json

import gymnasium as gym
import pytest

from morph_gym_baselines.benchmark import main as benchmark_main, run_benchmark, write_report
from morph_gym.evaluate import RandomPolicy, evaluate


def test_report_from_tiny_runs(tmp_path):
    results, skipped = run_benchmark({"random": ("random", None),
                                      "ppo": ("ppo", str(tmp_path / "missing"))}, 3, 10_000)
    assert "random" in results and skipped and "ppo" in skipped[0]
    env = gym.make("MorphEntrance-v0")
    s, _ = evaluate(RandomPolicy(env.action_space), 3, 10_000, env=env, progress=False)
    results["other"] = {**s, "policy": "random", "seed": 10_000}   # reused rows carry extra keys
    md = write_report(results, skipped, tmp_path, "cmd", 3, 10_000)
    text = md.read_text()
    assert "| random |" in text and "| other |" in text and "Not evaluated" in text
    for f in ("benchmark.json", "benchmark.csv", "benchmark.png"):
        assert (tmp_path / f).stat().st_size > 0


def test_reused_results_must_match_seed(tmp_path):
    bad = tmp_path / "r.json"
    bad.write_text(json.dumps({"seed": 1, "episodes": 3}))
    with pytest.raises(SystemExit) as exit_info:   # a mismatching --results file is refused
        benchmark_main(["--episodes", "3", "--controllers", "random", "--results",
                        f"random={bad}", "--out", str(tmp_path)])
    assert exit_info.value.code == 2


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
