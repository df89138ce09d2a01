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
ImitationPolicy`. With ``network.depth.aux_weight > 0`` an auxiliary linear head on the frames'
encoding alone learns the next opening's passability, clearance ratio and offset (:data:`AUX`,
from each labelled state's info and privileged vector) beside the action; acting never reads it.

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

from morph_gym.layout import (ACTION_DIM, OBS, OBS_STATE_DIM, OBS_STATE_INDEX, Layout,
                              mirror_obs)
from morph_gym.env import real_array
from morph_gym_baselines.history import episode_firsts
from morph_gym_baselines.normalizer import OBS_CLIP, Normalizer

__all__ = ["DEPTH_DEFAULTS", "SENSOR_STUDENTS", "POOL", "FRAME_H", "FRAME_W", "MIN_DEPTH",
           "AUX", "AUX_KEY", "AUX_REGRESSED", "pool_frames", "push_frames", "compact",
           "mirror_compact", "aux_targets", "with_aux_targets", "mirror_aux", "aux_loss",
           "aux_metrics", "DepthNet", "DepthPolicy", "from_checkpoint"]

POOL = 2                        # 48 x 64 -> 24 x 32
FRAME_H, FRAME_W = 48 // POOL, 64 // POOL
MIN_DEPTH = 0.2                 # m: the camera's min_range; inverse depth is MIN_DEPTH / d

# network.type -> (the observation key its frames come from, the pooling of those frames). The
# ToF student reads the 8 x 8 zones unpooled; the blind student (the ablation that shows the
# frames are used) reads the state alone.
SENSOR_STUDENTS: dict[str, tuple[str | None, int]] = {"depth": ("depth", POOL), "tof": ("tof", 1),
                                                      "blind": (None, 1)}

# aux_weight > 0: an auxiliary head on the frames' encoding predicts the next opening's
# passability, clearance ratio and offset (AUX), its loss weighted by aux_weight beside the action's
DEPTH_DEFAULTS: dict[str, Any] = {"frame_lags": [0, 5, 10], "channels": [8, 16, 16],
                                  "encoding": 64, "state_hidden": 64, "aux_weight": 0.0}

# The auxiliary head's targets, kept beside the frames under AUX_KEY: the next opening's
# passability and clearance ratio (the env's info of the state each label was taken in; the
# ratio capped, as past AUX_RATIO_CAP, and with no opening left, where it is inf, every opening is
# alike wide) and where its centre is (the privileged vector's entrance offset). The head learns
# the passability as a logit and the rest standardised by the training data's statistics, so
# that each weighs like one standardised action entry.
AUX = Layout("auxiliary targets", (
    ("passable", 1, "1 when the next opening fits the H cross-section (info['passable'])"),
    ("clearance_ratio", 1, "info['clearance_ratio'], clipped to [0, AUX_RATIO_CAP]"),
    ("entrance_offset", 3, "the next entrance's centre minus the position (m)"),
))
AUX_KEY = "aux"
AUX_RATIO_CAP = 2.0
AUX_REGRESSED = slice(AUX.start("clearance_ratio"), AUX.dim)     # the standardised columns


def _sensor(kind: str) -> tuple[str | None, int]:
    if kind not in SENSOR_STUDENTS:
        raise ValueError(f"network.type: expected one of {sorted(SENSOR_STUDENTS)} for a sensor "
                         f"student, got {kind!r}")
    return SENSOR_STUDENTS[kind]


def pool_frames(depth: np.ndarray, pool: int = POOL) -> np.ndarray:
    """Range frames ``(n, 1, h, w)`` (or one ``(1, h, w)``; 0 = no return) as inverse depth
    ``min(1, 0.2 m / d)``, ``pool`` x ``pool`` average-pooled: ``(n, h / pool, w / pool)``
    float32 in [0, 1]. The default turns the camera's 48 x 64 into 24 x 32."""
    d = np.asarray(depth, dtype=np.float32)
    h, w = d.shape[-2:]
    if h % pool or w % pool:
        raise ValueError(f"frames of {h} x {w} do not pool by {pool}")
    d = d.reshape(-1, h, w)
    inv = np.where(d > 0.0, MIN_DEPTH / np.maximum(d, MIN_DEPTH), 0.0).astype(np.float32)
    if pool == 1:
        return inv
    return inv.reshape(-1, h // pool, pool, w // pool, pool).mean(axis=(2, 4), dtype=np.float32)


def compact(obs: dict[str, np.ndarray], kind: str = "depth") -> dict[str, np.ndarray]:
    """Stacked Dict observations (``"depth"`` (n, 1, 48, 64) or ``"tof"`` (n, 1, 8, 8), and
    ``"state"`` (n, 19)) as the ``kind`` student's training data: ``"frames"`` float16 pooled
    inverse depth (none for the blind student) and ``"state"`` float32; every other key is
    dropped but the auxiliary targets (``"aux"``, :func:`aux_targets`). Already compact data passes
    through."""
    key, pool = _sensor(kind)
    if "frames" in obs:
        return obs
    need = ["state"] if key is None else [key, "state"]
    if any(k not in obs for k in need):
        raise ValueError(f"observation: the {kind} student needs the keys {need}, got "
                         f"{sorted(obs)}")
    out = {"state": np.asarray(obs["state"], np.float32).reshape(-1, OBS_STATE_DIM)}
    if key is not None:
        out["frames"] = pool_frames(obs[key], pool).astype(np.float16)
    if AUX_KEY in obs:
        out[AUX_KEY] = np.asarray(obs[AUX_KEY], np.float32)
    return out


def mirror_compact(data: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The mirror image (y -> -y) of :func:`compact` data: the frames flipped left to right (the
    camera sits on the body's plane of symmetry and its pixel rays are symmetric about the
    image's centre column), the state mirrored as :func:`morph_gym.layout.mirror_obs` mirrors
    its fields. The ToF zones are symmetric in the same way; blind data is only the state."""
    full = np.zeros((len(data["state"]), OBS.dim), np.float32)
    full[:, OBS_STATE_INDEX] = data["state"]
    out = {"state": mirror_obs(full)[:, OBS_STATE_INDEX]}
    if "frames" in data:
        out["frames"] = np.ascontiguousarray(data["frames"][:, :, ::-1])
    if AUX_KEY in data:
        out[AUX_KEY] = mirror_aux(data[AUX_KEY])
    return out


def aux_targets(infos: dict[str, Any], privileged: np.ndarray) -> np.ndarray:
    """The auxiliary head's targets (:data:`AUX`) of the states whose privileged vectors are
    ``privileged`` ``(n, d)`` and whose infos are the first ``n`` rows of ``infos`` (lists or
    arrays per key): ``(n, AUX.dim)`` float32."""
    priv = np.asarray(privileged, np.float64).reshape(len(privileged), -1)
    n = len(priv)
    out = np.empty((n, AUX.dim), np.float32)
    out[:, AUX["passable"]] = np.asarray(infos["passable"][:n], np.float32)[:, None]
    ratio = np.nan_to_num(np.asarray(infos["clearance_ratio"][:n], np.float64), nan=0.0,
                          posinf=AUX_RATIO_CAP)
    out[:, AUX["clearance_ratio"]] = np.clip(ratio, 0.0, AUX_RATIO_CAP)[:, None]
    out[:, AUX["entrance_offset"]] = priv[:, OBS["entrance_offset"]]
    return out


def with_aux_targets(obs: Any, infos: dict[str, Any]) -> Any:
    """``obs`` (stacked observations of one episode) with its :func:`aux_targets` under
    ``AUX_KEY`` when it is a sensor mode's Dict with the privileged vector, else as it is."""
    if isinstance(obs, dict) and "privileged" in obs:
        obs[AUX_KEY] = aux_targets(infos, obs["privileged"])
    return obs


def mirror_aux(aux: np.ndarray) -> np.ndarray:
    """The targets of the mirror image (y -> -y): the offset's y changes sign, the rest has no
    side."""
    out = np.array(aux, np.float32, copy=True)
    out[:, AUX.start("entrance_offset") + 1] *= -1.0
    return out


def aux_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-row loss of the auxiliary head ``(b, AUX.dim)`` against targets with the regressed
    columns standardised (:meth:`DepthPolicy.aux_targets`): cross-entropy of the passability
    logit plus the squared errors of the rest."""
    p = AUX["passable"]
    bce = nn.functional.binary_cross_entropy_with_logits(pred[:, p], target[:, p],
                                                         reduction="none").sum(dim=1)
    return bce + ((pred[:, AUX_REGRESSED] - target[:, AUX_REGRESSED]) ** 2).sum(dim=1)


def aux_metrics(pred: torch.Tensor, target: torch.Tensor) -> dict[str, float]:
    """How well the head reads the opening, from outputs and targets in the units of :data:`AUX`
    (the passability a logit): the share of rows whose passability it gets right, the mean
    absolute error of the capped ratio and of the offset's lateral and vertical components (m)."""
    p, r, o = AUX["passable"], AUX["clearance_ratio"], AUX["entrance_offset"]
    right = ((pred[:, p] > 0) == (target[:, p] > 0.5)).float().mean()
    yz = slice(o.start + 1, o.stop)
    return {"aux_passable_accuracy": float(right),
            "aux_ratio_mae": float((pred[:, r] - target[:, r]).abs().mean()),
            "aux_offset_mae_m": float((pred[:, yz] - target[:, yz]).abs().mean())}


def push_frames(history: np.ndarray | None, frames: np.ndarray, depth: int,
                restart: Any = None) -> np.ndarray:
    """The frame history ``(n, depth, h, w)``, newest first, once ``frames`` ``(n, h, w)``
    arrive: new, every slot the frame, when ``history`` is None or of another batch size; else
    ``history`` shifted by one in place with ``frames`` in front, the rows of ``restart`` (a new
    episode) starting over with their frame in every slot. An older frame than an episode holds
    is its first one."""
    if history is None or len(history) != len(frames):
        return np.repeat(frames[:, None], depth, axis=1)
    history[:, 1:] = history[:, :-1].copy()
    history[:, 0] = frames
    if restart is not None:
        rows = np.asarray(restart, bool).reshape(-1)
        if rows.any():
            history[rows] = frames[rows][:, None]
    return history


class DepthNet(nn.Module):
    """Frame stack ``(b, k, h, w)`` (default 24 x 32) and standardised state ``(b, 19)`` ->
    standardised action ``(b, 7)``; ``forward`` takes the pair as one tuple. With ``frames=0``
    there is no encoder and the frames are ignored (the blind student). ``aux > 0`` adds a linear
    head of that many outputs on the frames' encoding alone (:meth:`forward_aux`), which training
    reads and acting never does."""

    def __init__(self, frames: int, state_dim: int = OBS_STATE_DIM,
                 channels: list[int] | tuple[int, ...] = (8, 16, 16), encoding: int = 64,
                 state_hidden: int = 64, hidden: list[int] | tuple[int, ...] = (128, 128),
                 frame_shape: list[int] | tuple[int, int] = (FRAME_H, FRAME_W), aux: int = 0):
        super().__init__()
        if int(aux) > 0 and int(frames) == 0:
            raise ValueError("network.depth.aux_weight: the blind student has no frames for an "
                             "auxiliary head to read")
        self.encoder: nn.Module | None = None
        if int(frames) > 0:
            layers: list[nn.Module] = []
            (last, h, w) = int(frames), int(frame_shape[0]), int(frame_shape[1])
            for c in channels:
                layers += [nn.Conv2d(last, int(c), 3, stride=2, padding=1), nn.ELU()]
                last, h, w = int(c), (h + 1) // 2, (w + 1) // 2
            layers += [nn.Flatten(), nn.Linear(last * h * w, int(encoding)), nn.ELU()]
            self.encoder = nn.Sequential(*layers)
        self.state = nn.Sequential(nn.Linear(int(state_dim), int(state_hidden)), nn.ELU())
        head: list[nn.Module] = []
        last = (int(encoding) if self.encoder is not None else 0) + int(state_hidden)
        for n in hidden:
            head += [nn.Linear(last, int(n)), nn.ELU()]
            last = int(n)
        head.append(nn.Linear(last, ACTION_DIM))
        self.head = nn.Sequential(*head)
        self.aux_head = nn.Linear(int(encoding), int(aux)) if int(aux) > 0 else None
        self.spec = {"frames": int(frames), "state_dim": int(state_dim),
                     "channels": [int(c) for c in channels], "encoding": int(encoding),
                     "state_hidden": int(state_hidden), "hidden": [int(n) for n in hidden],
                     "frame_shape": [int(frame_shape[0]), int(frame_shape[1])]}
        if self.aux_head is not None:       # (the spec of a student without it stays as it was)
            self.spec["aux"] = int(aux)
        self.hidden = self.spec["hidden"]

    def forward(self, inputs: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
        return self.forward_aux(inputs)[0]

    def forward_aux(self, inputs: tuple[torch.Tensor, torch.Tensor]
                    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The action and the auxiliary head's outputs (None without one)."""
        frames, state = inputs
        if self.encoder is None:
            return self.head(self.state(state)), None
        code = self.encoder(frames)
        action = self.head(torch.cat([code, self.state(state)], dim=1))
        return action, (self.aux_head(code) if self.aux_head is not None else None)


class _StackedInputs:
    """The network inputs of rows of the training data: ``self[j]`` is the pair (frame stacks,
    standardised states) of rows ``j``, each stack taken within the row's episode."""

    def __init__(self, frames: np.ndarray | None, state: np.ndarray, ep_ids: np.ndarray,
                 lags: np.ndarray):
        self.frames, self.state, self.lags = frames, torch.from_numpy(state), lags
        self.first = episode_firsts(ep_ids)

    def __len__(self) -> int:
        return len(self.state)

    def __getitem__(self, j: Any) -> tuple[torch.Tensor, torch.Tensor]:
        j = np.asarray(j.numpy() if isinstance(j, torch.Tensor) else j, dtype=np.int64)
        if self.frames is None:
            return torch.zeros((len(j), 0)), self.state[j]
        idx = np.maximum(j[:, None] - self.lags[None, :], self.first[j][:, None])
        return torch.from_numpy(self.frames[idx].astype(np.float32)), self.state[j]


class DepthPolicy:
    """A trained sensor student: ``predict(obs) -> (action, None)`` with SB3's signature, for
    Dict observations (a single one, or a batch with a leading axis). ``kind`` (the config's
    ``network.type``) names its frames: ``depth`` (``observation.mode: depth``), ``tof``
    (``observation.mode: tof``) or ``blind`` (none: ``obs["state"]`` only, in any Dict mode).
    Keeps the frame history of the episode (``reset()`` at every episode start, as
    :func:`morph_gym.rollout.rollout` does)."""

    def __init__(self, model: DepthNet, state_norm: Any, act_norm: Any, frame_lags: list[int],
                 kind: str = "depth", aux_weight: float = 0.0, aux_norm: Any = None):
        self.model = model
        self.aux_weight = float(aux_weight)     # the auxiliary loss's weight while training
        self.aux_norm = aux_norm                # the regressed targets' statistics
        self.members: list[nn.Module] = []          # (the trainer's protocol; one network)
        self.state_norm, self.act_norm = state_norm, act_norm
        self.kind = kind
        self.key, self.pool = _sensor(kind)
        self.frame_lags = [int(x) for x in frame_lags] if self.key is not None else [0]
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
        data = compact(obs, self.kind)
        return _StackedInputs(data.get("frames") if self.key else None,
                              self.state_norm.normalize(data["state"]), ep_ids, self.lags)

    def aux_targets(self, obs: dict[str, np.ndarray]) -> torch.Tensor | None:
        """The auxiliary head's targets of the rows of :func:`compact` data, the regressed
        columns standardised, or None when this student trains without the head; ``ValueError``
        when the data carries none."""
        if self.aux_weight <= 0.0:
            return None
        out = np.array(_aux_rows(obs), np.float32, copy=True)
        out[:, AUX_REGRESSED] = self.aux_norm.normalize(out[:, AUX_REGRESSED])
        return torch.from_numpy(out)

    def aux_metrics(self, pred: torch.Tensor, target: torch.Tensor) -> dict[str, float]:
        """:func:`aux_metrics` of the head's outputs against :meth:`aux_targets` rows, both
        taken back to the units of :data:`AUX`."""
        mean, std = torch.from_numpy(self.aux_norm.mean), torch.from_numpy(self.aux_norm.std)
        pred, target = pred.clone(), target.clone()
        for t in (pred, target):
            t[:, AUX_REGRESSED] = t[:, AUX_REGRESSED] * std + mean
        return aux_metrics(pred, target)

    def _push(self, frames: np.ndarray, episode_start: Any) -> np.ndarray:
        self._history = push_frames(self._history, frames, int(self.lags.max()) + 1,
                                    episode_start)
        return self._history[:, self.lags]

    def predict(self, obs: dict[str, np.ndarray], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The action(s) for one Dict observation (``(7,)``) or a batch (``(n, 7)``)."""
        need = ["state"] if self.key is None else [self.key, "state"]
        if not isinstance(obs, dict) or any(k not in obs for k in need):
            raise ValueError(f"obs: the {self.kind} student acts on Dict observations with "
                             f"{need}" + (f" (observation.mode: {self.key})" if self.key else ""))
        s = real_array(obs["state"], "obs['state']", np.float32)
        single = s.ndim == 1
        s = s.reshape(-1, OBS_STATE_DIM)
        if not np.isfinite(s).all():
            raise ValueError("obs: non-finite values")
        if self.key is None:
            frames = torch.zeros((len(s), 0))
        else:
            d = real_array(obs[self.key], f"obs[{self.key!r}]", np.float32)
            if not np.isfinite(d).all():
                raise ValueError("obs: non-finite values")
            frames = torch.from_numpy(np.ascontiguousarray(
                self._push(pool_frames(d, self.pool), episode_start)))
        with torch.inference_mode():
            z = self.model((frames, torch.from_numpy(self.state_norm.normalize(s)))).numpy()
        a = np.clip(self.act_norm.denormalize(z), -1.0, 1.0).astype(np.float32)
        return (a[0] if single else a), None

    def checkpoint(self) -> dict[str, Any]:
        """The checkpoint's content (weights, normalisers, network spec)."""
        return {"network_type": self.kind, "state_dict": self.model.state_dict(),
                "net": dict(self.model.spec), "frame_lags": list(self.frame_lags),
                "state_mean": torch.from_numpy(self.state_norm.mean),
                "state_std": torch.from_numpy(self.state_norm.std),
                "act_mean": torch.from_numpy(self.act_norm.mean),
                "act_std": torch.from_numpy(self.act_norm.std), "members": [],
                "aux_weight": self.aux_weight,
                **({"aux_mean": torch.from_numpy(self.aux_norm.mean),
                    "aux_std": torch.from_numpy(self.aux_norm.std)} if self.aux_norm else {})}

    @classmethod
    def create(cls, obs: dict[str, np.ndarray], act: np.ndarray, network: dict[str, Any],
               training: dict[str, Any]) -> "DepthPolicy":
        """A fresh student with normalisers fitted on ``obs`` (compact data) and ``act``."""
        cfg = {**DEPTH_DEFAULTS, **(network.get("depth") or {})}
        kind = network.get("type", "depth")
        data = compact(obs, kind)
        frames = data.get("frames")
        aux_weight = float(cfg["aux_weight"])        # (checked by the trainer's config)
        model = DepthNet(0 if frames is None else len(cfg["frame_lags"]), data["state"].shape[1],
                         cfg["channels"], cfg["encoding"], cfg["state_hidden"], network["hidden"],
                         (FRAME_H, FRAME_W) if frames is None else frames.shape[1:],
                         AUX.dim if aux_weight > 0.0 else 0)
        aux_norm = (Normalizer.fit(_aux_rows(data)[:, AUX_REGRESSED]) if aux_weight > 0.0
                    else None)
        return cls(model, Normalizer.fit(data["state"], clip=OBS_CLIP),
                   Normalizer.fit(act, eps=float(training["action_std_floor"])),
                   cfg["frame_lags"], kind, aux_weight, aux_norm)


def _aux_rows(data: dict[str, np.ndarray]) -> np.ndarray:
    if AUX_KEY not in data:
        raise ValueError("network.depth.aux_weight: the training data carries no auxiliary "
                         "targets (they are kept for episodes recorded while training, not read "
                         "from a Minari dataset)")
    return np.asarray(data[AUX_KEY], np.float32)


def from_checkpoint(ck: dict[str, Any]) -> DepthPolicy:
    """The :class:`DepthPolicy` of a loaded checkpoint dict (``network_type`` one of
    :data:`SENSOR_STUDENTS`)."""
    model = DepthNet(**ck["net"])
    model.load_state_dict(ck["state_dict"])
    return DepthPolicy(model, Normalizer(ck["state_mean"].numpy(), ck["state_std"].numpy(),
                                         clip=OBS_CLIP),
                       Normalizer(ck["act_mean"].numpy(), ck["act_std"].numpy()),
                       ck["frame_lags"], ck["network_type"], float(ck.get("aux_weight", 0.0)),
                       Normalizer(ck["aux_mean"].numpy(), ck["aux_std"].numpy())
                       if "aux_mean" in ck else None)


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
    from morph_gym.files import write_json
    from morph_gym.system import machine_description

    out["machine"] = machine_description()
    print(json.dumps(out, indent=1))
    if a.json:
        write_json(a.json, out, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
