"""Writing result files so that none is ever seen half-written.

Owns: the one way the project writes a results file (JSON, CSV, Markdown, a figure, a
checkpoint): into a temporary file beside the target, flushed to disk, then renamed over it, so
a reader sees the old file or the new one, never a truncated one; a failed write (a full disk, a
read-only folder) removes the temporary file and raises ``OSError`` naming the target. Imports
nothing of the package.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator

__all__ = ["atomic_path", "write_text", "finite_json", "write_json", "read_json", "sha256_file",
           "write_digest", "verify_digest"]

# the process's umask (read once: setting it is the only way to read it): the written file gets
# the permissions a plain open() would give it, not the temporary file's 0600
_UMASK = os.umask(0o022)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to (``fig.savefig(tmp)``, ``torch.save(x, tmp)``,
    ``open(tmp, "w")``); on leaving the block it replaces ``path`` (its folder is created). The
    temporary name keeps ``path``'s suffix, so writers that pick the format by it still can."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}",
                                    dir=path.parent)
        os.close(fd)
        os.chmod(name, 0o666 & ~_UMASK)
    except OSError as e:
        raise OSError(f"{path}: cannot write here ({e.strerror or e})") from e
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OSError(f"{path}: the write failed ({e.strerror or e}); the previous file, if "
                      "any, is unchanged") from e
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (:func:`atomic_path`); returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def finite_json(obj: Any, default: Callable[[Any], Any] | None = None) -> Any:
    """``obj`` with every NaN and infinite float replaced by None (JSON has no NaN: a file with a
    bare ``NaN`` token is not JSON to strict readers such as ``jq`` or a browser). ``default``
    (``json.dumps``'s hook) turns any other object into JSON values first, which are then made
    finite too."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v, default) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v, default) for v in obj]
    if default is None or obj is None or isinstance(obj, (str, int, bool)):
        return obj
    return finite_json(default(obj), default)


def write_json(path: str | Path, obj: Any, **dumps: Any) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically, NaN and infinities as ``null``
    (:func:`finite_json`, a ``default`` hook's output included); ``dumps`` go to
    ``json.dumps``."""
    obj = finite_json(obj, dumps.pop("default", None))
    return write_text(path, json.dumps(obj, allow_nan=False, **dumps) + "\n")


def read_json(path: str | Path) -> Any:
    """The JSON content of ``path``; ``ValueError`` naming the file when it is missing, not
    UTF-8 or not JSON."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: cannot read the JSON file ({e})") from None


def sha256_file(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _digest_path(path: Path) -> Path:
    return path.with_name(path.name + ".sha256")


def write_digest(path: str | Path) -> Path:
    """Record ``path``'s content hash beside it (``NAME.sha256``), for :func:`verify_digest`."""
    path = Path(path)
    return write_text(_digest_path(path), sha256_file(path) + "\n")


def verify_digest(path: str | Path) -> bool:
    """Check ``path`` against the content hash recorded beside it: ``ValueError`` naming the
    file when they differ (the file was damaged or replaced after it was written); ``False``
    when no hash is recorded (a file written before hashes were), ``True`` when it matches."""
    path = Path(path)
    record = _digest_path(path)
    if not record.is_file():
        return False
    want = record.read_text().strip()
    got = sha256_file(path)
    if got != want:
        raise ValueError(f"{path}: its content hash {got[:12]}... differs from the one recorded "
                         f"in {record.name} ({want[:12]}...): the file is damaged or was "
                         "replaced")
    return True
