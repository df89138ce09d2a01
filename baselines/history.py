"""A state student's memory: chosen fields of its recent observations, as extra network inputs.

A student that sees one observation cannot tell a vehicle that climbs less than its commands ask
(a heavier one, weaker rotors) from the nominal one, nor which commands are still in flight
behind an actuation delay of more than one step. The expert knows both: it keeps the commands it
sent and estimates the thrust efficiency from its predictions' errors. :class:`ObsHistory` gives
a student the raw material of both estimates: the ``fields`` (default the velocity, the attitude
and the last command) of the observations ``lags`` control steps before the current one, appended
to the network input (``lags`` 1, 2, 3: the three previous observations' fields).

At an episode's start, an observation older than the episode is its first one (as the depth
student's frame stack). The same rule builds the inputs of training rows from their episode
(:meth:`ObsHistory.training`, rows of one episode contiguous and in order) and of a rollout, one
step at a time (:meth:`ObsHistory.step`, which :meth:`ObsHistory.reset` or ``episode_start``
restarts), so a policy acts on exactly the inputs it was trained on.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from morph_gym.layout import OBS

__all__ = ["HISTORY_FIELDS", "ObsHistory", "episode_firsts"]

HISTORY_FIELDS = ("velocity", "attitude", "last_command")


def episode_firsts(ep_ids: np.ndarray) -> np.ndarray:
    """Each row's episode start (the index of its episode's first row), for rows whose episodes
    are contiguous."""
    ep = np.asarray(ep_ids).reshape(-1)
    if not len(ep):
        return np.zeros(0, np.int64)
    starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
    return np.repeat(starts, np.diff(np.r_[starts, len(ep)]))


class ObsHistory:
    """The fields ``fields`` of the observations ``lags`` steps back (distinct integers >= 1),
    ``dim = len(lags) * (their entries)`` extra inputs, lag-major. Holds one rollout's recent
    observations (a row per env of a batch)."""

    def __init__(self, lags: Sequence[int], fields: Sequence[str] = HISTORY_FIELDS):
        try:
            lag_list = [int(x) for x in lags]
            ok = (len(lag_list) > 0 and all(float(x) == int(x) for x in lags)
                  and len(set(lag_list)) == len(lag_list) and min(lag_list) >= 1)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"network.history.lags: expected distinct integers >= 1, got "
                             f"{lags!r}")
        unknown = [f for f in fields if f not in OBS]
        if unknown or not len(fields) or len(set(fields)) != len(fields):
            raise ValueError(f"network.history.fields: expected distinct names of {OBS.names}, "
                             f"got {list(fields)!r}")
        self.lags = sorted(lag_list)
        self.fields = list(fields)
        self.index = np.concatenate([np.arange(OBS.start(f), OBS.start(f) + OBS.field(f).size)
                                     for f in self.fields])
        self._back = np.asarray(self.lags, np.int64)
        self.dim = len(self.lags) * len(self.index)
        self._recent: np.ndarray | None = None     # (n, max lag, k): the last observations, newest first

    def spec(self) -> dict[str, Any]:
        """What a checkpoint records to rebuild it."""
        return {"lags": list(self.lags), "fields": list(self.fields)}

    def fresh(self) -> "ObsHistory":
        """The same memory, empty."""
        return ObsHistory(self.lags, self.fields)

    def reset(self) -> None:
        """Forget the rollout (a new episode)."""
        self._recent = None

    def training(self, obs: np.ndarray, ep_ids: np.ndarray) -> np.ndarray:
        """The extra inputs ``(n, dim)`` of training rows ``obs`` ``(n, d)``, each from its own
        episode's earlier rows (``ep_ids``: rows of an episode contiguous and in order)."""
        rows = np.asarray(obs, np.float32)[:, self.index]
        j = np.arange(len(rows))
        idx = np.maximum(j[:, None] - self._back[None, :], episode_firsts(ep_ids)[:, None])
        return rows[idx].reshape(len(rows), self.dim)

    def step(self, obs: np.ndarray, episode_start: Any = None) -> np.ndarray:
        """The extra inputs ``(n, dim)`` of the rollout's current observations ``obs`` ``(n, d)``;
        then they join the memory. Rows of ``episode_start`` (and every row after
        :meth:`reset`, or when the batch size changes) start a new episode."""
        rows = np.asarray(obs, np.float32)[:, self.index]
        h = self._recent
        if h is None or len(h) != len(rows):
            h = np.repeat(rows[:, None], self.lags[-1], axis=1)
        elif episode_start is not None:
            restart = np.asarray(episode_start, bool).reshape(-1)
            if restart.any():
                h[restart] = rows[restart][:, None]
        out = h[:, self._back - 1].reshape(len(rows), self.dim)
        h[:, 1:] = h[:, :-1].copy()
        h[:, 0] = rows
        self._recent = h
        return out
