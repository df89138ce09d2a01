"""morph-gym: morphing quadrotors flying through restricted entrances (Gymnasium benchmark).

Importing the package registers the environment ids:

- ``MorphEntrance-v0``: a random scenario at every reset (10 s episodes);
- ``MorphEntrancePaper-v0``: a fixed paper scenario (``scenario="spherical"`` by default; also
  ``"rectangular"``, ``"impassable"``, ``"impassable-1/2/3"``) with the packaged ``paper``
  configuration (10.5 s episodes).

Both have a native batched ``vector_entry_point``. The time limit is the config's
``sim.episode_seconds`` over ``sim.dt``, applied by the envs themselves (so no ``TimeLimit``
wrapper is registered and a changed ``dt`` keeps the episode's duration).
"""

from gymnasium.envs.registration import register, registry

from morph_gym.params import EnvConfig, load_config

__version__ = "0.1.0"
__all__ = ["EnvConfig", "load_config", "__version__"]

_IDS = {
    "MorphEntrance-v0": {},
    "MorphEntrancePaper-v0": {"scenario": "spherical", "config": "paper"},
}
for _id, _kwargs in _IDS.items():
    if _id not in registry:
        register(
            id=_id,
            entry_point="morph_gym.env:MorphEntranceEnv",
            vector_entry_point="morph_gym.vector_env:MorphEntranceVectorEnv",
            kwargs=_kwargs,
        )
