"""A Minari storage backend on the standard library and numpy: ``data_format="zip-lzma"``.

Minari 0.5 keeps its own storages behind extras (``hdf5`` needs h5py, ``arrow``/``parquet`` need
pyarrow); this one needs neither, so a Minari dataset of morph-gym opens wherever the baselines are
installed. Importing this module registers the format with Minari (``minari.load_dataset`` then
opens such a dataset); :mod:`morph_gym_baselines.dataset` and the package import it.

On disk, inside Minari's ``<dataset>/data`` folder next to Minari's ``metadata.json``:

- ``episodes.json``: the episodes' metadata (``id``, ``total_steps``, ``seed``, ``options`` and
  whatever :meth:`update_episode_metadata` added) and where each episode is stored;
- ``chunk-NNNNN.zip``: one file per :meth:`update_episodes` call, holding its episodes
  concatenated: ``observations``, ``actions``, ``rewards``, ``terminations``, ``truncations`` and
  ``infos/<key>`` (nested info dicts as ``infos/<key>/<subkey>``), as ``index.json`` describes
  (dtype, shape, steps per episode). Each array is stored column by column with its bytes
  shuffled (every value's first byte, then every second byte, ...) and LZMA-compressed: the
  shuffle groups the slowly varying exponent bytes of the floats, which LZMA then compresses
  about 15 % better than a plain ``np.savez_compressed``. The data is exact (lossless).

Observation and action spaces: ``Box``, ``Discrete``, ``MultiDiscrete``, ``MultiBinary`` (flat
arrays); ``Dict``/``Tuple`` spaces raise ``ValueError``.
"""

from __future__ import annotations

import json
import pathlib
import zipfile
from typing import Any, Iterable, Iterator, Mapping

import gymnasium as gym
import numpy as np
from minari.data_collector.episode_buffer import EpisodeBuffer
from minari.dataset import _storages
from minari.dataset.minari_storage import MinariStorage

__all__ = ["ZipLzmaStorage", "FORMAT", "register"]

FORMAT = "zip-lzma"
_EPISODES = "episodes.json"
_ARRAY_SPACES = (gym.spaces.Box, gym.spaces.Discrete, gym.spaces.MultiDiscrete,
                 gym.spaces.MultiBinary)


def _encode(a: np.ndarray) -> bytes:
    """Column-major, byte-shuffled bytes of ``a`` (rows on the first axis)."""
    a = np.ascontiguousarray(a)
    cols = np.ascontiguousarray(a.reshape(len(a), -1).T) if a.ndim > 1 else a
    return cols.view(np.uint8).reshape(-1, a.dtype.itemsize).T.tobytes()


def _decode(raw: bytes, dtype: np.dtype, shape: tuple[int, ...]) -> np.ndarray:
    """Inverse of :func:`_encode`."""
    dtype = np.dtype(dtype)
    b = np.frombuffer(raw, np.uint8).reshape(dtype.itemsize, -1).T
    flat = np.ascontiguousarray(b).view(dtype).reshape(-1)
    if flat.size == 0:
        return np.empty(shape, dtype)
    if len(shape) > 1:
        rows = shape[0]
        return np.ascontiguousarray(flat.reshape(-1, rows).T).reshape(shape)
    return flat.reshape(shape)


