"""The benchmark's report writer on real (tiny) evaluations, including a reused JSON result."""

import json
from pathlib import Path

import gymnasium as gym
import pytest

from morph_gym_baselines.benchmark import (RATIO_BINS, main as benchmark_main, ratio_bins,
                                           run_benchmark, write_report)
from morph_gym.evaluate import RandomPolicy, evaluate, main as evaluate_main

ROOT = Path(__file__).resolve().parents[1]


def test_report_from_tiny_runs(tmp_path):
    results, skipped, failed = run_benchmark({"random": ("random", None),
                                              "ppo": ("ppo", str(tmp_path / "missing"))}, 3,
                                             10_000)
    assert failed == []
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


def test_suite_merges_shards_like_one_run(tmp_path):
    """--suite on two tiers: a tier's result from two evaluation shards equals the suite's own
    run of the same seeds, table, JSON and figure included (a stateless policy, so that an
    episode does not depend on the ones before it)."""
    model = str(ROOT / "checkpoints" / "dagger")
    for seed, n, name in ((10_000, 2, "a"), (10_002, 2, "b")):
        assert evaluate_main(["--policy", "dagger", "--model", model, "--episodes", str(n),
                              "--seed", str(seed), "--env-id", "MorphEntranceTight-v0",
                              "--output", str(tmp_path / f"{name}.json")]) == 0
    args = ["--suite", "--tiers", "standard", "tight", "--controllers", "dagger",
            "--model", f"dagger={model}", "--episodes", "4"]
    assert benchmark_main(args + ["--out", str(tmp_path / "run")]) == 0
    assert benchmark_main(args + ["--out", str(tmp_path / "merged"), "--results",
                                  f"dagger@tight={tmp_path / 'a.json'},{tmp_path / 'b.json'}"]) == 0
    run, merged = (json.loads((tmp_path / d / "suite.json").read_text()) for d in ("run", "merged"))
    keys = ("success_rate_passable", "success_rate_impassable", "collision_rate",
            "passable_episodes", "clearance_min")
    for tier in ("standard", "tight"):
        for k in keys:
            assert run["results"][tier]["dagger"][k] == merged["results"][tier]["dagger"][k]
        assert run["clearance_ratio_bins"][tier] == merged["clearance_ratio_bins"][tier]
    bins = run["clearance_ratio_bins"]["tight"]["dagger"]
    assert sum(b["episodes"] for b in bins) == 4
    text = (tmp_path / "merged" / "suite.md").read_text()
    assert "## tight (`MorphEntranceTight-v0`)" in text and "| dagger |" in text
    assert (tmp_path / "merged" / "suite.png").stat().st_size > 0


def test_suite_refuses_a_shard_of_another_tier(tmp_path):
    assert evaluate_main(["--policy", "random", "--episodes", "2", "--seed", "10000",
                          "--output", str(tmp_path / "std.json")]) == 0
    with pytest.raises(SystemExit) as exit_info:
        benchmark_main(["--suite", "--tiers", "tight", "--controllers", "random", "--episodes",
                        "2", "--out", str(tmp_path), "--results", f"random@tight={tmp_path / 'std.json'}"])
    assert exit_info.value.code == 2
    with pytest.raises(SystemExit):
        benchmark_main(["--suite", "--controllers", "random", "--episodes", "2", "--out",
                        str(tmp_path), "--results", f"random={tmp_path / 'std.json'}"])


def test_ratio_bins_count_outcomes_per_bin():
    from morph_gym.rollout import EpisodeResult

    def ep(ratio, success, collision):
        return EpisodeResult(seed=0, passable=ratio > 1, success=success, collision=collision,
                             clearance_min=0.01, steps=1, time_to_goal=None, action_change=0.0,
                             entrances_passed=0, compute_ms_mean=0.0, compute_ms_max=0.0,
                             compute_ms_p95=0.0, clearance_ratio=ratio)
    eps = [ep(0.5, True, False), ep(1.05, False, True), ep(1.07, True, False), ep(3.0, True, False),
           ep(float("nan"), True, False)]
    bins = ratio_bins(eps)
    assert len(bins) == len(RATIO_BINS) - 1 and sum(b["episodes"] for b in bins) == 4
    assert bins[0]["episodes"] == 1 and bins[0]["success_rate"] == 1.0
    assert bins[1]["episodes"] == 2 and bins[1]["collision_rate"] == 0.5
    lo, hi = bins[1]["collision_rate_ci95"]
    assert 0.0 < lo < 0.5 < hi < 1.0
    assert bins[-1]["episodes"] == 1


