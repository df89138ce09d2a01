"""A compiled forward pass for the imitation policies' single-observation ``predict``.

A learned controller acts on one observation per control step. In numpy that costs about 2-3 us
per array operation on this machine, so even a small MLP spends most of its time in overhead;
``mlp_forward.c`` does the whole pass (standardisation, every layer of every ensemble member,
averaging, clipping) in one ctypes call. It is compiled once per machine with the system C
compiler (``-O3 -march=native``) and cached by content under ``<cache>/inference``
(:mod:`morph_gym.cache`). Without a C compiler the policies fall back to numpy (same
actions to float32 rounding, only slower) and say so once.
"""

from __future__ import annotations

import ctypes
import functools
import shutil
import warnings
from importlib import resources
from typing import NamedTuple

import numpy as np

from morph_gym.cache import CompileError, content_key, cpu_model, shared_library

__all__ = ["ACTIVATION_CODES", "CompiledForward", "Int8Weights", "WEIGHT_FORMATS",
           "compiler_available", "quantize_int8"]

WEIGHT_FORMATS = ("float32", "int8")


X_STEPS = 32767          # an integer layer's input: int16 steps of bound / X_STEPS


class Int8Weights(NamedTuple):
    """A layer as integers: int8-valued weights ``q`` ``(members, n_in, n_out)`` with one float32
    ``scale`` per member and output (``W ~ q * scale``), applied to its input quantised to int16
    steps of ``bound / X_STEPS`` (``|input| <= bound``: the clipped standardised observation, or
    a tanh layer's output). The sums are exact integers, so the compiled and numpy passes agree
    to the rounding of the input's quantisation."""
    q: np.ndarray
    scale: np.ndarray
    bound: float

    @property
    def inverse_step(self) -> np.float32:
        """What the input is multiplied by before rounding."""
        return np.float32(X_STEPS / self.bound)

    @property
    def out_scale(self) -> np.ndarray:
        """``(members, n_out)``: the integer sums' scale to the layer's output."""
        return (self.scale * np.float32(self.bound / X_STEPS)).astype(np.float32)

    def matmul(self, h: np.ndarray) -> np.ndarray:
        """``h @ W`` as the compiled pass computes it; ``h``: ``(members, n, n_in)``."""
        xq = np.rint(np.clip(h * self.inverse_step, -X_STEPS, X_STEPS)).astype(np.int64)
        acc = np.matmul(xq, self.q.astype(np.int64))
        return acc.astype(np.float32) * self.out_scale[:, None, :]


def quantize_int8(w: np.ndarray, bound: float) -> Int8Weights:
    """Symmetric per-output quantisation of ``(members, n_in, n_out)`` weights for inputs within
    ``+-bound``: each column's largest magnitude maps to 127, so every weight is within half a
    step (``scale / 2``) of its int8 value times the scale."""
    w = np.asarray(w, np.float32)
    if not (np.isfinite(bound) and bound > 0):
        raise ValueError(f"bound: expected a finite input bound > 0, got {bound}")
    if w.shape[1] * X_STEPS * 127 >= 2**31:
        raise ValueError(f"w: {w.shape[1]} inputs could overflow the int32 sums (at most 516)")
    top = np.abs(w).max(axis=1)
    scale = np.where(top > 0.0, top / 127.0, 1.0).astype(np.float32)
    q = np.clip(np.rint(w / scale[:, None, :]), -127, 127).astype(np.int8)
    return Int8Weights(q, scale, float(bound))


ACTIVATION_CODES = {"tanh": 0, "relu": 1, "elu": 2}
_FLAGS = ("-O3", "-march=native")
_warned: list[bool] = []


def compiler_available() -> bool:
    """Whether ``gcc`` is on the PATH (the compiled forward pass needs it once)."""
    return shutil.which("gcc") is not None


@functools.cache
def _library(flags: tuple[str, ...] = _FLAGS) -> ctypes.CDLL:
    src = resources.files("morph_gym_baselines").joinpath("mlp_forward.c").read_text()

    def generate(name: str) -> None:
        with open(name, "w") as fh:
            fh.write(src)

    so, _ = shared_library(f"mlp_{content_key(src, list(flags), cpu_model())}", generate,
                           "imitation policy forward pass", verbose=False, flags=list(flags),
                           kind="inference")
    lib = ctypes.CDLL(str(so))
    fp, ip = ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_int)
    lib.morph_mlp_create.restype = ctypes.c_void_p
    lib.morph_mlp_create.argtypes = [ctypes.c_int, ctypes.c_int, ip, fp, ctypes.c_longlong,
                                     ctypes.c_void_p, ctypes.c_longlong, ip, fp, fp,
                                     ctypes.c_float, ctypes.c_int]
    lib.morph_mlp_forward.restype = ctypes.c_int
    lib.morph_mlp_forward.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    lib.morph_mlp_free.argtypes = [ctypes.c_void_p]
    return lib


