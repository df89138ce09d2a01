"""Result files are written atomically: a reader sees the old file or the new one, a failed write
names its path and leaves no partial file behind."""

import json
import math
import os

import numpy as np
import pytest

from morph_gym.evaluate import read_results, summarize
from morph_gym.files import atomic_path, read_json, write_json, write_text
from morph_gym.rollout import EpisodeResult


def test_a_write_replaces_the_file_whole(tmp_path):
    p = write_text(tmp_path / "sub" / "a.md", "one\n")
    assert p.read_text() == "one\n"
    write_json(p, {"x": 1})
    assert p.read_text() == '{"x": 1}\n'
    assert sorted(os.listdir(p.parent)) == ["a.md"]
    umask = os.umask(0)
    os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~umask      # as a plain open() would make it


def test_a_failed_write_keeps_the_old_file_and_leaves_nothing(tmp_path):
    p = write_text(tmp_path / "r.json", "old")
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert p.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["r.json"]
    with pytest.raises(TypeError):
        write_json(p, {"x": object()})          # not serialisable: nothing written
    assert p.read_text() == "old" and sorted(os.listdir(tmp_path)) == ["r.json"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_folder_is_an_error_naming_the_path(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(OSError, match=str(d / "x.json")):
            write_json(d / "x.json", {})
    finally:
        d.chmod(0o700)


def test_a_full_disk_is_an_error_naming_the_path(tmp_path):
    """A write that fails inside the block (here the ENOSPC a full disk gives) is an OSError
    naming the target, and the temporary file is gone."""
    import errno

    p = tmp_path / "x.json"
    with pytest.raises(OSError, match=f"{p}: the write failed \\(No space left on device"):
        with atomic_path(p) as tmp:
            tmp.write_text("partial")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert os.listdir(tmp_path) == []


def test_json_has_no_nan_and_the_metrics_come_back(tmp_path):
    """NaN and inf are written as null (strict JSON); a results file read back gives each metric
    its no-data value again (NaN rates, inf clearances), and other nulls stay None."""
    empty = summarize([])
    ep = EpisodeResult(seed=3, passable=True, success=False, collision=True,
                       clearance_min=math.inf, steps=4, time_to_goal=None, action_change=0.5,
                       entrances_passed=0, compute_ms_mean=math.nan, compute_ms_max=1.0,
                       compute_ms_p95=1.0, clearance_ratio=math.inf)
    data = {"results": {"standard": {"x": empty}}, "model": None, "bins": [{"hi": math.inf}],
            "row": ep.to_json(), "f32": np.float32(0.5), "flag": np.bool_(True)}
    p = write_json(tmp_path / "r.json", data, default=float)
    text = p.read_text()
    assert "NaN" not in text and "Infinity" not in text
    json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c}"))
    back = read_results(p)
    got = back["results"]["standard"]["x"]
    assert math.isnan(got["success_rate_passable"]) and math.isnan(got["collision_rate_ci95"][1])
    assert got["clearance_min"] == math.inf and got["episodes"] == 0
    assert back["model"] is None and back["bins"][0]["hi"] == math.inf
    assert back["f32"] == 0.5 and back["flag"] == 1.0
    row = EpisodeResult.from_json(back["row"])
    assert row.clearance_min == math.inf and row.clearance_ratio == math.inf
    assert row.time_to_goal is None and math.isnan(row.compute_ms_mean)
    (tmp_path / "bad.json").write_text('{"x": ')
    with pytest.raises(ValueError, match="bad.json: cannot read the JSON file"):
        read_json(tmp_path / "bad.json")
