"""A fixed-gain observer for the expert under observation noise (pure numpy).

The env can add Gaussian noise of a declared std (``noise.observation_std``) to every observation
entry, the opening's size and the wall's thickness included. Fed raw, that noise reaches the
expert three ways: the opening it plans through changes size and place by centimetres from step
to step, its own previous command (which it knows exactly) arrives perturbed, and a perturbed
previous command looks like a new episode (the warm start is dropped and the next solve starts
cold). :class:`ObservationFilter` removes what the controller can know better than the sensor:

* ``last_command`` is the action the controller itself sent (unless the observed one differs by
  more than ``command_tol``: another policy acted, as when the expert labels a learner's states);
* the entrance's type, size and thickness are constant while the same entrance is ahead: their
  running mean since it came into view;
* the goal and entrance offsets move by the vehicle's own displacement, which the prediction
  model gives for the command applied: predicted, then corrected by a share ``gain_position`` of
  the innovation (a jump larger than ``jump`` m means a new goal or entrance: taken as observed);
* velocity, attitude and servo angles: the model's one-step prediction corrected by shares
  ``gain_velocity``, ``gain_attitude``, ``gain_arms`` of the innovation (the correction absorbs
  what the nominal model gets wrong, such as a drawn attitude lag).

A gain of 1 is the raw observation. With no declared noise the expert does not use the filter.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from morph_gym.layout import OBS, OBS_DIM

__all__ = ["ObservationFilter", "FILTER_KEYS"]

FILTER_KEYS = ("gain_position", "gain_velocity", "gain_attitude", "gain_arms", "jump")
_STATIC = ("entrance_type", "opening_size", "wall_thickness")


class ObservationFilter:
    """Observer over :data:`morph_gym.layout.OBS` (see the module docstring).

    Args:
        settings: the gains and the jump threshold (:data:`FILTER_KEYS`), each gain in (0, 1].
    """

    def __init__(self, settings: Mapping[str, Any]):
        missing = [k for k in FILTER_KEYS if k not in settings]
        if missing:
            raise ValueError(f"exact.filter: missing {missing}")
        self.gains = {}
        for name, field in (("gain_position", None), ("gain_velocity", "velocity"),
                            ("gain_attitude", "attitude"), ("gain_arms", "arms")):
            g = float(settings[name])
            if not 0.0 < g <= 1.0:
                raise ValueError(f"exact.filter.{name}: must be in (0, 1], got {g}")
            self.gains[name] = g
        self.jump = float(settings["jump"])
        if not self.jump > 0.0:
            raise ValueError(f"exact.filter.jump: must be > 0, got {self.jump}")
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new episode)."""
        self._est: np.ndarray | None = None
        self._pred: np.ndarray | None = None
        self._count = 0                    # observations of the current entrance's constants

    def predict(self, action: np.ndarray, displacement: np.ndarray, velocity: np.ndarray,
                attitude: np.ndarray, arms: np.ndarray) -> None:
        """What the next observation should be after ``action`` (the normalised action sent),
        given the model's one-step prediction of the vehicle's displacement, velocity, attitude
        and servo angles."""
        if self._est is None:
            return
        p = self._est.copy()
        for name in ("goal_offset", "entrance_offset"):
            p[OBS[name]] -= displacement
        p[OBS["velocity"]] = velocity
        p[OBS["attitude"]] = attitude
        p[OBS["arms"]] = arms
        p[OBS["last_command"]] = action
        self._pred = p

    def update(self, obs: np.ndarray, command_tol: float = np.inf) -> np.ndarray:
        """The estimate after observing ``obs`` (a new array of shape ``(OBS_DIM,)``); an
        observed last command further than ``command_tol`` from the one predicted is taken as
        observed."""
        o = np.asarray(obs, dtype=float)
        if o.shape != (OBS_DIM,):
            raise ValueError(f"obs: expected shape ({OBS_DIM},), got {o.shape}")
        if self._pred is None:
            self._est, self._count = o.copy(), 1
            return self._est.copy()
        p, e = self._pred, o.copy()
        g = self.gains
        e[OBS["goal_offset"]] = self._blend(p, o, "goal_offset", g["gain_position"])
        new_entrance = (np.any(np.round(o[OBS["entrance_type"]]) !=
                               np.round(p[OBS["entrance_type"]]))
                        or np.max(np.abs(o[OBS["entrance_offset"]] - p[OBS["entrance_offset"]]))
                        > self.jump)
        if new_entrance:
            self._count = 1
        else:
            e[OBS["entrance_offset"]] = p[OBS["entrance_offset"]] + g["gain_position"] * (
                o[OBS["entrance_offset"]] - p[OBS["entrance_offset"]])
            self._count += 1
            for name in _STATIC:
                s = OBS[name]
                e[s] = p[s] + (o[s] - p[s]) / self._count
        for name, key in (("velocity", "gain_velocity"), ("attitude", "gain_attitude"),
                          ("arms", "gain_arms")):
            e[OBS[name]] = p[OBS[name]] + g[key] * (o[OBS[name]] - p[OBS[name]])
        cmd = OBS["last_command"]
        if np.max(np.abs(o[cmd] - p[cmd])) <= command_tol:
            e[cmd] = p[cmd]
        self._est, self._pred = e, None
        return e.copy()

    def _blend(self, p: np.ndarray, o: np.ndarray, name: str, gain: float) -> np.ndarray:
        s = OBS[name]
        if np.max(np.abs(o[s] - p[s])) > self.jump:      # a new target: take it as observed
            return o[s]
        return p[s] + gain * (o[s] - p[s])
