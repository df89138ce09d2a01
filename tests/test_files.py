"""Result files are written atomically: a reader sees the old file or the new one, a failed write
names its path and leaves no partial file behind."""

import os

import pytest

from morph_gym.files import atomic_path, write_json, write_text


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