def test_training_budget_column_reads_the_validation_curve(tmp_path):
    """The table's budget cell: env-steps and minutes at which validation first reached 50 % and
    90 % passable success, from the progress.csv next to the checkpoint."""
    from morph_gym_baselines.benchmark import _training_budget

    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes(b"")
    rows = ["eval/timesteps,eval/wall_s,eval/success_passable,eval/safe_stop,eval/collision",
            "1024,1,0.1,0,0.9", ",,,,", "2000000,120,0.6,1,0.3", "4000000,600,0.95,1,0.02"]
    (run / "progress.csv").write_text("\n".join(rows) + "\n")
    assert _training_budget("x", str(run / "model.zip")) == "2.0M steps, 2 min / 4.0M steps, 10 min"
    (run / "progress.csv").write_text("\n".join(rows[:4]) + "\n")
    assert _training_budget("x", str(run)) == "2.0M steps, 2 min / not reached"
    assert _training_budget("x", None) == "" and _training_budget("x", str(tmp_path)) == ""
    # a checkpoint rebuilt rather than tracked: its tracked training record answers
    missing = str(tmp_path / "gone" / "model.zip")
    assert _training_budget("ppo_seed1", missing) == "9.0M steps, 14 min / not reached"


def test_a_broken_controller_is_reported_while_the_others_finish_and_saved_runs_resume(
        tmp_path, monkeypatch, capsys):
    """A corrupt checkpoint (a zip that is no SB3 model) and a policy acting with NaN fail by
    name, the others are evaluated and saved as they complete, the exit code says something
    failed, and the same command resumes from the saved evaluations instead of flying them
    again."""
    import numpy as np

    import morph_gym_baselines.benchmark as bm

    class NaNPolicy:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.full(7, np.nan, np.float32), None

    real_make = bm.make_policy
    monkeypatch.setattr(bm, "make_policy", lambda kind, env, model: NaNPolicy() if kind == "td3"
                        else real_make(kind, env, model))

    broken = tmp_path / "broken_ppo"
    broken.mkdir()
    (broken / "best_model.zip").write_bytes(b"PK\x05\x06" + b"\x00" * 18)   # an empty zip
    args = ["--episodes", "2", "--controllers", "random", "ppo", "td3", "--model",
            f"ppo={broken}", "--model", f"td3={tmp_path}", "--out", str(tmp_path / "out")]
    assert benchmark_main(args) == 1
    err = capsys.readouterr().err
    assert "ppo FAILED: ValueError" in err and "not a readable SB3 model" in err
    assert "td3 FAILED: ValueError: action: contains NaN" in err
    assert (tmp_path / "out" / bm.SAVED_RUNS / "MorphEntrance-v0" / "random.json").is_file()
    assert "FAILED ppo" in (tmp_path / "out" / "benchmark.md").read_text()
    flown = []
    real = bm._evaluate_controller
    monkeypatch.setattr(bm, "_evaluate_controller", lambda *a, **k: flown.append(a) or real(*a, **k))
    assert benchmark_main(args) == 1
    assert [a[0] for a in flown] == ["ppo", "td3"]   # random came from its saved evaluation
    assert "reusing" in capsys.readouterr().err


def test_a_saved_run_is_stale_once_its_task_or_expert_config_changes(tmp_path):
    """The run key fingerprints the resolved env config and the expert's resolved NMPC config:
    editing a file that the task or the expert ``extends`` makes the saved evaluation another
    run, with the same id, overrides and model path."""
    import morph_gym_baselines.benchmark as bm

    task = tmp_path / "task.yaml"
    base = tmp_path / "base.yaml"
    (tmp_path / "expert.yaml").write_text("extends: base.yaml\n")
    key = {}
    for noise in (0.0, 0.01):
        task.write_text(f"noise: {{observation_std: {noise}}}\n")
        base.write_text(f"extends: {ROOT / 'configs' / 'nmpc' / 'exact.yaml'}\n"
                        f"timeout: {0.05 + noise}\n")
        key[noise] = bm.run_key("nmpc", "nmpc", str(tmp_path / "expert.yaml"), "MorphEntrance-v0",
                                {"config": str(task)}, 2, 0)
    assert key[0.0]["env_config"] != key[0.01]["env_config"]
    assert key[0.0]["model_sha256"] != key[0.01]["model_sha256"]
    assert {k: v for k, v in key[0.0].items() if k not in ("env_config", "model_sha256")} == \
        {k: v for k, v in key[0.01].items() if k not in ("env_config", "model_sha256")}