class CompiledForward:
    """``f(obs) -> action``: one observation ``(n_in,)`` through an (ensemble of) MLP(s).

    ``weights[l]``: ``(members, n_in_l, n_out_l)`` float, or :class:`Int8Weights` of that shape;
    ``biases[l]``: ``(members, n_out_l)``, the network already holding any folded output scaling.
    The input is ``obs * scale - shift``, clipped to ``+-clip`` (``None``: no clipping); the
    output is the members' mean clipped to [-1, 1]. ``flags``: gcc's flags for the pass (default
    ``-O3 -march=native``; every build with fused multiply-adds gives the same actions). Raises
    ``RuntimeError`` if the code cannot be compiled.
    """

    def __init__(self, weights: list[np.ndarray], biases: list[np.ndarray], scale: np.ndarray,
                 shift: np.ndarray, clip: float | None, activation: str,
                 flags: tuple[str, ...] = _FLAGS):
        if activation not in ACTIVATION_CODES:
            raise ValueError(f"activation: expected one of {sorted(ACTIVATION_CODES)}, "
                             f"got {activation!r}")
        shapes = [w.q.shape if isinstance(w, Int8Weights) else w.shape for w in weights]
        members = shapes[0][0]
        sizes = [shapes[0][1]] + [sh[2] for sh in shapes]
        for i, (w, sh, b) in enumerate(zip(weights, shapes, biases)):
            if sh != (members, sizes[i], sizes[i + 1]) or b.reshape(members, -1).shape != (
                    members, sizes[i + 1]):
                raise ValueError(f"layer {i}: inconsistent shapes {sh}, {b.shape}")
            if isinstance(w, Int8Weights) and (w.q.dtype != np.int8
                                               or w.scale.shape != (members, sizes[i + 1])):
                raise ValueError(f"layer {i}: integer weights need q int8 {sh} and scale "
                                 f"{(members, sizes[i + 1])}, got {w.q.dtype}, {w.scale.shape}")
        blocks, qblocks = [], []
        for k in range(members):
            for w, b in zip(weights, biases):
                bias = np.asarray(b, np.float32).reshape(members, -1)[k]
                if isinstance(w, Int8Weights):
                    blocks += [np.array([w.inverse_step], np.float32), w.out_scale[k], bias]
                    qk = w.q[k]
                    if len(qk) % 2:                       # pairs of inputs: pad an odd width
                        qk = np.concatenate([qk, np.zeros((1, qk.shape[1]), np.int8)])
                    qblocks.append(qk.reshape(-1, 2, qk.shape[1]).transpose(0, 2, 1).ravel())
                else:
                    blocks += [np.ascontiguousarray(w[k], np.float32).ravel(), bias]
        params = np.ascontiguousarray(np.concatenate(blocks), np.float32)
        qparams = np.ascontiguousarray(np.concatenate(qblocks) if qblocks else np.zeros(0),
                                       np.int8)
        quant = (ctypes.c_int * len(weights))(*[isinstance(w, Int8Weights) for w in weights])
        self.n_in, self.n_out = sizes[0], sizes[-1]
        lib = _library(tuple(flags))
        fp = ctypes.POINTER(ctypes.c_float)
        c_sizes = (ctypes.c_int * len(sizes))(*sizes)
        sc = np.ascontiguousarray(scale, np.float32)
        sh = np.ascontiguousarray(shift, np.float32)
        if sc.shape != (self.n_in,) or sh.shape != (self.n_in,):
            raise ValueError(f"scale/shift: expected shape ({self.n_in},)")
        handle = lib.morph_mlp_create(members, len(weights), c_sizes, params.ctypes.data_as(fp),
                                      params.size, qparams.ctypes.data, qparams.size, quant,
                                      sc.ctypes.data_as(fp), sh.ctypes.data_as(fp),
                                      float(clip) if clip is not None else 0.0,
                                      ACTIVATION_CODES[activation])
        if not handle:
            raise MemoryError("morph_mlp_create: out of memory")
        self._lib, self._handle = lib, ctypes.c_void_p(handle)
        self._x = np.zeros(self.n_in, np.float32)
        self._y = np.zeros(self.n_out, np.float32)
        self._px, self._py = self._x.ctypes.data, self._y.ctypes.data
        self._forward = lib.morph_mlp_forward

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        self._x[:] = obs
        return self.run()

    @property
    def input(self) -> np.ndarray:
        """The pass's input buffer ``(n_in,)`` float32: fill it, then :meth:`run`."""
        return self._x

    def run(self) -> np.ndarray:
        """The action for what :attr:`input` holds."""
        if self._forward(self._handle, self._px, self._py):   # the C checks finiteness
            raise ValueError(f"obs: non-finite values {self._x.tolist()}")
        return self._y.copy()

    def __del__(self) -> None:
        handle = getattr(self, "_handle", None)
        if handle:
            self._lib.morph_mlp_free(handle)
            self._handle = None


