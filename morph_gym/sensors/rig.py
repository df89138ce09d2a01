"""The sensor of an observation mode over a batch of envs: capture, rate, latency, noise.

Owns: each env's ring of the last ``latency_steps + 1`` captured frames, the capture schedule
(``rate_hz`` against the control rate: a step that is not a capture holds the previous frame),
the episode's noise key, and the one batched compiled call that renders every env's frame. The
single env (one row) and the native vector env call the same kernels, so their frames are
equal. No Gymnasium in here.
"""

from __future__ import annotations

import math
import os
import sys
from typing import Any, Mapping

import numpy as np
from numba import njit, prange

from morph_gym.core import PARALLEL_MIN_ENVS, PROBE_EVERY
from morph_gym.kernel_cache import cold_kernels, drop_stale_kernel_cache
from morph_gym.params import EnvConfig
from morph_gym.sensors.depth import depth_rays, depth_shape
from morph_gym.sensors.noise import (DEPTH_NOISE_FIELDS, TOF_NOISE_FIELDS, depth_noise,
                                     draw_key, noise_vector, tof_noise)
from morph_gym.dynamics.rigid_body import X_QUAT as RB_X_QUAT
from morph_gym.sensors.raycast import camera_pose, camera_pose_quat, cast_rays
from morph_gym.sensors.tof import tof_rays, tof_shape
from morph_gym.system import ThreadChoice

__all__ = ["SensorRig", "SENSOR_KEYS", "frame_bytes", "frame_shape", "sensor_config"]

# observation.mode -> the Dict key of its frame
SENSOR_KEYS = {"depth": "depth", "tof": "tof"}
_DEPTH, _TOF = 0, 1
# the frames may take at most this share of the memory available when the env is made
_MEMORY_SHARE = 0.5


def _available_memory() -> int:
    """Bytes of memory available now (``/proc/meminfo``), else the physical memory."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _sensor(cfg: EnvConfig) -> tuple[str, Any]:
    """The section name and config of the sensor that ``cfg``'s observation mode reads."""
    mode = cfg.observation.mode
    if mode not in SENSOR_KEYS:
        raise ValueError(f"observation.mode: {mode!r} reads no sensor")
    return mode, getattr(cfg.sensors, mode)


def sensor_config(cfg: EnvConfig) -> Any:
    """The config section (``DepthCamera`` or ``TofSensor``) of ``cfg``'s observation mode."""
    return _sensor(cfg)[1]


def frame_shape(cfg: EnvConfig) -> tuple[int, int, int]:
    """The frame shape of ``cfg``'s observation mode: ``(1, H, W)`` depth or ``(1, Z, Z)`` ToF."""
    name, sensor = _sensor(cfg)
    return depth_shape(sensor) if name == "depth" else tof_shape(sensor)


def frame_bytes(cfg: EnvConfig, num_envs: int) -> int:
    """Bytes the observation mode's frames take for ``num_envs`` envs (ring, scratch, output)."""
    if cfg.observation.mode not in SENSOR_KEYS:
        return 0
    values = int(np.prod(frame_shape(cfg), dtype=np.int64))
    return 4 * num_envs * values * (_sensor(cfg)[1].latency_steps + 2)


@njit(cache=True)
def _captures(k, per_step):
    """Whether episode step ``k`` is a capture of a sensor at ``per_step`` frames per step."""
    if k == 0 or per_step >= 1.0:
        return True
    return math.floor(k * per_step + 1e-9) > math.floor((k - 1) * per_step + 1e-9)


@njit(cache=True)
def _render(kind, state, quat, ents, n_ent, mount, ry, rz, rng_scale, group, lo, hi, noisy, prm,
            key, step, h, w, best, flag, todo, clean, origin, axes, dst):
    """One frame of one env into ``dst`` (flat): cast, then the sensor's values, then noise. The
    attitude is ``quat``'s (the rigid body's, yaw included) when it has 4 entries, else
    ``state``'s roll and pitch (the paper model's)."""
    if quat.shape[0] == 4:
        camera_pose_quat(state, quat, mount, origin, axes)
    else:
        camera_pose(state, mount, origin, axes)
    cast_rays(origin, axes, ry, rz, ents, n_ent, best, flag, todo)
    if kind == _DEPTH:
        for p in range(best.shape[0]):
            s = best[p]
            clean[p] = s if lo <= s <= hi else 0.0
        if noisy:
            depth_noise(clean, h, w, lo, hi, prm, key, step, dst.reshape((h, w)))
            return
    else:
        for z in range(dst.shape[0]):
            m = np.inf
            for r in range(z * group, (z + 1) * group):
                d = best[r] * rng_scale[r]
                if lo <= d <= hi and d < m:
                    m = d
            clean[z] = m if m < np.inf else 0.0
        if noisy:
            tof_noise(clean[:dst.shape[0]], lo, hi, prm, key, step, dst)
            return
    for p in range(dst.shape[0]):
        dst[p] = clean[p]


