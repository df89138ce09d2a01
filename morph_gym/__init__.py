"""morph-gym: morphing quadrotors flying through restricted entrances (Gymnasium benchmark).

Importing the package registers the environment ids:

- ``MorphEntrance-v0``: a random scenario at every reset (200 steps = 10 s);
- ``MorphEntrancePaper-v0``: a fixed paper scenario (``scenario="spherical"`` by default; also
  ``"rectangular"``, ``"impassable"``, ``"impassable-1/2/3"``), 210 steps = 10.5 s.

Both have a native batched ``vector_entry_point``.
"""

from gymnasium.envs.registration import register, registry

from morph_gym.params import EnvConfig, load_config

__version__ = "0.1.0"
__all__ = ["EnvConfig", "load_config", "__version__"]

_IDS = {
    "MorphEntrance-v0": ({}, 200),
    "MorphEntrancePaper-v0": ({"scenario": "spherical"}, 210),
}
for _id, (_kwargs, _steps) in _IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="morph_gym.env:MorphEntranceEnv",
            vector_entry_point="morph_gym.vector_env:MorphEntranceVectorEnv",
            max_episode_steps=_steps,
            kwargs=_kwargs,
        )