def test_results_from_another_config_of_the_tier_are_refused(tmp_path, capsys):
    """A saved evaluation records its task's fingerprint; reused with ``--results`` after the
    tier's config changed, it is refused naming the file."""
    import morph_gym_baselines.benchmark as bm
    from morph_gym.files import read_json, write_json

    out = tmp_path / "out"
    assert benchmark_main(["--episodes", "2", "--controllers", "random", "--out", str(out)]) == 0
    saved = out / bm.SAVED_RUNS / "MorphEntrance-v0" / "random.json"
    args = ["--episodes", "2", "--controllers", "random", "--results", f"random={saved}",
            "--out", str(tmp_path / "again")]
    assert benchmark_main(args) == 0                              # the same task: reused
    data = read_json(saved)
    data["run_key"]["env_config"] += 1
    write_json(saved, data)
    with pytest.raises(SystemExit):
        benchmark_main(args[:-1] + [str(tmp_path / "third")])
    assert "another config of MorphEntrance-v0" in capsys.readouterr().err


def test_outputs_are_checked_before_any_work(tmp_path, monkeypatch):
    import morph_gym_baselines.benchmark as bm

    monkeypatch.setattr(bm, "_evaluate_controller", lambda *a, **k: pytest.fail("evaluated"))
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(SystemExit) as e:
        benchmark_main(["--episodes", "2", "--controllers", "random", "--out", str(blocker)])
    assert e.value.code == 2


def test_results_of_another_task_or_controller_are_refused(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert evaluate_main(["--policy", "random", "--episodes", "2", "--env-id",
                          "MorphEntranceTight-v0", "--output", str(out)]) == 0
    for extra, why in (([], "env_id"),
                       (["--env-id", "MorphEntranceTight-v0", "--overrides",
                         '{"sim": {"goal_tolerance": 0.3}}'], "overrides")):
        with pytest.raises(SystemExit):
            benchmark_main(["--episodes", "2", "--controllers", "random", "--results",
                            f"random={out}", "--out", str(tmp_path / "o"), *extra])
        assert why in capsys.readouterr().err
    with pytest.raises(SystemExit):
        benchmark_main(["--episodes", "2", "--results", f"nobody={out}", "--out",
                        str(tmp_path / "o")])
    assert "unknown controller 'nobody'" in capsys.readouterr().err


def test_a_garbage_progress_csv_does_not_break_the_report(tmp_path):
    from morph_gym_baselines.benchmark import _training_budget

    run = tmp_path / "run"
    run.mkdir()
    (run / "ppo.zip").write_bytes(b"")
    (run / "progress.csv").write_bytes(b"\x00\xff garbage,,\n1,2\n\x01")
    assert _training_budget("x", str(run / "ppo.zip")) in ("", "unreadable progress.csv")


def test_suite_shows_the_spread_over_a_controllers_seeds(tmp_path, monkeypatch):
    """A controller with other seeds (SEED_GROUPS): the suite evaluates each, the chosen seed's row
    gets the mean and min-max over all of them, and the other seeds get no rows of their own."""
    from morph_gym_baselines import benchmark as bm

    monkeypatch.setitem(bm.SEED_GROUPS, "random", ("random_b", "random_c"))
    results = {"standard": {}}
    env = gym.make("MorphEntrance-v0")
    episodes_of = {"standard": {}}
    for name, seed in (("random", 0), ("random_b", 1), ("random_c", 2)):
        s, eps = evaluate(RandomPolicy(env.action_space, seed=seed), 4, 10_000, env=env,
                          progress=False)
        results["standard"][name], episodes_of["standard"][name] = s, eps
    md = bm.write_suite_report(results, episodes_of, [], tmp_path, "cmd", 4, 10_000,
                               {"standard": "MorphEntrance-v0"})
    text = md.read_text()
    assert "| random |" in text and "| random_b |" not in text and "3 seeds: " in text
    spread = json.loads((tmp_path / "suite.json").read_text())["seed_spread"]["standard"]["random"]
    got = [results["standard"][n]["collision_rate"] for n in ("random", "random_b", "random_c")]
    assert spread["seeds"] == ["random", "random_b", "random_c"]
    assert spread["collision_rate"] == {"mean": pytest.approx(sum(got) / 3), "min": min(got),
                                        "max": max(got)}
    assert bm.seed_spread({"random": results["standard"]["random"]}, "random") is None