@njit(cache=True)
def _capture_range(a, b, kind, S, quats, ents, n_ent, touch, fresh, steps, keys, per_step, mount,
                   ry, rz, rng_scale, group, lo, hi, noisy, prm, h, w, ring, out):
    best = np.empty(ry.shape[0])
    flag = np.empty(ry.shape[0], dtype=np.uint8)
    todo = np.empty(ry.shape[0], dtype=np.int64)
    clean = np.empty(ry.shape[0])
    origin = np.empty(3)
    axes = np.empty((3, 3))
    slots = ring.shape[1]
    for i in range(a, b):
        if not touch[i]:
            continue
        k = steps[i]
        slot = k % slots
        if fresh[i] or _captures(k, per_step):
            _render(kind, S[i], quats[i], ents[i], n_ent[i], mount, ry, rz, rng_scale, group, lo,
                    hi, noisy, prm, keys[i], k, h, w, best, flag, todo, clean,
                    origin, axes, ring[i, slot])
            if fresh[i]:
                for s in range(slots):
                    if s != slot:
                        ring[i, s, :] = ring[i, slot, :]
        else:
            ring[i, slot, :] = ring[i, (k - 1) % slots, :]
        out[i, :] = ring[i, (k + 1) % slots, :]


@njit(cache=True)
def _capture_serial(kind, S, quats, ents, n_ent, touch, fresh, steps, keys, per_step, mount, ry,
                    rz, rng_scale, group, lo, hi, noisy, prm, h, w, ring, out):
    _capture_range(0, S.shape[0], kind, S, quats, ents, n_ent, touch, fresh, steps, keys,
                   per_step, mount, ry, rz, rng_scale, group, lo, hi, noisy, prm, h, w, ring, out)


@njit(cache=True, parallel=True)
def _capture_parallel(kind, S, quats, ents, n_ent, touch, fresh, steps, keys, per_step, mount,
                      ry, rz, rng_scale, group, lo, hi, noisy, prm, h, w, ring, out, n_chunks):
    n = S.shape[0]
    for c in prange(n_chunks):
        _capture_range(c * n // n_chunks, (c + 1) * n // n_chunks, kind, S, quats, ents, n_ent,
                       touch, fresh, steps, keys, per_step, mount, ry, rz, rng_scale, group, lo,
                       hi, noisy, prm, h, w, ring, out)


_announced = False


def _announce_compilation() -> None:
    """One line on stderr, once per process, when the sensor kernels are not in numba's disk
    cache yet (they compile at the first capture, so several rigs made before it would each
    find them cold)."""
    global _announced
    drop_stale_kernel_cache()
    if not _announced and cold_kernels([_capture_serial, _capture_parallel]):
        _announced = True
        print("morph-gym: compiling the sensor kernels (first run only, cached on disk) ...",
              file=sys.stderr, flush=True)


