"""A depth camera fixed to the body: a pinhole grid of rays, ray-cast exactly every frame.

Conventions (docs/sensors.md): square pixels; the optical axis along the body's +x (forward),
image up along +z, image right along -y; pixel ``(i, j)``'s centre ray along
``(1, -(j + 0.5 - W/2) / f, -(i + 0.5 - H/2) / f)`` in the camera frame, ``f = (W/2) /
tan(hfov/2)``; the camera at the body position plus ``position`` (body frame), turned with the
body. The value is the depth along the optical axis (a z-buffer, as depth cameras report), 0.0
where nothing returns within ``[min_range, max_range]``.
"""

from __future__ import annotations

import numpy as np

from morph_gym.params import DepthCamera
from morph_gym.sensors.raycast import pinhole_rays

__all__ = ["depth_rays", "depth_shape", "vertical_fov_deg"]


def depth_shape(cam: DepthCamera) -> tuple[int, int, int]:
    """The observation's shape ``(1, height, width)``."""
    return (1, cam.height, cam.width)


def depth_rays(cam: DepthCamera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The camera's rays ``(ry, rz)`` row-major, and the factor turning a ray's depth into its
    range (all ones: a depth camera reports depth)."""
    ry, rz = pinhole_rays(cam.width, cam.height, cam.hfov_deg)
    return ry, rz, np.ones_like(ry)


def vertical_fov_deg(cam: DepthCamera) -> float:
    """The vertical field of view that the square pixels give (degrees)."""
    return float(np.degrees(2.0 * np.arctan(np.tan(np.radians(0.5 * cam.hfov_deg))
                                            * cam.height / cam.width)))
