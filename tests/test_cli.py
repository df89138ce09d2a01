"""The console entry points run end to end on tiny budgets."""



from morph_gym.cli import main as cli


def test_demo_flies_the_expert_the_student_and_random_on_the_same_episodes(tmp_path, capsys):
    out, gif = tmp_path / "demo.png", tmp_path / "demo.gif"
    assert cli(["demo", "--episodes", "2", "--output", str(out), "--gif", str(gif)]) == 0
    assert out.stat().st_size > 10_000 and gif.stat().st_size > 10_000
    table = capsys.readouterr().out
    # seeds 0 and 1: one impassable, one passable episode; the expert and the student do both
    for row in ("nmpc ", "dagger (checkpoints/dagger_tiers)", "random "):
        assert row in table
    nmpc = next(line for line in table.splitlines() if line.startswith("nmpc "))
    assert nmpc.split()[1:] == ["1", "of", "1", "1", "of", "1", "0", "of", "2"]


def test_demo_lists_a_controller_it_cannot_fly(tmp_path, capsys):
    out = tmp_path / "demo.png"
    assert cli(["demo", "--episodes", "1", "--output", str(out), "--policies", "random",
                "dagger:missing/checkpoint"]) == 0
    assert "not flown: dagger (missing/checkpoint): no checkpoint at missing/checkpoint" in \
        capsys.readouterr().out


def test_unknown_command_fails():
    assert cli(["nonsense"]) == 2
    assert cli(["--help"]) == 0
