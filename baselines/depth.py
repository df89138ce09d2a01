"""The depth student: a policy that flies from the onboard depth camera and the vehicle's state.

>>> policy = load("dagger", "checkpoints/dagger_depth", env)    # morph_gym_baselines.imitation
>>> action, _ = policy.predict(obs)          # obs: the Dict of observation.mode "depth"

**Input**: ``obs["depth"]`` (1, 48, 64) metres (0 = no return) and ``obs["state"]`` (19,
:data:`morph_gym.layout.OBS_STATE`); any other key (``"privileged"``) is never read. The depth
frame is 2x2 average-pooled to 24 x 32 after mapping each pixel to inverse depth
``min(1, 0.2 m / d)`` (0 where there is no return, as far away), which stretches the near range
where the opening's edges are and bounds every input in [0, 1].

**Memory**: a frame stack. The network sees the pooled frames of this step and of ``frame_lags``
steps before (default 0, 5 and 10 steps: 0.5 s at dt = 0.05 s), as image channels; at an
episode's start the missing older frames repeat the first one. The opening's last view before it
leaves the field of view (in the last metre) is still in the stack for half a second.

**Network** (:class:`DepthNet`): three 3x3 stride-2 convolutions (24x32 -> 12x16 -> 6x8 -> 3x4,
``channels``), a linear layer to an ``encoding``, an MLP layer on the standardised state, both
concatenated into an MLP head (``hidden``) to the standardised action; ELU activations. The
action is de-standardised and clipped to [-1, 1], as :class:`~morph_gym_baselines.imitation.
ImitationPolicy`.

**Inference**: torch, one thread; a single observation costs one pooled frame, a shift of the
frame history and one forward pass. ``predict`` also takes a batch (one history per row;
``episode_start`` restarts rows).

**Training data** (:func:`compact`): each observation is kept as its pooled frame in float16
(1.5 kB) and its state, so that the DAgger aggregate of a few hundred thousand labels stays
within a few hundred MB; :meth:`DepthPolicy.training_inputs` builds the frame stacks of a
batch from the rows of one episode (the aggregate keeps episodes contiguous).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from morph_gym.layout import ACTION_DIM, OBS, OBS_STATE_DIM, OBS_STATE_INDEX, mirror_obs
from morph_gym.env import real_array
from morph_gym_baselines.normalizer import OBS_CLIP, Normalizer

__all__ = ["DEPTH_DEFAULTS", "POOL", "FRAME_H", "FRAME_W", "MIN_DEPTH", "pool_frames", "compact",
           "mirror_compact", "DepthNet", "DepthPolicy", "from_checkpoint"]

POOL = 2                        # 48 x 64 -> 24 x 32
FRAME_H, FRAME_W = 48 // POOL, 64 // POOL
MIN_DEPTH = 0.2                 # m: the camera's min_range; inverse depth is MIN_DEPTH / d

DEPTH_DEFAULTS: dict[str, Any] = {"frame_lags": [0, 5, 10], "channels": [8, 16, 16],
                                  "encoding": 64, "state_hidden": 64}


def pool_frames(depth: np.ndarray) -> np.ndarray:
    """Depth frames ``(n, 1, 48, 64)`` (or one ``(1, 48, 64)``) as pooled inverse depth
    ``(n, 24, 32)`` float32 in [0, 1]."""
    d = np.asarray(depth, dtype=np.float32).reshape(-1, FRAME_H * POOL, FRAME_W * POOL)
    inv = np.where(d > 0.0, MIN_DEPTH / np.maximum(d, MIN_DEPTH), 0.0).astype(np.float32)
    return inv.reshape(-1, FRAME_H, POOL, FRAME_W, POOL).mean(axis=(2, 4), dtype=np.float32)


def compact(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Stacked Dict observations (``"depth"`` (n, 1, 48, 64), ``"state"`` (n, 19)) as the
    student's training data: ``"frames"`` (n, 24, 32) float16 pooled inverse depth and
    ``"state"`` float32; every other key is dropped. Already compact data passes through."""
    if "frames" in obs:
        return obs
    if "depth" not in obs or "state" not in obs:
        raise ValueError(f"observation: the depth student needs the keys 'depth' and 'state' "
                         f"(observation.mode: depth), got {sorted(obs)}")
    return {"frames": pool_frames(obs["depth"]).astype(np.float16),
            "state": np.asarray(obs["state"], np.float32).reshape(-1, OBS_STATE_DIM)}