def _flatten(infos: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in infos.items():
        if "/" in str(k):
            raise ValueError(f"infos: key {k!r} contains '/' (the nesting separator)")
        if isinstance(v, Mapping):
            out.update(_flatten(v, f"{prefix}{k}/"))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _unflatten(flat: Mapping[str, np.ndarray]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, v in flat.items():
        node = out
        *parents, last = key.split("/")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = v
    return out


def _column(values: Any, name: str, dtype: Any = None) -> np.ndarray:
    a = np.asarray(values, dtype=dtype)
    if a.dtype.kind not in "biufcUS":
        raise ValueError(f"{name}: cannot store values of dtype {a.dtype} (numbers, booleans or "
                         "strings only)")
    if a.ndim == 0:
        raise ValueError(f"{name}: expected one value per step, got a scalar")
    return a


class ZipLzmaStorage(MinariStorage):
    """Minari storage in LZMA-compressed zip chunks (see the module docstring)."""

    FORMAT = FORMAT

    def __init__(self, data_path: pathlib.Path, observation_space: gym.Space,
                 action_space: gym.Space, jpeg_encoding: bool = True):
        for name, space in (("observation_space", observation_space),
                            ("action_space", action_space)):
            if not isinstance(space, _ARRAY_SPACES):
                raise ValueError(f"{name}: the {FORMAT} storage holds flat array spaces "
                                 f"({', '.join(s.__name__ for s in _ARRAY_SPACES)}), got {space}")
        super().__init__(data_path, observation_space, action_space, jpeg_encoding)
        self._cache: tuple[str, dict[str, np.ndarray], np.ndarray, np.ndarray] | None = None

    @classmethod
    def _create(cls, data_path: pathlib.Path, observation_space: gym.Space,
                action_space: gym.Space, jpeg_encoding: bool = True) -> MinariStorage:
        obj = cls(data_path, observation_space, action_space, jpeg_encoding)
        obj._write_episodes({"metadata": [], "location": []})
        return obj

    # -- bookkeeping ------------------------------------------------------------------------------
    def _read_episodes(self) -> dict[str, list]:
        path = self.data_path / _EPISODES
        if not path.is_file():
            raise ValueError(f"No data found in data path {self.data_path} (no {_EPISODES})")
        return json.loads(path.read_text())

    def _write_episodes(self, table: dict[str, list]) -> None:
        (self.data_path / _EPISODES).write_text(json.dumps(table, default=_json_default))

    def update_episode_metadata(self, metadatas: Iterable[dict],
                                episode_indices: Iterable[int] | None = None) -> None:
        table = self._read_episodes()
        metas = list(metadatas)
        ids = list(range(len(table["metadata"])) if episode_indices is None else episode_indices)
        if len(metas) != len(ids):
            raise ValueError("Metadatas and episode_indices have different lengths")
        for meta, i in zip(metas, ids):
            table["metadata"][int(i)].update(meta)
        self._write_episodes(table)
        self.update_metadata({"dataset_size": self.get_size()})

    def get_episode_metadata(self, episode_indices: Iterable[int]) -> Iterator[dict]:
        metas = self._read_episodes()["metadata"]
        for i in episode_indices:
            yield dict(metas[int(i)])

    def get_size(self) -> float:
        """The dataset's size in MB (Minari's own sum breaks on a relative data path)."""
        return float(np.round(sum(f.stat().st_size for f in self.data_path.rglob("*")
                                  if f.is_file()) / 1e6, 1))

    # -- data ---------------------------------------------------------------------------------------
    def _chunk(self, name: str) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """A chunk's arrays and each episode's first observation row and first step."""
        if self._cache is None or self._cache[0] != name:
            with zipfile.ZipFile(self.data_path / name) as z:
                index = json.loads(z.read("index.json"))
                arrays = {k: _decode(z.read(k), np.dtype(d["dtype"]), tuple(d["shape"]))
                          for k, d in index["arrays"].items()}
            steps = np.asarray(index["steps"], dtype=np.int64)
            first_step = np.concatenate([[0], np.cumsum(steps)])
            first_obs = first_step + np.arange(len(steps) + 1)
            self._cache = (name, arrays, first_obs, first_step)
        return self._cache[1], self._cache[2], self._cache[3]

    def get_episodes(self, episode_indices: Iterable[int]) -> Iterator[dict]:
        location = self._read_episodes()["location"]
        for i in episode_indices:
            name, j = location[int(i)]
            arrays, o0, a0 = self._chunk(name)
            obs = slice(o0[j], o0[j + 1])
            step = slice(a0[j], a0[j + 1])
            infos = {k[len("infos/"):]: v[obs] for k, v in arrays.items()
                     if k.startswith("infos/")}
            yield {"id": int(i), "observations": arrays["observations"][obs],
                   "actions": arrays["actions"][step], "rewards": arrays["rewards"][step],
                   "terminations": arrays["terminations"][step],
                   "truncations": arrays["truncations"][step], "infos": _unflatten(infos)}

    def update_episodes(self, episodes: Iterable[EpisodeBuffer]) -> None:
        table = self._read_episodes()
        first = len(table["metadata"])
        buffers = list(episodes)
        if not buffers:
            return
        cols: dict[str, list[np.ndarray]] = {}
        steps, metas = [], []
        for j, ep in enumerate(buffers):
            eid = first + j if ep.id is None else int(ep.id)
            if eid != first + j:
                raise ValueError(f"episode id {ep.id}: the {FORMAT} storage appends new "
                                 f"episodes only (next id {first + j})")
            obs = _column(ep.observations, "observations", self.observation_space.dtype)
            act = _column(ep.actions if ep.actions is not None else [], "actions",
                          self.action_space.dtype)
            obs = obs.reshape((-1, *self.observation_space.shape))
            act = act.reshape((-1, *self.action_space.shape))
            n = len(ep.rewards)
            if len(obs) != n + 1 or len(act) != n:
                raise ValueError(f"episode {eid}: {len(obs)} observations and {len(act)} actions "
                                 f"for {n} steps (expected {n + 1} and {n})")
            row = {"observations": obs, "actions": act,
                   "rewards": _column(ep.rewards, "rewards", np.float64),
                   "terminations": _column(ep.terminations, "terminations", bool),
                   "truncations": _column(ep.truncations, "truncations", bool)}
            infos = _flatten(ep.infos or {}, "infos/")
            for k, v in infos.items():
                row[k] = _column(v, k)
                if len(row[k]) != n + 1:
                    raise ValueError(f"episode {eid}: {k} has {len(row[k])} rows, expected "
                                     f"{n + 1} (one per observation)")
            if j and set(row) != set(cols):
                raise ValueError(f"episode {eid}: info keys differ from episode {first}'s")
            for k, v in row.items():
                cols.setdefault(k, []).append(v)
            steps.append(n)
            meta: dict[str, Any] = {"id": eid, "total_steps": n}
            if ep.seed is not None:
                meta["seed"] = int(ep.seed)
            if ep.options is not None:
                meta["options"] = ep.options
            metas.append(meta)
        name = f"chunk-{len({c for c, _ in table['location']}):05d}.zip"
        index: dict[str, Any] = {"steps": steps, "arrays": {}}
        with zipfile.ZipFile(self.data_path / name, "x", compression=zipfile.ZIP_LZMA) as z:
            for k, parts in cols.items():
                a = np.concatenate(parts)
                index["arrays"][k] = {"dtype": a.dtype.str, "shape": list(a.shape)}
                z.writestr(_member(k), _encode(a))
            z.writestr(_member("index.json"), json.dumps(index))
        table["metadata"] += metas
        table["location"] += [[name, j] for j in range(len(buffers))]
        self._write_episodes(table)
        self.update_metadata({"total_steps": self.total_steps + int(sum(steps)),
                              "total_episodes": len(table["metadata"]),
                              "dataset_size": self.get_size()})


def _member(name: str) -> zipfile.ZipInfo:
    """A zip member with a fixed time stamp: the same data gives the same file."""
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_LZMA
    return info


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"Object of type {type(o).__name__} is not JSON serializable")


def register() -> None:
    """Make ``data_format="zip-lzma"`` known to Minari (idempotent)."""
    _storages._registry.setdefault(FORMAT, lambda: ZipLzmaStorage)


register()
