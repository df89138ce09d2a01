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
