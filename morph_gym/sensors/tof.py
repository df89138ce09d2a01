"""A multi-zone time-of-flight sensor (like a VL53L5CX): ``zones x zones`` ranges.

Each zone covers an equal square of the field of view and reports the nearest return among
``rays_per_zone x rays_per_zone`` rays spread over it (the sensor's closest-target mode): the
range along the ray (time of flight measures range, not depth), 0.0 where no ray returns within
``[min_range, max_range]``. The pose and axes are the depth camera's (:mod:`.depth`).
"""

from __future__ import annotations

import numpy as np

from morph_gym.params import TofSensor
from morph_gym.sensors.raycast import pinhole_rays

__all__ = ["tof_rays", "tof_shape"]


def tof_shape(tof: TofSensor) -> tuple[int, int, int]:
    """The observation's shape ``(1, zones, zones)``."""
    return (1, tof.zones, tof.zones)


def tof_rays(tof: TofSensor) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rays ``(ry, rz)`` zone by zone (zone ``(a, b)`` row-major, its rays contiguous), and
    each ray's length per unit depth (depth -> range)."""
    z, r = tof.zones, tof.rays_per_zone
    n = z * r
    ry, rz = pinhole_rays(n, n, tof.fov_deg)
    # fine grid (row, col) -> (zone row, zone col, sub row, sub col)
    order = np.arange(n * n).reshape(z, r, z, r).transpose(0, 2, 1, 3).ravel()
    ry, rz = ry[order], rz[order]
    return ry, rz, np.sqrt(1.0 + ry * ry + rz * rz)
