"""Sensor noise, seeded and counter-based: the same numbers in the single and the vector env.

Owns: the random numbers of the sensors (a hash of the episode's key, the capture step and the
pixel, so that no generator state is shared between envs or threads) and the noise models of
the depth camera and the time-of-flight sensor. Docs/sensors.md gives the models' sources.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["uniform", "normal", "depth_noise", "tof_noise", "draw_key", "DEPTH_NOISE_FIELDS",
           "TOF_NOISE_FIELDS", "noise_vector"]

# The noise parameters as the kernels read them, in this order (sensors.<name>.noise fields).
DEPTH_NOISE_FIELDS = ("std_coeff", "edge_threshold", "edge_dropout", "dropout", "quantization")
TOF_NOISE_FIELDS = ("range_std", "dropout", "quantization")
# streams of one pixel's numbers
_S_DROP, _S_EDGE, _S_N1, _S_N2 = 0, 1, 2, 3

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_GOLD = np.uint64(0x9E3779B97F4A7C15)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)


def draw_key(rng: np.random.Generator) -> np.uint64:
    """An episode's noise key, one draw from the env's generator."""
    return np.uint64(rng.integers(0, 2 ** 63, dtype=np.int64))


def noise_vector(noise, names: tuple[str, ...]) -> np.ndarray:
    """A noise section's parameters as a vector, in the kernels' order ``names``."""
    return np.array([float(getattr(noise, n)) for n in names])


@njit(cache=True)
def _mix(x):
    # splitmix64's finaliser
    x = (x ^ (x >> _S30)) * _M1
    x = (x ^ (x >> _S27)) * _M2
    return x ^ (x >> _S31)


@njit(cache=True)
def uniform(key, step, index, stream):
    """A uniform number in [0, 1) from the key, the capture step, the pixel and the stream."""
    x = _mix(key + _GOLD * np.uint64(step + 1))
    x = _mix(x ^ (np.uint64(4 * index + stream) * _GOLD))
    return float(x >> _S11) * (1.0 / 9007199254740992.0)


@njit(cache=True)
def normal(key, step, index):
    """A standard normal number (Box-Muller on two of the pixel's uniforms)."""
    u1 = 1.0 - uniform(key, step, index, _S_N1)          # (0, 1]
    u2 = uniform(key, step, index, _S_N2)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True)
def _quantize(z, q):
    return z if q <= 0.0 else math.floor(z / q + 0.5) * q


@njit(cache=True)
def _is_edge(clean, i, j, h, w, thr):
    """Whether pixel ``(i, j)`` (valid) has a 4-neighbour that is invalid or off by more than
    ``thr`` relative: a depth discontinuity, where stereo matching fails."""
    z = clean[i * w + j]
    for di, dj in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        a, b = i + di, j + dj
        if 0 <= a < h and 0 <= b < w:
            q = clean[a * w + b]
            if q <= 0.0 or abs(q - z) > thr * min(q, z):
                return True
    return False


@njit(cache=True)
def depth_noise(clean, h, w, lo, hi, prm, key, step, out):
    """``out`` (``h x w``) = the noisy image of the clean depth ``clean`` (flat, 0 = invalid):
    invalid at discontinuities with probability ``edge_dropout`` and anywhere with ``dropout``;
    else ``z + std_coeff z^2 N(0, 1)`` quantised, 0 outside ``[lo, hi]``. ``prm`` in
    :data:`DEPTH_NOISE_FIELDS` order."""
    coeff, thr, p_edge, p_drop, q = prm[0], prm[1], prm[2], prm[3], prm[4]
    for i in range(h):
        for j in range(w):
            p = i * w + j
            z = clean[p]
            v = 0.0
            if z > 0.0:
                drop = uniform(key, step, p, _S_DROP) < p_drop
                if not drop and p_edge > 0.0 and _is_edge(clean, i, j, h, w, thr):
                    drop = uniform(key, step, p, _S_EDGE) < p_edge
                if not drop:
                    v = _quantize(z + coeff * z * z * normal(key, step, p), q)
                    if v < lo or v > hi:
                        v = 0.0
            out[i, j] = v


@njit(cache=True)
def tof_noise(clean, lo, hi, prm, key, step, out):
    """``out`` (flat zones) = the noisy ranges of ``clean`` (0 = no return): a zone drops with
    probability ``dropout``, else ``r (1 + range_std N(0, 1))`` quantised, 0 outside
    ``[lo, hi]``. ``prm`` in :data:`TOF_NOISE_FIELDS` order."""
    sd, p_drop, q = prm[0], prm[1], prm[2]
    for p in range(clean.shape[0]):
        r = clean[p]
        v = 0.0
        if r > 0.0 and uniform(key, step, p, _S_DROP) >= p_drop:
            v = _quantize(r * (1.0 + sd * normal(key, step, p)), q)
            if v < lo or v > hi:
                v = 0.0
        out[p] = v