def try_compile(*args, **kwargs) -> CompiledForward | None:
    """A :class:`CompiledForward`, or ``None`` (with one warning saying why) if it cannot be
    built here: no gcc, a gcc that fails, a cache folder that cannot be written."""
    try:
        return CompiledForward(*args, **kwargs)
    except CompileError as e:
        if not _warned:
            warnings.warn(f"{e}; imitation policies use the slower numpy forward pass",
                          RuntimeWarning, stacklevel=2)
            _warned.append(True)
        return None


def main(argv: list[str] | None = None) -> int:
    """``python -m morph_gym_baselines.inference CKPT...``: microseconds per ``predict`` of each
    checkpoint (one thread), compiled and numpy: along the observations of one episode the policy
    flies (its env: the standard tier, or the irregular one for a wall observation; the student's
    own passability search at each new opening included), and on one observation repeated (the
    forward pass alone, caches hot)."""
    import argparse
    import time
    from pathlib import Path

    import gymnasium as gym

    import morph_gym
    from morph_gym.layout import OBS_WALL
    from morph_gym.system import machine_description, pin_torch_threads
    from morph_gym_baselines import load_policy

    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.inference",
                                 description=main.__doc__)
    ap.add_argument("checkpoints", nargs="+", type=Path, help="BC/DAgger .pt files or run dirs")
    ap.add_argument("--calls", type=int, default=20_000, help="predicts per timing")
    ap.add_argument("--seed", type=int, default=9000, help="the episode's reset seed")
    args = ap.parse_args(argv)
    pin_torch_threads(1)
    print(f"machine: {machine_description()}; {args.calls} calls each")
    print("| checkpoint | networks | hidden | compiled us / predict, along an episode | "
          "compiled, one observation | numpy, along an episode |")
    print("|---|---:|---|---:|---:|---:|")
    for ck in args.checkpoints:
        policy = load_policy("bc" if (ck / "bc.pt").is_file() else "dagger", ck)
        wall = policy.obs_dim == OBS_WALL.dim
        env = gym.make(morph_gym.TIERS["irregular" if wall else "standard"])
        obs, _ = env.reset(seed=args.seed)
        episode, done = [], False
        while not done:
            episode.append(np.asarray(obs, np.float32))
            obs, _, term, trunc, _ = env.step(policy.predict(obs)[0])
            done = term or trunc

        def per_call(compiled: bool, one: bool) -> float:
            policy.compiled = compiled
            n = args.calls if compiled else max(1, args.calls // 4)
            seq = [episode[0]] * len(episode) if one else episode
            for o in seq[:200]:                          # warm caches and the allocator
                policy.predict(o)
            done, t0 = 0, time.perf_counter()
            while done < n:
                if policy.plan is not None and not one:  # every pass searches as a flight does
                    policy.plan.planner.forget()
                for o in seq[:n - done]:
                    policy.predict(o)
                done += min(len(seq), n - done)
            return (time.perf_counter() - t0) / n * 1e6

        row = [per_call(True, False), per_call(True, True), per_call(False, False)]
        hidden = "x".join(str(w) for w in policy.model.hidden)
        print(f"| {ck} | {len(policy.networks)} | {hidden} | {row[0]:.1f} | {row[1]:.1f} | "
              f"{row[2]:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
