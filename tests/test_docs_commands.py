"""The fast code blocks of the README and the docs run as written.

A block marked ``<!-- test: run -->`` on the line before its fence is extracted and run: a
``python`` block as a script, a ``bash`` block by bash with ``-e``, both in the repository's root
with the virtualenv's commands on the PATH. Marked blocks must not write into the repository.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_MARKED = re.compile(r"<!-- test: run -->\n```(?P<lang>\w+)\n(?P<code>.*?)\n```", re.S)


def _blocks():
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for path in docs:
        for k, m in enumerate(_MARKED.finditer(path.read_text())):
            yield pytest.param(m.group("lang"), m.group("code"),
                               id=f"{path.relative_to(ROOT)}#{k}")


BLOCKS = list(_blocks())


def test_the_docs_mark_blocks_to_run():
    assert len(BLOCKS) >= 4


@pytest.mark.parametrize("lang, code", BLOCKS)
def test_a_marked_block_runs_as_written(lang, code, tmp_path):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "MINARI_DATASETS_PATH": str(tmp_path / "minari")}
    before = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True,
                            text=True).stdout
    if lang == "python":
        cmd = [sys.executable, "-c", code]
    elif lang in ("bash", "sh"):
        cmd = ["bash", "-e", "-c", code]
    else:
        pytest.fail(f"a marked block in {lang!r}: only python and bash blocks run")
    out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    after = subprocess.run(["git", "status", "--porcelain"], cwd=ROOT, capture_output=True,
                           text=True).stdout
    assert after == before, "a marked block changed the repository"
