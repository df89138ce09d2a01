"""The repository describes itself from a fresh clone: no tracked data file names a machine's
directories, and every tracked JSON file is JSON to a strict reader."""

import json
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# an absolute POSIX path (two components or more) or a Windows drive path, as a JSON/YAML value
_ABSOLUTE = re.compile(r"""(?:^|["'\s:\[,])(/[A-Za-z][\w.-]*/[\w./-]+|[A-Za-z]:\\[\w\\.-]+)""")


def test_no_tracked_json_or_yaml_names_an_absolute_path():
    files = subprocess.run(["git", "ls-files", "*.json", "*.yaml", "*.yml"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    assert files, "git ls-files found no data files"
    found = []
    for name in files:
        for k, line in enumerate((ROOT / name).read_text(errors="replace").splitlines(), 1):
            m = _ABSOLUTE.search(line)
            if m:
                found.append(f"{name}:{k}: {m.group(1)}")
    assert not found, "absolute paths in tracked files:\n" + "\n".join(found[:20])


def test_every_tracked_json_file_is_strict_json():
    """No bare NaN or Infinity token (Python's json reads them; jq, browsers and RFC 8259 do
    not): the project writes them as null (morph_gym.files.write_json)."""
    files = subprocess.run(["git", "ls-files", "*.json"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    assert len(files) > 50
    bad = []

    def refuse(token: str):
        raise ValueError(token)
    for name in files:
        try:
            json.loads((ROOT / name).read_text(), parse_constant=refuse)
        except ValueError as e:
            bad.append(f"{name}: {e}")
    assert not bad, "not strict JSON:\n" + "\n".join(bad[:20])
