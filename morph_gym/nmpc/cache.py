"""Where compiled NMPC problems live: ``~/.cache/morph_gym`` (override: ``MORPH_GYM_CACHE_DIR``).

CasADi-generated solvers are cached under ``<dir>/casadi`` by a hash of the problem's content;
alpaqa caches its own builds by content under ``ALPAQA_CACHE_DIR``, which we point at
``<dir>/alpaqa`` unless the user set it. Compilation is serialised with a file lock so that two
processes never build into the same directory at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path
from typing import Iterator

__all__ = ["cache_root", "cache_dir", "alpaqa_cache_env", "compile_lock"]


def cache_root() -> Path:
    """The project cache root: ``$MORPH_GYM_CACHE_DIR`` or ``~/.cache/morph_gym``."""
    env = os.environ.get("MORPH_GYM_CACHE_DIR")
    root = Path(env).expanduser() if env else Path("~/.cache/morph_gym").expanduser()
    root.mkdir(parents=True, exist_ok=True)
    return root


def cache_dir(kind: str) -> Path:
    """``<root>/<kind>``, created if needed."""
    d = cache_root() / kind
    d.mkdir(parents=True, exist_ok=True)
    return d


@contextlib.contextmanager
def alpaqa_cache_env() -> Iterator[Path]:
    """Point ``ALPAQA_CACHE_DIR`` at ``<root>/alpaqa`` (unless already set) while building."""
    old = os.environ.get("ALPAQA_CACHE_DIR")
    d = Path(old) if old else cache_dir("alpaqa")
    d.mkdir(parents=True, exist_ok=True)
    os.environ["ALPAQA_CACHE_DIR"] = str(d)
    try:
        yield d
    finally:
        if old is None:
            os.environ.pop("ALPAQA_CACHE_DIR", None)


@contextlib.contextmanager
def compile_lock(d: Path) -> Iterator[None]:
    """An exclusive file lock on ``d/.lock`` (blocks while another process compiles)."""
    d.mkdir(parents=True, exist_ok=True)
    with open(d / ".lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
