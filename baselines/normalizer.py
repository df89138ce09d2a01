"""Standardisation of a learner's inputs and outputs (the statistics travel with its weights).

Owns :class:`Normalizer` and the clip of standardised observations; the MLP students
(:mod:`morph_gym_baselines.imitation`) and the depth student (:mod:`morph_gym_baselines.depth`)
share them. Imports numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["Normalizer", "OBS_CLIP"]

OBS_CLIP = 10.0                     # standardised observations are clipped to +-10


class Normalizer:
    """Per-dimension standardisation ``(x - mean) / std``.

    ``std`` is floored at ``eps`` (a dimension that never varies in the data, e.g. a one-hot that
    is always 0, must not blow up at test time); ``clip`` bounds the standardised value (as SB3's
    ``VecNormalize``), ``None`` for no bound. :meth:`denormalize` inverts :meth:`normalize` for
    values inside the clip range.
    """

    def __init__(self, mean: np.ndarray, std: np.ndarray, eps: float = 1e-2,
                 clip: float | None = None):
        self.mean = np.asarray(mean, dtype=np.float32)
        self.std = np.maximum(np.asarray(std, dtype=np.float32), np.float32(eps))
        self.clip = clip

    @classmethod
    def fit(cls, x: np.ndarray, eps: float = 1e-2, clip: float | None = None) -> "Normalizer":
        """Statistics of the rows of ``x``."""
        x = np.asarray(x, dtype=np.float64)
        return cls(x.mean(axis=0), x.std(axis=0), eps, clip)

    def normalize(self, x: np.ndarray) -> np.ndarray:
        z = (np.asarray(x, dtype=np.float32) - self.mean) / self.std
        if self.clip is not None:
            z = np.clip(z, -self.clip, self.clip)
        return z.astype(np.float32)

    def denormalize(self, z: np.ndarray) -> np.ndarray:
        return (np.asarray(z, dtype=np.float32) * self.std + self.mean).astype(np.float32)

    def state(self) -> dict[str, list[float]]:
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}
