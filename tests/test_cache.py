"""Compiled-code cache: built once, verified before every load, rebuilt when corrupt."""

from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest

from morph_gym.cache import content_key, shared_library, verified

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

_SRC = "double answer(void) { return 42.0; }\n"


def _build(calls):
    def generate(name):
        calls.append(name)
        with open(name, "w") as fh:
            fh.write(_SRC)
    return shared_library(f"t_{content_key(_SRC)}", generate, "test", verbose=False,
                          kind="test")


def _answer(so):
    """Load ``so`` in a fresh process (a library mapped here must not be damaged afterwards)."""
    code = ("import ctypes, sys; lib = ctypes.CDLL(sys.argv[1]); "
            "lib.answer.restype = ctypes.c_double; print(lib.answer())")
    out = subprocess.run([sys.executable, "-c", code, str(so)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    return float(out.stdout)


@pytest.mark.parametrize("damage", ["truncate", "empty", "record"])
def test_a_corrupt_library_is_rebuilt_not_loaded(tmp_path, monkeypatch, damage):
    monkeypatch.setenv("MORPH_GYM_CACHE_DIR", str(tmp_path))
    calls = []
    so, built = _build(calls)
    assert built and verified(so) and _answer(so) == 42.0
    so2, built2 = _build(calls)
    assert so2 == so and not built2 and len(calls) == 1          # cached: no second build
    if damage == "truncate":
        so.write_bytes(so.read_bytes()[: so.stat().st_size // 2])
    elif damage == "empty":
        so.write_bytes(b"")
    else:
        so.with_name(so.name + ".sha256").unlink()
    assert not verified(so)
    so3, built3 = _build(calls)
    assert built3 and len(calls) == 2 and verified(so3)
    assert _answer(so3) == 42.0


def test_a_cache_hit_is_quiet_and_logged(tmp_path, monkeypatch, capfd, caplog):
    """A compilation says so on stderr (someone waits); loading the cached library prints
    nothing and is logged at INFO."""
    import logging

    monkeypatch.setenv("MORPH_GYM_CACHE_DIR", str(tmp_path))

    def generate(name):
        with open(name, "w") as fh:
            fh.write(_SRC)
    stem = f"q_{content_key(_SRC)}"
    shared_library(stem, generate, "quiet test", verbose=True, kind="test")
    assert "compiling" in capfd.readouterr().err
    with caplog.at_level(logging.INFO, logger="morph_gym.cache"):
        shared_library(stem, generate, "quiet test", verbose=True, kind="test")
    assert capfd.readouterr().err == ""
    assert "loading cached compiled code" in caplog.text


def _fake_gcc(tmp_path, script):
    bindir = tmp_path / "bin"
    bindir.mkdir()
    gcc = bindir / "gcc"
    gcc.write_text("#!/bin/sh\n" + script)
    gcc.chmod(0o755)
    return bindir


def test_no_or_a_failing_compiler_is_one_error_saying_what_to_install(tmp_path, monkeypatch):
    from morph_gym.cache import CompileError

    monkeypatch.setenv("MORPH_GYM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PATH", str(tmp_path / "nowhere"))
    with pytest.raises(CompileError, match="no C compiler: install gcc"):
        _build([])
    monkeypatch.setenv("PATH", str(_fake_gcc(tmp_path, "echo broken >&2; exit 1\n")))
    with pytest.raises(CompileError, match="gcc failed"):
        _build([])
    assert not any(p.suffix == ".tmp" for p in (tmp_path / "cache" / "test").iterdir())


def test_a_cache_path_that_is_a_file_names_it(tmp_path, monkeypatch):
    from morph_gym.cache import CompileError

    blocker = tmp_path / "cachefile"
    blocker.write_text("x")
    monkeypatch.setenv("MORPH_GYM_CACHE_DIR", str(blocker))
    with pytest.raises(CompileError, match=f"{blocker} .*is a file"):
        _build([])


def test_students_fall_back_to_numpy_when_gcc_fails(tmp_path, monkeypatch):
    """A gcc that fails (not only a missing one) gives the numpy forward pass, with a warning,
    and the same actions."""
    import gymnasium as gym

    import morph_gym_baselines.inference as inf
    from morph_gym_baselines.imitation import load

    env = gym.make("MorphEntrance-v0")
    ref = load("dagger", "checkpoints/dagger", env)
    obs, _ = env.reset(seed=0)
    want = ref.predict(obs)[0]
    monkeypatch.setenv("MORPH_GYM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("PATH", str(_fake_gcc(tmp_path, "exit 1\n")) + ":/usr/bin:/bin")
    monkeypatch.setattr(inf, "_warned", [])
    inf._library.cache_clear()
    with pytest.warns(RuntimeWarning, match="numpy forward pass"):
        pol = load("dagger", "checkpoints/dagger", env)
    assert np.allclose(pol.predict(obs)[0], want, atol=1e-5)
    inf._library.cache_clear()


def test_the_expert_without_gcc_and_an_empty_cache_says_what_to_install(tmp_path, monkeypatch,
                                                                       capsys):
    from morph_gym.evaluate import main

    monkeypatch.setenv("MORPH_GYM_CACHE_DIR", str(tmp_path / "empty"))
    monkeypatch.setenv("PATH", str(tmp_path / "nowhere"))
    with pytest.raises(SystemExit) as e:
        main(["--policy", "nmpc", "--episodes", "1"])
    assert e.value.code == 2 and "install gcc" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("setpriv") is None, reason="needs util-linux's setpriv")
def test_a_build_killed_with_sigkill_leaves_no_compiler_running(tmp_path):
    import os
    import signal
    import time

    pidfile = tmp_path / "gcc.pid"
    bindir = _fake_gcc(tmp_path, f"echo $$ > {pidfile}\nexec sleep 60\n")
    code = ("from morph_gym.cache import shared_library\n"
            "def generate(name):\n"
            "    open(name, 'w').write('int x;')\n"
            "shared_library('slow', generate, 'slow build', verbose=False, kind='test')\n")
    env = {**os.environ, "PATH": f"{bindir}:/usr/bin:/bin",
           "MORPH_GYM_CACHE_DIR": str(tmp_path / "cache")}
    parent = subprocess.Popen([sys.executable, "-c", code], env=env)
    try:
        for _ in range(200):
            if pidfile.exists() and pidfile.read_text().strip():
                break
            time.sleep(0.05)
        gcc = int(pidfile.read_text())
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        for _ in range(100):
            try:
                os.kill(gcc, 0)
            except ProcessLookupError:
                break
            time.sleep(0.05)
        else:
            os.kill(gcc, signal.SIGKILL)
            pytest.fail("the compiler outlived the process that started it")
    finally:
        if parent.poll() is None:
            parent.kill()