class SensorRig:
    """The sensor that ``cfg.observation.mode`` reads, for ``num_envs`` envs.

    :meth:`capture` renders (or holds) every touched env's frame after the simulator moved;
    :attr:`out` then holds each env's observed (latency-delayed) frame, shape
    ``(num_envs,) + shape``. ``ValueError`` names the field when the frames would not fit in
    memory.
    """

    def __init__(self, cfg: EnvConfig, num_envs: int):
        name, sensor = _sensor(cfg)
        self.mode, self.key = name, SENSOR_KEYS[name]
        need, have = frame_bytes(cfg, num_envs), _available_memory()
        if need > _MEMORY_SHARE * have:
            size = "width/height" if name == "depth" else "zones"
            raise ValueError(f"sensors.{name}.{size}: {num_envs} envs' frames (latency_steps "
                             f"{sensor.latency_steps}) need {need / 2**30:.2f} GiB, more than "
                             f"half of the {have / 2**30:.2f} GiB available")
        _announce_compilation()
        self.sensor = sensor
        self.shape = frame_shape(cfg)
        if name == "depth":
            self.ry, self.rz, self.rng_scale = depth_rays(sensor)
            self.group, self.kind = 1, _DEPTH
            self.prm = noise_vector(sensor.noise, DEPTH_NOISE_FIELDS)
        else:
            self.ry, self.rz, self.rng_scale = tof_rays(sensor)
            self.group, self.kind = sensor.rays_per_zone ** 2, _TOF
            self.prm = noise_vector(sensor.noise, TOF_NOISE_FIELDS)
        self.h, self.w = self.shape[1], self.shape[2]
        self.noisy = bool(sensor.noise.enabled)
        self.per_step = float(sensor.rate_hz * cfg.sim.dt)
        self.mount = np.asarray(sensor.position, dtype=float)
        self.low, self.high = float(sensor.min_range), float(sensor.max_range)
        values = self.h * self.w
        self.num_envs = num_envs
        self.ring = np.zeros((num_envs, sensor.latency_steps + 1, values), dtype=np.float32)
        self.flat = np.zeros((num_envs, values), dtype=np.float32)
        self.out = self.flat.reshape((num_envs,) + self.shape)
        self.keys = np.zeros(num_envs, dtype=np.uint64)
        self._none = np.zeros(num_envs, dtype=np.bool_)
        self._no_quats = np.zeros((num_envs, 0))
        self._threads = ThreadChoice(PROBE_EVERY)      # serial or parallel capture, by time

    def new_key(self, i: int, rng: np.random.Generator) -> None:
        """Draw env ``i``'s noise key for a new episode (nothing without noise, so the
        generator's stream is the privileged mode's)."""
        if self.noisy:
            self.keys[i] = draw_key(rng)

    def capture(self, sim: Any, steps: np.ndarray, touch: np.ndarray,
                fresh: np.ndarray | None = None) -> None:
        """Capture the frames of envs ``touch`` at episode steps ``steps`` from the simulator's
        current state; ``fresh`` envs start an episode (their whole ring is the new frame)."""
        fresh = self._none if fresh is None else fresh
        # the rigid body's attitude is its quaternion (yaw included); the paper model's, S's
        quats = (np.ascontiguousarray(sim.X[:, RB_X_QUAT:RB_X_QUAT + 4]) if sim.rigid
                 else self._no_quats)
        args = (self.kind, sim.S, quats, sim.ents, sim.n_ent, touch, fresh,
                np.ascontiguousarray(steps, dtype=np.int64), self.keys, self.per_step,
                self.mount, self.ry, self.rz, self.rng_scale, self.group,
                self.low, self.high, self.noisy, self.prm, self.h, self.w,
                self.ring, self.flat)
        if self.num_envs < PARALLEL_MIN_ENVS:
            _capture_serial(*args)
            return
        self._threads.run(_capture_serial, _capture_parallel, args)

    def snapshot(self, i: int) -> dict[str, np.ndarray]:
        """Env ``i``'s sensor state (copies): its frame ring and noise key."""
        return {"ring": self.ring[i].copy(), "key": np.uint64(self.keys[i]),
                "frame": self.flat[i].copy()}

    def check_snapshot(self, snap: Any) -> dict[str, Any]:
        """A :meth:`snapshot` checked against this rig (``ValueError`` naming the entry): the
        keys, the ring's and frame's shapes and finite values, the noise key's range."""
        if not isinstance(snap, Mapping) or set(snap) != {"ring", "key", "frame"}:
            raise ValueError("snapshot['sensor']: expected a mapping with keys ring, key, frame")
        out = {}
        for k, like in (("ring", self.ring[0]), ("frame", self.flat[0])):
            v = np.asarray(snap[k])
            if v.dtype.kind not in "iuf" or v.size != like.size or \
                    (k == "ring" and v.shape != like.shape) or not np.isfinite(v).all():
                raise ValueError(f"snapshot['sensor'][{k!r}]: expected {like.shape} finite "
                                 f"numbers, got shape {v.shape} (another sensor or latency?)")
            out[k] = v
        key = snap["key"]
        if isinstance(key, (bool, np.bool_)) or not isinstance(key, (int, np.integer)) \
                or not 0 <= int(key) < 2 ** 64:
            raise ValueError(f"snapshot['sensor']['key']: expected an unsigned 64-bit integer, "
                             f"got {key!r}")
        out["key"] = key
        return out

    def restore(self, i: int, snap: Mapping[str, Any]) -> None:
        """Put env ``i``'s sensor in the state :meth:`snapshot` recorded (checked first by
        :meth:`check_snapshot`)."""
        snap = self.check_snapshot(snap)
        self.ring[i] = np.asarray(snap["ring"], dtype=np.float32)
        self.keys[i] = np.uint64(snap["key"])
        self.flat[i] = np.asarray(snap["frame"], dtype=np.float32).reshape(self.flat[i].shape)
