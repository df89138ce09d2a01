"""The console entry points run end to end on tiny budgets."""



from morph_gym.cli import main as cli


def test_demo_saves_a_picture(tmp_path):
    out = tmp_path / "demo.png"
    assert cli(["demo", "--episodes", "2", "--output", str(out)]) == 0
    assert out.stat().st_size > 10_000


def test_unknown_command_fails():
    assert cli(["nonsense"]) == 2
    assert cli(["--help"]) == 0
