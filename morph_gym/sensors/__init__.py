"""Onboard sensors: exact ray-cast depth and multi-zone time of flight, with seeded noise.

Layers, bottom up: :mod:`.raycast` (camera pose, pinhole rays, the first hit of each ray on the
walls' solids and the ground), :mod:`.noise` (counter-based random numbers, the noise models),
:mod:`.depth` and :mod:`.tof` (each sensor's rays and values), :mod:`.rig` (a batch of envs'
frames: capture schedule, latency ring, noise keys, one compiled call). The envs compose the rig
for ``observation.mode: depth | tof``; nothing here imports Gymnasium.
"""

from morph_gym.sensors.depth import depth_rays, depth_shape, vertical_fov_deg
from morph_gym.sensors.raycast import camera_pose, cast_rays, focal_length, pinhole_rays
from morph_gym.sensors.rig import (SENSOR_KEYS, SensorRig, frame_bytes, frame_shape,
                                   sensor_config)
from morph_gym.sensors.tof import tof_rays, tof_shape

__all__ = ["SensorRig", "SENSOR_KEYS", "frame_bytes", "frame_shape", "sensor_config", "camera_pose",
           "cast_rays", "pinhole_rays", "focal_length", "depth_rays", "depth_shape",
           "vertical_fov_deg", "tof_rays", "tof_shape"]
