"""The package layer: what the wheel installs, what the core imports, how modules depend."""

from __future__ import annotations

import ast
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.mark.slow
def test_wheel_installs_only_the_projects_names(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(tmp_path), str(ROOT)], check=True, timeout=600,
                   capture_output=True)
    (wheel,) = tmp_path.glob("morph_gym-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"morph_gym", "morph_gym_baselines"}
    assert "morph_gym/configs/env/default.yaml" in names
    assert "morph_gym/configs/rlzoo/ppo.yml" in names
    assert "morph_gym_baselines/mlp_forward.c" in names
    meta = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(meta).decode()
    assert "[morph_gym.policies]" in text and "[morph_gym.commands]" in text


def test_core_imports_without_heavy_dependencies():
    """The env, the vector env, evaluation, rollout and the CLI load with none of the extras."""
    out = _run("import sys, numpy as np, gymnasium as gym, morph_gym\n"
               "import morph_gym.env, morph_gym.vector_env, morph_gym.evaluate, morph_gym.cli\n"
               "import morph_gym.rollout, morph_gym.render, morph_gym.bench\n"
               "env = gym.make('MorphEntrance-v0', render_mode='rgb_array')\n"
               "env.reset(seed=0); env.step(np.zeros(7, np.float32)); env.render()\n"
               "morph_gym.evaluate.policy_names()\n"
               "heavy = {'torch', 'stable_baselines3', 'casadi', 'matplotlib', 'minari', 'tqdm',"
               " 'rich', 'alpaqa', 'rsl_rl', 'tensordict', 'morph_gym_baselines'}\n"
               "print(sorted(heavy & set(sys.modules)))")
    assert out.strip() == "[]"


def test_policies_and_commands_come_from_entry_points():
    out = _run("import morph_gym.evaluate as e, morph_gym.cli as c\n"
               "print(e.policy_names()); print(sorted(c.commands()))")
    policies, commands = out.strip().splitlines()
    assert policies == str(sorted(["bc", "dagger", "nmpc", "ppo", "random", "rsl_ppo", "sac",
                                   "td3"]))
    assert commands == str(sorted(["benchmark", "bench", "dataset", "demo", "evaluate", "paper",
                                   "train"]))


def _imports(path: Path, package: str) -> set[str]:
    """Modules of the project that ``path`` imports (anywhere in the file)."""
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return {m for m in found if m.split(".")[0] in ("morph_gym", "morph_gym_baselines")}


def _modules() -> dict[str, Path]:
    mods = {}
    for folder, package in ((ROOT / "morph_gym", "morph_gym"),
                            (ROOT / "baselines", "morph_gym_baselines")):
        for p in folder.rglob("*.py"):
            rel = p.relative_to(folder).with_suffix("")
            parts = [package, *rel.parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = p
    return mods


def test_no_import_cycles_and_the_core_never_imports_the_baselines():
    mods = _modules()
    graph = {m: {d for d in _imports(p, m) if d in mods and d != m} for m, p in mods.items()}
    for m in graph:
        if m.startswith("morph_gym.") or m == "morph_gym":
            assert not any(d.startswith("morph_gym_baselines") for d in graph[m]), m
    # a package's __init__ importing its own submodules is no cycle of concern; edges to a
    # package mean its __init__
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph[m]):
            if m.startswith(d + "."):
                continue                 # a submodule importing its package's __init__
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(d):]
                                                                    + [d]))
            if d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
