"""Where compiled code lives: ``~/.cache/morph_gym`` (override: ``MORPH_GYM_CACHE_DIR``).

The NMPC problems and the learners' forward pass (:mod:`morph_gym_baselines.inference`, under
``<dir>/inference``) are compiled once per content and machine.

CasADi-generated solvers are cached under ``<dir>/casadi`` by a hash of the problem's content;
alpaqa caches its own builds by content under ``ALPAQA_CACHE_DIR``, which we point at
``<dir>/alpaqa`` unless the user set it. Compilation is serialised with a file lock so that two
processes never build into the same directory at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import logging
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterator

from morph_gym.system import cpu_model

__all__ = ["cache_root", "cache_dir", "alpaqa_cache_env", "compile_lock", "content_key",
           "cpu_model", "shared_library", "verified", "CompileError"]


_logger = logging.getLogger("morph_gym.cache")


def _log(msg: str) -> None:
    """A line on stderr: the cache is about to make someone wait (a compilation) or failed."""
    print(f"[morph_gym] {msg}", file=sys.stderr, flush=True)


class CompileError(RuntimeError):
    """Compiled code cannot be had here: no C compiler, a compiler that fails, or a cache folder
    that cannot be written. The message says what to install or which path to fix; callers
    with a slower pure-Python path fall back to it on this error."""


def _make_dir(d: Path) -> Path:
    try:
        d.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise CompileError(f"cache: {d} (or a folder above it) is a file, not a folder: remove "
                           "it or point MORPH_GYM_CACHE_DIR at a folder") from None
    except OSError as e:
        raise CompileError(f"cache: cannot create {d} ({e.strerror}): point "
                           "MORPH_GYM_CACHE_DIR at a writable folder") from None
    return d


def cache_root() -> Path:
    """The project cache root: ``$MORPH_GYM_CACHE_DIR`` or ``~/.cache/morph_gym``
    (:class:`CompileError` when it cannot be a folder)."""
    env = os.environ.get("MORPH_GYM_CACHE_DIR")
    root = Path(env).expanduser() if env else Path("~/.cache/morph_gym").expanduser()
    return _make_dir(root)


def cache_dir(kind: str) -> Path:
    """``<root>/<kind>``, created if needed."""
    return _make_dir(cache_root() / kind)


def _with_parent(cmd: list[str]) -> list[str]:
    """``cmd`` run so that it is killed when the process that started it dies (util-linux's
    ``setpriv --pdeathsig``, where installed): a build interrupted by SIGKILL then leaves no
    compiler writing into the cache. (A ``preexec_fn`` would do it too, but is unsafe in a
    process with threads, as the simulator's and torch's are.)"""
    setpriv = shutil.which("setpriv")
    return [setpriv, "--pdeathsig", "KILL", "--", *cmd] if setpriv else cmd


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


def content_key(*parts: Any) -> str:
    """A short hash of ``parts`` (bytes or their ``str``): the cache key of compiled code."""
    h = hashlib.sha256()
    for p in parts:
        h.update(p if isinstance(p, bytes) else str(p).encode())
        h.update(b"\0")
    return h.hexdigest()[:20]


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return f"{path.stat().st_size} {h.hexdigest()}"


def verified(so: Path) -> bool:
    """Whether ``so`` is the library this cache wrote: its size and SHA-256 match the record
    beside it (``<name>.sha256``). A truncated, emptied or replaced file does not match, and
    loading it could crash the process (SIGBUS), so it is rebuilt instead."""
    record = so.with_name(so.name + ".sha256")
    try:
        return so.is_file() and record.read_text().strip() == _digest(so)
    except OSError:
        return False


def shared_library(stem: str, generate: Callable[[str], None], what: str, verbose: bool,
                   flags: list[str] | None = None, kind: str = "casadi") -> tuple[Path, bool]:
    """``<cache>/<kind>/<stem>.so``, generated by ``generate(c_file_name)`` and compiled with gcc
    the first time (under a lock, so that concurrent processes build it once); returns
    ``(path, compiled_now)``. ``stem`` should hold a :func:`content_key` of everything that
    determines the code (sources, flags and, for ``-march=native``, :func:`cpu_model`)."""
    d = cache_dir(kind)
    so = d / f"{stem}.so"
    if verified(so):
        # a cache hit keeps nobody waiting: logged (INFO, silent unless logging is set up)
        _logger.info("%s: loading cached compiled code %s", what, so.name)
        return so, False
    if shutil.which("gcc") is None:
        raise CompileError(f"{what}: no C compiler: install gcc (e.g. apt-get install gcc) to "
                           f"build it once into {d}")
    if not os.access(d, os.W_OK):
        raise CompileError(f"{what}: {d} is not writable: point MORPH_GYM_CACHE_DIR at a "
                           "writable folder")
    with compile_lock(d):
        if verified(so):
            return so, False
        if so.exists():
            _log(f"{what}: cached {so.name} does not match its record (corrupt?); rebuilding")
        t0 = time.perf_counter()
        if verbose:
            _log(f"{what}: compiling to C (once; cached in {d}) ...")
        src = d / f"{stem}.c"
        cwd = os.getcwd()
        try:
            os.chdir(d)
            generate(src.name)
        finally:
            os.chdir(cwd)
        tmp = d / f".{so.name}.{os.getpid()}.tmp"
        cmd = ["gcc", "-fPIC", "-shared", str(src), "-o", str(tmp)] + (flags or ["-O1"]) + ["-lm"]
        try:
            proc = subprocess.run(_with_parent(cmd), capture_output=True, text=True)
        except OSError as e:
            raise CompileError(f"{what}: gcc could not run ({e}): install a working gcc") from e
        if proc.returncode:
            tmp.unlink(missing_ok=True)
            raise CompileError(f"{what}: gcc failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
        record = so.with_name(so.name + ".sha256")
        record.with_suffix(".tmp").write_text(_digest(tmp))
        # the record goes first: a reader that sees the new library also sees its record
        os.replace(record.with_suffix(".tmp"), record)
        os.replace(tmp, so)
        src.unlink(missing_ok=True)
        if verbose:
            _log(f"{what}: compiled in {time.perf_counter() - t0:.1f} s -> {so.name}")
    return so, True
