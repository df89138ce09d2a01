"""Facts about this machine and the process's thread pools, for result tables and fair timing.

Owns: the machine description written next to every measured number, and pinning compute
libraries to one thread. Never imports torch at module level (the core installs without it).
"""

from __future__ import annotations

import os
import platform
import sys

import numpy as np

__all__ = ["machine_description", "cpu_model", "pin_torch_threads", "progress",
           "TorchThreadGuard"]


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
