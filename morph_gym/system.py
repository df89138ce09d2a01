"""Facts about this machine and the process's thread pools, for result tables and fair timing.

Owns: the machine description written next to every measured number, pinning compute
libraries to one thread, the thread defaults set at import (:func:`apply_thread_defaults`) and the
per-call choice between a kernel's serial and parallel versions (:class:`ThreadChoice`). Never
imports torch or numba at module level (the core installs without torch; the thread defaults must
be in the environment before numba loads its OpenMP runtime).
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np

__all__ = ["machine_description", "cpu_model", "pin_torch_threads", "progress",
           "TorchThreadGuard", "THREAD_DEFAULTS", "apply_thread_defaults", "thread_description",
           "ThreadChoice"]

# Set at ``import morph_gym`` unless the user set the variable (or one that does its job):
# OpenMP workers sleep between parallel loops instead of spinning. Spinning workers take the CPU
# from any other process, and a loop waits for a worker the OS has descheduled: beside one busy
# process numba's omp layer stepped 1024 envs at 0.6M env-steps/s spinning, 1.2M sleeping (one
# thread: 0.9M; AMD EPYC, 2 cores). Idle it costs about 8 % (2.0M against 2.2M).
THREAD_DEFAULTS = {"OMP_WAIT_POLICY": "passive"}
# A variable the user set here also decides the wait, so none is set then: libgomp's spin count
# and Intel OpenMP's block time.
_WAIT_VARIABLES = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME")
_applied: dict[str, str] = {}


def apply_thread_defaults(environ=None) -> dict[str, str]:
    """Put :data:`THREAD_DEFAULTS` into ``environ`` (``os.environ``) where the user set nothing
    that decides the same thing; returns what was set. Effective only before the OpenMP runtime is
    loaded (numba loads it when it launches its threads; torch when it is imported)."""
    env = os.environ if environ is None else environ
    done = {}
    if not any(v in env for v in _WAIT_VARIABLES):
        for k, v in THREAD_DEFAULTS.items():
            env[k] = done[k] = v
    if environ is None:
        _applied.update(done)
    return done


def thread_description() -> str:
    """numba's threading layer and thread count, and the wait policy, with where it came from:
    e.g. ``numba threading layer omp, 2 threads, OMP_WAIT_POLICY=passive (morph-gym default)``.
    Launches numba's threads."""
    import numba

    with TorchThreadGuard():
        threads = numba.get_num_threads()
        layer = numba.threading_layer()
    wait = [f"{v}={os.environ[v]}" for v in _WAIT_VARIABLES if v in os.environ]
    source = "morph-gym default" if _applied else "set by the user"
    return (f"numba threading layer {layer}, {threads} threads, "
            + (f"{', '.join(wait)} ({source})" if wait else "OpenMP wait policy unset"))


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or the platform's processor string."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_description() -> str:
    """CPU model, cores, numba threads and library versions, for result tables."""
    import gymnasium as gym
    import numba

    with TorchThreadGuard():          # asking numba launches its thread pool
        threads = numba.get_num_threads()
    return (f"{cpu_model()}, {os.cpu_count()} cores, numba threads {threads}, "
            f"Python {platform.python_version()}, numpy {np.__version__}, "
            f"gymnasium {gym.__version__}")


def pin_torch_threads(n: int = 1) -> None:
    """Pin torch's intra-op pool to ``n`` threads if torch is loaded or installed.

    Every controller is timed on one thread (CasADi's solvers use one), and SB3 trains fastest on
    small networks with one thread. A process without torch is left alone.
    """
    if "torch" not in sys.modules:
        try:
            import torch  # noqa: F401
        except ImportError:
            return
    import torch

    torch.set_num_threads(n)


def progress(iterable, *, desc: str, unit: str = "it", total: int | None = None,
             disable: bool = False):
    """A tqdm progress bar over ``iterable`` when tqdm is installed (it is with the ``baselines``
    extra), else the iterable itself with one line on stderr at the start."""
    try:
        from tqdm import tqdm
    except ImportError:
        if not disable:
            print(f"{desc}: {total if total is not None else len(iterable)} {unit} ...",
                  file=sys.stderr, flush=True)
        return iterable
    return tqdm(iterable, desc=desc, unit=unit, total=total, disable=disable)