def mirror_compact(data: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The mirror image (y -> -y) of :func:`compact` data: the frames flipped left to right (the
    camera sits on the body's plane of symmetry and its pixel rays are symmetric about the
    image's centre column), the state mirrored as :func:`morph_gym.layout.mirror_obs` mirrors
    its fields."""
    data = compact(data)
    full = np.zeros((len(data["state"]), OBS.dim), np.float32)
    full[:, OBS_STATE_INDEX] = data["state"]
    return {"frames": np.ascontiguousarray(data["frames"][:, :, ::-1]),
            "state": mirror_obs(full)[:, OBS_STATE_INDEX]}


class DepthNet(nn.Module):
    """Frame stack ``(b, k, 24, 32)`` and standardised state ``(b, 19)`` -> standardised action
    ``(b, 7)``; ``forward`` takes the pair as one tuple."""

    def __init__(self, frames: int, state_dim: int = OBS_STATE_DIM,
                 channels: list[int] | tuple[int, ...] = (8, 16, 16), encoding: int = 64,
                 state_hidden: int = 64, hidden: list[int] | tuple[int, ...] = (128, 128)):
        super().__init__()
        layers: list[nn.Module] = []
        last, h, w = int(frames), FRAME_H, FRAME_W
        for c in channels:
            layers += [nn.Conv2d(last, int(c), 3, stride=2, padding=1), nn.ELU()]
            last, h, w = int(c), (h + 1) // 2, (w + 1) // 2
        layers += [nn.Flatten(), nn.Linear(last * h * w, int(encoding)), nn.ELU()]
        self.encoder = nn.Sequential(*layers)
        self.state = nn.Sequential(nn.Linear(int(state_dim), int(state_hidden)), nn.ELU())
        head: list[nn.Module] = []
        last = int(encoding) + int(state_hidden)
        for n in hidden:
            head += [nn.Linear(last, int(n)), nn.ELU()]
            last = int(n)
        head.append(nn.Linear(last, ACTION_DIM))
        self.head = nn.Sequential(*head)
        self.spec = {"frames": int(frames), "state_dim": int(state_dim),
                     "channels": [int(c) for c in channels], "encoding": int(encoding),
                     "state_hidden": int(state_hidden), "hidden": [int(n) for n in hidden]}
        self.hidden = self.spec["hidden"]

    def forward(self, inputs: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
        frames, state = inputs
        return self.head(torch.cat([self.encoder(frames), self.state(state)], dim=1))


class _StackedInputs:
    """The network inputs of rows of the training data: ``self[j]`` is the pair (frame stacks,
    standardised states) of rows ``j``, each stack taken within the row's episode."""

    def __init__(self, frames: np.ndarray, state: np.ndarray, ep_ids: np.ndarray,
                 lags: np.ndarray):
        self.frames, self.state, self.lags = frames, torch.from_numpy(state), lags
        ep = np.asarray(ep_ids)
        starts = np.flatnonzero(np.r_[True, ep[1:] != ep[:-1]])
        self.first = np.repeat(starts, np.diff(np.r_[starts, len(ep)]))   # each row's episode start

    def __len__(self) -> int:
        return len(self.state)

    def __getitem__(self, j: Any) -> tuple[torch.Tensor, torch.Tensor]:
        j = np.asarray(j.numpy() if isinstance(j, torch.Tensor) else j, dtype=np.int64)
        idx = np.maximum(j[:, None] - self.lags[None, :], self.first[j][:, None])
        return torch.from_numpy(self.frames[idx].astype(np.float32)), self.state[j]


class DepthPolicy:
    """A trained depth student: ``predict(obs) -> (action, None)`` with SB3's signature, for Dict
    observations of ``observation.mode: depth`` (a single one, or a batch with a leading axis).
    Keeps the frame history of the episode (``reset()`` at every episode start, as
    :func:`morph_gym.rollout.rollout` does)."""

    def __init__(self, model: DepthNet, state_norm: Any, act_norm: Any, frame_lags: list[int]):
        self.model = model
        self.members: list[nn.Module] = []          # (the trainer's protocol; one network)
        self.state_norm, self.act_norm = state_norm, act_norm
        self.frame_lags = [int(x) for x in frame_lags]
        if sorted(set(self.frame_lags)) != sorted(self.frame_lags) or min(self.frame_lags) < 0:
            raise ValueError(f"network.depth.frame_lags: expected distinct lags >= 0, got "
                             f"{frame_lags}")
        self.lags = np.asarray(self.frame_lags, np.int64)
        self._history: np.ndarray | None = None     # (n, max_lag + 1, 24, 32), newest first
        self.refresh()

    @property
    def networks(self) -> list[nn.Module]:
        return [self.model]

    def refresh(self) -> None:
        """After training steps: nothing is copied (inference runs the torch model)."""
        self.model.eval()

    def reset(self) -> None:
        """Forget the frame history (a new episode)."""
        self._history = None

    def training_inputs(self, obs: dict[str, np.ndarray], ep_ids: np.ndarray) -> _StackedInputs:
        """Indexable network inputs of the rows of :func:`compact` data (``ep_ids`` contiguous
        per episode)."""
        data = compact(obs)
        return _StackedInputs(data["frames"], self.state_norm.normalize(data["state"]), ep_ids,
                              self.lags)

    def _push(self, frames: np.ndarray, episode_start: Any) -> np.ndarray:
        n = len(frames)
        depth = int(self.lags.max()) + 1
        h = self._history
        if h is None or len(h) != n:
            h = self._history = np.repeat(frames[:, None], depth, axis=1)
        else:
            h[:, 1:] = h[:, :-1].copy()
            h[:, 0] = frames
            if episode_start is not None:
                restart = np.asarray(episode_start, bool).reshape(-1)
                if restart.any():
                    h[restart] = frames[restart][:, None]
        return h[:, self.lags]

    def predict(self, obs: dict[str, np.ndarray], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The action(s) for one Dict observation (``(7,)``) or a batch (``(n, 7)``)."""
        if not isinstance(obs, dict) or "depth" not in obs or "state" not in obs:
            raise ValueError("obs: the depth student acts on Dict observations with 'depth' and "
                             "'state' (observation.mode: depth)")
        s = real_array(obs["state"], "obs['state']", np.float32)
        single = s.ndim == 1
        s = s.reshape(-1, OBS_STATE_DIM)
        d = real_array(obs["depth"], "obs['depth']", np.float32)
        if not (np.isfinite(s).all() and np.isfinite(d).all()):
            raise ValueError("obs: non-finite values")
        stack = self._push(pool_frames(d), episode_start)
        with torch.inference_mode():
            z = self.model((torch.from_numpy(np.ascontiguousarray(stack)),
                            torch.from_numpy(self.state_norm.normalize(s)))).numpy()
        a = np.clip(self.act_norm.denormalize(z), -1.0, 1.0).astype(np.float32)
        return (a[0] if single else a), None

    def checkpoint(self) -> dict[str, Any]:
        """The checkpoint's content (weights, normalisers, network spec)."""
        return {"network_type": "depth", "state_dict": self.model.state_dict(),
                "net": dict(self.model.spec), "frame_lags": list(self.frame_lags),
                "state_mean": torch.from_numpy(self.state_norm.mean),
                "state_std": torch.from_numpy(self.state_norm.std),
                "act_mean": torch.from_numpy(self.act_norm.mean),
                "act_std": torch.from_numpy(self.act_norm.std), "members": []}

    @classmethod
    def create(cls, obs: dict[str, np.ndarray], act: np.ndarray, network: dict[str, Any],
               training: dict[str, Any]) -> "DepthPolicy":
        """A fresh student with normalisers fitted on ``obs`` (compact data) and ``act``."""
        cfg = {**DEPTH_DEFAULTS, **(network.get("depth") or {})}
        data = compact(obs)
        model = DepthNet(len(cfg["frame_lags"]), data["state"].shape[1], cfg["channels"],
                         cfg["encoding"], cfg["state_hidden"], network["hidden"])
        return cls(model, Normalizer.fit(data["state"], clip=OBS_CLIP),
                   Normalizer.fit(act, eps=float(training["action_std_floor"])),
                   cfg["frame_lags"])


def from_checkpoint(ck: dict[str, Any]) -> DepthPolicy:
    """The :class:`DepthPolicy` of a loaded checkpoint dict (``network_type: depth``)."""
    model = DepthNet(**ck["net"])
    model.load_state_dict(ck["state_dict"])
    return DepthPolicy(model, Normalizer(ck["state_mean"].numpy(), ck["state_std"].numpy(),
                                         clip=OBS_CLIP),
                       Normalizer(ck["act_mean"].numpy(), ck["act_std"].numpy()),
                       ck["frame_lags"])


def bench(model: str, env_id: str = "MorphEntranceDepth-v0", episodes: int = 5,
          seed: int = 9000) -> dict[str, Any]:
    """Milliseconds per ``predict`` of the student at ``model`` flying ``episodes`` episodes of
    ``env_id`` (one torch thread; the env's step is not counted)."""
    import time

    import gymnasium as gym

    import morph_gym  # noqa: F401  (registers the ids)
    from morph_gym.evaluate import make_policy

    torch.set_num_threads(1)
    env = gym.make(env_id)
    policy = make_policy("dagger", env, model)
    ms: list[float] = []
    for k in range(int(episodes)):
        obs, _ = env.reset(seed=int(seed) + k)
        policy.reset()
        done = False
        while not done:
            t0 = time.perf_counter()
            a, _ = policy.predict(obs)
            ms.append((time.perf_counter() - t0) * 1e3)
            obs, _, term, trunc, _ = env.step(a)
            done = term or trunc
    x = np.asarray(ms[1:])                     # (the first call builds torch's kernels)
    return {"model": str(model), "env_id": env_id, "episodes": int(episodes), "seed": int(seed),
            "actions": int(x.size), "ms_mean": float(x.mean()), "ms_median": float(np.median(x)),
            "ms_p95": float(np.percentile(x, 95)), "ms_max": float(x.max()),
            "torch": torch.__version__, "threads": torch.get_num_threads()}


def main(argv: list[str] | None = None) -> int:
    """``python -m morph_gym_baselines.depth CHECKPOINT [--env-id ID] [--episodes N] [--seed S]
    [--json FILE]``: the student's compute per action."""
    import argparse
    import json
    from pathlib import Path

    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.depth",
                                 description="Time the depth student's predict().")
    ap.add_argument("model")
    ap.add_argument("--env-id", default="MorphEntranceDepth-v0")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--seed", type=int, default=9000)
    ap.add_argument("--json", type=Path, help="also write the numbers here")
    a = ap.parse_args(argv)
    out = bench(a.model, a.env_id, a.episodes, a.seed)
    from morph_gym.system import machine_description

    out["machine"] = machine_description()
    print(json.dumps(out, indent=1))
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