class TorchThreadGuard:
    """Keeps torch's intra-op thread count across a call into numba's parallel kernels.

    numba's OpenMP threading layer sets the calling thread's OpenMP thread count when it launches
    a parallel loop; torch reads the same setting, so a process that pinned torch to one thread
    would find it at numba's count after one vector-env step (and a small network's train step
    ~20x slower while both pools spin). The guard restores torch's count after the call. It costs
    two attribute reads when torch is loaded and nothing when it is not; it never imports torch.
    """

    __slots__ = ("_torch", "_n")

    def __enter__(self) -> "TorchThreadGuard":
        self._torch = sys.modules.get("torch")
        self._n = self._torch.get_num_threads() if self._torch is not None else 0
        return self

    def __exit__(self, *exc) -> None:
        if self._torch is not None and self._torch.get_num_threads() != self._n:
            self._torch.set_num_threads(self._n)


class ThreadChoice:
    """Chooses, call by call, between a kernel's serial and parallel versions by their recent
    times (each caller keeps its own choice).

    The parallel kernels split the batch into fixed chunks, so both give bit-identical results and
    the choice changes only the speed. :meth:`parallel` says which to run next; :meth:`done`
    takes the call's start time. The first call of each is not timed (it loads the kernel, and
    the first parallel one launches the thread pool). The running one's estimate is a moving
    average of its calls; after ``probe_every`` calls the other one runs once and its time
    replaces its estimate. A probe that loses doubles the wait for the next one (up to
    ``16 * probe_every`` calls), so a losing kernel costs little; a switch resets it. A busy
    machine (threads descheduled, or fewer CPUs free than threads) or a batch too small to share
    makes the serial kernel faster; idle and large, the parallel one.
    """

    __slots__ = ("probe_every", "_est", "_seen", "_every", "_left", "_mode", "_probe")

    def __init__(self, probe_every: int = 50):
        self.probe_every = probe_every
        self._est = [0.0, 0.0]           # seconds per call: serial, parallel
        self._seen = [0, 0]
        self._every = self._left = probe_every
        self._mode = 1
        self._probe = False

    def _best(self) -> int:
        return 1 if self._est[1] <= self._est[0] else 0

    def parallel(self) -> bool:
        """Whether the next call should run the parallel kernel."""
        seen = self._seen
        self._probe = False
        if seen[1] < 2:
            mode = 1
        elif seen[0] < 2:
            mode = 0
        else:
            mode = self._best()
            self._left -= 1
            if self._left <= 0:
                mode, self._probe = 1 - mode, True
        self._mode = mode
        return mode == 1

    def done(self, t0: float) -> None:
        """Record the call that :meth:`parallel` chose and that started at ``t0``
        (``time.perf_counter()``)."""
        dt = time.perf_counter() - t0
        m = self._mode
        n = self._seen[m]
        self._seen[m] = n + 1
        if n == 0:
            return
        if n == 1:
            self._est[m] = dt            # its first timed call
            return
        best = self._best()
        if self._probe:
            self._est[m] = dt
            won = self._best() == m
            self._every = self.probe_every if won else min(2 * self._every,
                                                           16 * self.probe_every)
            self._left = self._every
        else:
            self._est[m] += 0.25 * (dt - self._est[m])
            if self._best() != best:     # the running one became the slower: switch now
                self._every = self._left = self.probe_every

    def run(self, serial, parallel, args: tuple) -> None:
        """Run a batched kernel pair as chosen: ``serial(*args)``, or ``parallel(*args,
        chunks)`` on numba's threads (4 chunks a thread); one thread always runs ``serial``.
        torch's thread count is kept (:class:`TorchThreadGuard`)."""
        import numba

        with TorchThreadGuard():      # numba.get_num_threads() launches the pool too
            threads = numba.get_num_threads()
            if threads == 1:
                serial(*args)
                return
            t0 = time.perf_counter()
            if self.parallel():
                parallel(*args, 4 * threads)
            else:
                serial(*args)
            self.done(t0)

    @property
    def estimates(self) -> tuple[float, float]:
        """Recent seconds per call of the serial and the parallel kernel (0 until timed)."""
        return self._est[0], self._est[1]
