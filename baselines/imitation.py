"""Imitation learners on torch: behaviour cloning (BC) and DAgger, imitating the NMPC expert.

>>> cfg = load_training_config("configs/train/bc.yaml")
>>> ckpt = train("bc", cfg, Path("checkpoints/bc"), seed=0)
>>> policy = load("bc", ckpt, env)
>>> action, _ = policy.predict(obs, deterministic=True)

**Policy**: an MLP from the standardised observation (27) to the standardised action (7); the
prediction is de-standardised and clipped to ``[-1, 1]``. Observation and action statistics come
from the first (expert) dataset and are saved with the weights. At run time the forward pass is a
few numpy matrix products (no torch call per action).

**BC**: mean squared error in standardised action units, Adam, a validation split *by episode*
(``val_fraction`` of the episodes, so no episode is in both), early stopping on the validation
loss with ``patience`` epochs; the best weights are restored.

**DAgger** (Ross et al., 2011): iteration 0 is BC on the expert dataset. Iteration ``i >= 1`` rolls
out the mixture ``pi_i = beta_i * expert + (1 - beta_i) * learner`` (chosen per step) on fresh
training episodes, the expert labels *every* visited state (each label is one expert query), the
labelled states are aggregated and the learner is trained further on the aggregate.
``beta_i = beta0 * decay ** (i - 1)`` (``schedule: exponential``) or a linear decay to 0
(``schedule: linear``). **Expert fallback** (optional, a SafeDAgger-like gate): the expert's
action is executed instead of the learner's when they differ by more than ``max_deviation``
(infinity norm, action units) or when the last step's clearance to a wall is below
``min_clearance`` m. The expert is queried at every state anyway, so the fallback costs no extra
queries; it keeps the rollouts out of crashes so that the later states of an episode are visited
too. The policy that is evaluated and saved never uses the expert.

**Data**: Minari datasets (:mod:`morph_gym_baselines.dataset`), named by ``dataset.id`` (ids under
``dataset.root``, or local dataset folders); the learner imitates ``infos["expert_action"]``.
The DAgger aggregate stays in memory; ``dagger.save_data: morph/NAME-v0`` also writes every
iteration's relabelled episodes as a Minari dataset (under ``dataset.root``), and
``dagger.save_iterates: true`` every iteration's policy (``iterates/dagger_NNN.pt``, for
:func:`ensemble`). ``network.members: K`` trains K networks the policy averages.

**Tiers**: ``tiers: [standard, sequence, tight, noisy]`` (names of :data:`morph_gym.TIERS`) trains
on several task tiers at once: DAgger's rollouts cycle through them (episode ``k`` of an iteration
flies tier ``k mod len(tiers)``, each tier with its own expert), and the validation rollouts run
``eval.episodes`` on each tier (the rates pooled over them, and per tier). The initial data is
whatever ``dataset.id`` lists (datasets of any tier). Without ``tiers``: ``MorphEntrance-v0``.

**Depth student**: ``network.type: depth`` trains :class:`morph_gym_baselines.depth.DepthPolicy`
on an env of ``observation.mode: depth`` made with ``observation.privileged: true``: the expert
labels from ``obs["privileged"]`` (:func:`~morph_gym_baselines.dataset.expert_view`), the student
reads ``obs["depth"]`` and ``obs["state"]`` only; the aggregate keeps compact frames
(:func:`morph_gym_baselines.depth.compact`), ``dagger.max_labels`` caps it, and its tiers may mix
the wall tier with the others. ``dataset.cycle_tiers: true`` records the initial expert episodes
cycling the tiers (``dataset.noise``: DART noise).

Seeds: every training episode uses a seed below 10 000 (dataset ``dataset.seed + k``, DAgger
iteration ``i`` ``dagger.seed + (i - 1) * episodes_per_iteration + k``, validation rollouts
``eval.seed + k``); the benchmark holds out 10 000..10 499.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import shutil
import time
from pathlib import Path
from typing import Any, Callable, Literal

import gymnasium as gym
import numpy as np
import torch
from minari.data_collector.episode_buffer import EpisodeBuffer
from minari.dataset.minari_dataset import MinariDataset
from torch import nn
from tqdm.auto import tqdm

import morph_gym  # (also registers the ids)
from morph_gym.config import deep_merge
from morph_gym.layout import (ACTION_DIM, OBS, OBS_WALL, Layout, mirror_action, mirror_obs,
                             obs_layout)
from morph_gym.rollout import rollout
from morph_gym.files import atomic_path, read_json, verify_digest, write_digest, write_json
from morph_gym.env import real_array
from morph_gym.params import finite_number
from morph_gym_baselines.features import (PLAN, WALL_FEATURES, PlanFeatures, expand_wall_row,
                                          wall_features)
from morph_gym_baselines.inference import WEIGHT_FORMATS, Int8Weights, quantize_int8
from morph_gym_baselines.dataset import (TRAINING_SEED_LIMIT, EpisodeRecorder, create_dataset,
                                         dataset_exists, expert_view, make_expert, open_dataset,
                                         outcomes, record_episodes, stack_observations, summary,
                                         transitions)
from morph_gym_baselines.history import HISTORY_FIELDS, ObsHistory
from morph_gym_baselines.normalizer import OBS_CLIP, Normalizer
from morph_gym_baselines.depth import (DEPTH_DEFAULTS, SENSOR_STUDENTS, DepthPolicy, aux_loss,
                                       compact, from_checkpoint, mirror_compact,
                                       with_aux_targets)

__all__ = ["Normalizer", "MLP", "mirror", "field_mask", "wall_features", "ImitationPolicy",
           "fit_bc", "elementwise_loss", "label_weights", "LOSSES", "tier_cycle",
           "beta_schedule", "dagger_rollout", "train", "load", "ensemble", "with_weights", "reselect",
           "DEFAULTS",
           "TRAINING_SEED_LIMIT"]

Kind = Literal["bc", "dagger"]

DEFAULTS: dict[str, Any] = {
    "expert": "nmpc",
    "expert_options": {},                        # keyword overrides for the expert (NMPC config)
    "env": {},                                   # gym.make kwargs, e.g. {"overrides": {...}}
    "tiers": None,                               # task tiers (morph_gym.TIERS names) or None
    # id: Minari dataset id(s) or local dataset folder(s); root: where the ids live (as
    # MINARI_DATASETS_PATH; None: that variable, else Minari's ~/.minari/datasets); no id: record
    # `episodes` expert episodes from `seed` (kept in memory, or written as the dataset `save`)
    # cycle_tiers: a fresh recording's episode k flies tier k mod len(tiers) (else the first);
    # noise: its DART noise (action units, on the executed action)
    "dataset": {"id": None, "root": None, "episodes": 100, "seed": 0, "save": None,
                "cycle_tiers": False, "noise": 0.0},
    # type: mlp (the flat privileged observation) | depth (obs["depth"] + obs["state"] of
    # observation.mode depth: morph_gym_baselines.depth; hidden: its head; depth: its encoder)
    # | tof (obs["tof"] + obs["state"], observation.mode tof) | blind (obs["state"] alone)
    "network": {"type": "mlp", "hidden": [256, 256], "activation": "tanh", "drop_fields": [],
                "depth": dict(DEPTH_DEFAULTS),
                "wall_features": False, "plan_features": False,
                # memory of an mlp student (morph_gym_baselines.history): these fields of the
                # observations `lags` steps back as extra inputs; lags [] none
                "history": {"lags": [], "fields": list(HISTORY_FIELDS)},
                # networks the policy averages, trained alike on the same data; network k
                # initialised and fitted with seed + k
                "members": 1},
    "training": {"lr": 1e-3, "weight_decay": 0.0, "batch_size": 256, "epochs": 200,
                 "val_fraction": 0.1, "patience": 20, "threads": 1, "mirror": False,
                 # the action standardisation's std floor: a label dimension the expert hardly
                 # moves (thrust on the wall task) would otherwise weigh its rare large values
                 # (a recovery's labels) by 1/floor^2 in the loss
                 "action_std_floor": 0.01,
                 # mse | huber: the Huber loss is quadratic within `huber_delta` standardised
                 # units of the label and linear beyond, so a few recovery labels far from the
                 # expert's usual actions pull no harder than their distance
                 "loss": "mse", "huber_delta": 1.0,
                 # labels within about `length` m of the next entrance's centre weigh up to
                 # 1 + gain times more (1 + gain * exp(-distance / length)); 0: all alike
                 "near_entrance": {"gain": 0.0, "length": 0.5},
                 # > 0: validation scores, and the fit keeps, an exponential moving average of the
                 # weights (updated after every step with this decay), not the last step's
                 # weights, so an iterate is not one noisy step's snapshot; 0: off
                 "ema_decay": 0.0},
    "eval": {"episodes": 50, "seed": 9000},
    "dagger": {"iterations": 5, "episodes_per_iteration": 20, "seed": 1000,
               "epochs_per_iteration": 60, "drop_failed_labels": False,
               # a cap on the aggregate's labels: the oldest episodes beyond it are dropped
               "max_labels": None,
               "save_data": None,                # Minari id for the relabelled DAgger episodes
               "ensemble_last": 1,
               # {tier: n}: with tiers, a tier's share of the rollouts (n episodes of it per
               # cycle through the tiers; default 1 each)
               "tier_weights": None,
               "keep": "last",                   # last | best (the best validation score)
               # also keep every iterate as iterates/<kind>_<iteration>.pt (for `ensemble`)
               "save_iterates": False,
               # a DAgger checkpoint to continue from: its networks (every member) and its
               # normalisation start the learner, and iteration 0 fits nothing
               "init": None,
               "beta": {"schedule": "exponential", "start": 0.5, "decay": 0.5},
               "fallback": {"enabled": True, "max_deviation": 0.6, "min_clearance": 0.03}},
}


LOSSES = ("mse", "huber")


def elementwise_loss(training: dict[str, Any]) -> Callable[[torch.Tensor, torch.Tensor],
                                                           torch.Tensor]:
    """The per-element BC loss of ``training`` (``loss``, ``huber_delta``) on standardised
    actions."""
    if training["loss"] == "huber":
        delta = float(training["huber_delta"])
        return lambda pred, target: torch.nn.functional.huber_loss(pred, target, reduction="none",
                                                                   delta=delta)
    return lambda pred, target: (pred - target) ** 2


def tier_cycle(tiers: list[Any], weights: dict[str, int] | None) -> list[Any]:
    """The tiers DAgger's rollouts cycle through: each of ``tiers`` in order, repeated its
    ``weights`` count (1 when absent), e.g. ``[a, b, b, c]`` for ``{b: 2}``."""
    return [t for t in tiers for _ in range((weights or {}).get(t, 1))]


def label_weights(obs: np.ndarray, near_entrance: dict[str, Any]) -> np.ndarray:
    """Per-label loss weights ``1 + gain * exp(-d / length)``, ``d`` the distance to the next
    entrance's centre (weight 1 once no entrance is left: its offset is then 0)."""
    off = np.asarray(obs, dtype=np.float64)[:, OBS["entrance_offset"]]
    d = np.linalg.norm(off, axis=1)
    w = 1.0 + float(near_entrance["gain"]) * np.exp(-d / float(near_entrance["length"]))
    return np.where(np.any(off != 0.0, axis=1), w, 1.0)


def resolve_config(config: dict[str, Any] | None) -> dict[str, Any]:
    """The config merged over :data:`DEFAULTS`; unknown keys and bad values raise naming the key."""
    if "path" in ((config or {}).get("dataset") or {}):
        raise ValueError("dataset.path: the .npz datasets are Minari datasets now: name them with "
                         "dataset.id (and dataset.root); convert an .npz with `python -m "
                         "morph_gym_baselines.dataset convert FILE.npz --dataset-id morph/NAME-v0`")
    # env and expert_options are free-form (gym.make kwargs, NMPC overrides)
    cfg = deep_merge(DEFAULTS, config, open_keys=frozenset({"env", "expert_options"}))
    t, d, e = cfg["training"], cfg["dagger"], cfg["eval"]
    if not float(t["action_std_floor"]) > 0.0:
        raise ValueError(f"training.action_std_floor: must be > 0, got {t['action_std_floor']}")
    if t["loss"] not in LOSSES:
        raise ValueError(f"training.loss: expected one of {sorted(LOSSES)}, got {t['loss']!r}")
    if not float(t["huber_delta"]) > 0.0:
        raise ValueError(f"training.huber_delta: must be > 0, got {t['huber_delta']}")
    if not (float(t["near_entrance"]["gain"]) >= 0.0 and float(t["near_entrance"]["length"]) > 0.0):
        raise ValueError(f"training.near_entrance: gain must be >= 0 and length > 0, got "
                         f"{t['near_entrance']}")
    if not 0.0 <= finite_number("training.ema_decay", t["ema_decay"]) < 1.0:
        raise ValueError(f"training.ema_decay: expected a number in [0, 1), got "
                         f"{t['ema_decay']!r}")
    if not 0.0 <= t["val_fraction"] < 1.0:
        raise ValueError(f"training.val_fraction: must be in [0, 1), got {t['val_fraction']}")
    for key, val in (("training.epochs", t["epochs"]), ("training.batch_size", t["batch_size"]),
                     ("dataset.episodes", cfg["dataset"]["episodes"])):
        if int(val) < 1:
            raise ValueError(f"{key}: must be >= 1, got {val}")
    if d["keep"] not in ("last", "best"):
        raise ValueError(f"dagger.keep: expected 'last' or 'best', got {d['keep']!r}")
    if d["keep"] == "best" and int(d["ensemble_last"]) != 1:
        raise ValueError("dagger.keep: 'best' keeps one iterate; set dagger.ensemble_last to 1")
    members = cfg["network"]["members"]
    if not isinstance(members, int) or isinstance(members, bool) or members < 1:
        raise ValueError(f"network.members: expected an integer >= 1, got {members!r}")
    if members > 1 and int(d["ensemble_last"]) != 1:
        raise ValueError("network.members: an ensemble of members keeps one iterate; set "
                         "dagger.ensemble_last to 1")
    if d["beta"]["schedule"] not in ("exponential", "linear", "constant"):
        raise ValueError(f"dagger.beta.schedule: expected exponential, linear or constant, got "
                         f"{d['beta']['schedule']!r}")
    top = {"dataset.seed": cfg["dataset"]["seed"] + cfg["dataset"]["episodes"],
           "dagger.seed": d["seed"] + d["iterations"] * d["episodes_per_iteration"],
           "eval.seed": e["seed"] + e["episodes"]}
    for key, end in top.items():
        if end > TRAINING_SEED_LIMIT:
            raise ValueError(f"{key}: training seeds reach {end - 1}, into the benchmark's "
                             f"held-out seeds (>= {TRAINING_SEED_LIMIT})")
    net = cfg["network"]
    if net["type"] != "mlp" and net["type"] not in SENSOR_STUDENTS:
        raise ValueError(f"network.type: expected one of {['mlp', *SENSOR_STUDENTS]}, got "
                         f"{net['type']!r}")
    depth = net["type"] in SENSOR_STUDENTS
    if depth:
        bad = {k: v for k, v in (("network.members", members != 1),
                                 ("network.activation", net["activation"] != "elu"),
                                 ("network.wall_features", bool(net["wall_features"])),
                                 ("network.plan_features", bool(net["plan_features"])),
                                 ("network.history.lags", bool(net["history"]["lags"])),
                                 ("network.drop_fields", bool(net["drop_fields"])),
                                 ("training.near_entrance.gain",
                                  float(t["near_entrance"]["gain"]) != 0.0),
                                 ("dagger.ensemble_last", int(d["ensemble_last"]) != 1),
                                 ("dagger.init", bool(d["init"]))) if v}
        if bad:
            raise ValueError(f"network.type: {net['type']}: {', '.join(bad)} not available for "
                             f"the sensor students (their defaults only)")
        aux_weight = finite_number("network.depth.aux_weight", net["depth"]["aux_weight"])
        if aux_weight < 0.0:
            raise ValueError(f"network.depth.aux_weight: expected a finite weight >= 0, got "
                             f"{net['depth']['aux_weight']!r}")
        if aux_weight > 0.0 and SENSOR_STUDENTS[net["type"]][0] is None:
            raise ValueError("network.depth.aux_weight: the blind student has no frames for an "
                             "auxiliary head to read")
    if d["max_labels"] is not None and int(d["max_labels"]) < 1:
        raise ValueError(f"dagger.max_labels: must be >= 1 or null, got {d['max_labels']}")
    tiers = cfg["tiers"]
    if tiers is not None:
        if (not isinstance(tiers, (list, tuple)) or not tiers or len(set(tiers)) != len(tiers)
                or any(t not in morph_gym.TIERS for t in tiers)):
            raise ValueError(f"tiers: expected distinct names of {sorted(morph_gym.TIERS)}, got "
                             f"{tiers!r}")
        if len({t in morph_gym.WALL_TIERS for t in tiers}) > 1 and not depth:
            raise ValueError(f"tiers: {tiers!r} mix observations of different sizes (the wall "
                             f"tiers {list(morph_gym.WALL_TIERS)} observe 67 entries, the others 27)")
        cfg["tiers"] = list(tiers)
    weights = d["tier_weights"]
    if weights is not None:
        if (not isinstance(weights, dict) or not weights
                or any(t not in (tiers or ()) for t in weights)
                or any(not isinstance(n, int) or isinstance(n, bool) or n < 1
                       for n in weights.values())):
            raise ValueError(f"dagger.tier_weights: expected a mapping of names listed in tiers "
                             f"({tiers!r}) to integers >= 1, got {weights!r}")
    field_mask(cfg["network"]["drop_fields"])
    _history(cfg["network"])
    if cfg["network"]["activation"] not in _ACTIVATIONS:
        raise ValueError(f"network.activation: expected one of {sorted(_ACTIVATIONS)}, got "
                         f"{cfg['network']['activation']!r}")
    return cfg


def _history(network: dict[str, Any]) -> ObsHistory | None:
    """The memory ``network.history`` describes (checked), or None without lags."""
    h = network.get("history") or {}
    return ObsHistory(h["lags"], h.get("fields", HISTORY_FIELDS)) if h.get("lags") else None


# ---------------------------------------------------------------------------------------------
def field_mask(drop_fields: list[str] | tuple[str, ...], layout: Layout = OBS) -> np.ndarray:
    """A float32 mask over ``layout`` (:data:`morph_gym.layout.OBS`, or ``OBS_WALL`` on envs that
    observe the wall): 0 on the named fields, 1 elsewhere."""
    bad = sorted(set(drop_fields) - set(layout.names))
    if bad:
        raise ValueError(f"network.drop_fields: unknown fields {bad} (expected some of "
                         f"{layout.names})")
    mask = np.ones(layout.dim, np.float32)
    for name in drop_fields:
        mask[layout[name]] = 0.0
    return mask


def mirror(obs: Any, act: np.ndarray | None = None):
    """The mirror image (y -> -y, the task's symmetry: :func:`morph_gym.layout.mirror_obs`,
    :func:`~morph_gym.layout.mirror_action`) of observations ``(n, 27)`` (or the depth student's
    compact data: :func:`morph_gym_baselines.depth.mirror_compact`) and, if given, actions
    ``(n, 7)``."""
    if isinstance(obs, dict):
        o = mirror_compact(obs)
    else:
        o = mirror_obs(obs)
    return o if act is None else (o, mirror_action(act))


_ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU}
_NP_ACT = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0),
           "elu": lambda x: np.where(x > 0, x, np.expm1(np.minimum(x, 0.0)))}


class MLP(nn.Module):
    """A plain MLP ``in -> hidden... -> out`` with a linear output layer."""

    def __init__(self, n_in: int, n_out: int, hidden: list[int], activation: str = "tanh"):
        super().__init__()
        layers: list[nn.Module] = []
        last = n_in
        for h in hidden:
            layers += [nn.Linear(last, int(h)), _ACTIVATIONS[activation]()]
            last = int(h)
        layers.append(nn.Linear(last, n_out))
        self.net = nn.Sequential(*layers)
        self.activation = activation
        self.hidden = [int(h) for h in hidden]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


class ImitationPolicy:
    """A trained BC/DAgger policy: ``predict(obs) -> (action, None)`` with SB3's signature.

    Accepts one observation ``(d,)`` or a batch ``(n, d)`` (``d`` = 27, or 67 on an env that
    observes the wall: the normalisation's size); returns float32 actions in
    ``[-1, 1]`` of shape ``(7,)`` or ``(n, 7)``. Stateless (``reset()`` does nothing).
    ``members``: further networks of the same shape and normalisation; the policy then acts with
    the mean of their actions (a snapshot ensemble, e.g. of the last DAgger iterations).
    A single observation goes through the compiled forward pass of :mod:`morph_gym_baselines.inference`
    (``compiled=False``, or no C compiler: the numpy pass, which batches always use).
    ``weights="int8"``: the hidden layers act as integer layers in both passes
    (:class:`~morph_gym_baselines.inference.Int8Weights`: int8 weights, one scale per output,
    within half a step of the float weights; the layer input in int16 steps); the trained float
    weights stay what is saved.
    ``history``: the student's memory (:class:`~morph_gym_baselines.history.ObsHistory`), its
    extra inputs after the other features; the policy then keeps the episode's recent observations
    (``reset()``, or ``episode_start`` for rows of a batch, starts over), and one ``predict`` call
    is one control step.
    """

    def __init__(self, model: MLP, obs_norm: Normalizer, act_norm: Normalizer,
                 drop_fields: list[str] | tuple[str, ...] = (), members: list[MLP] | None = None,
                 compiled: bool = True, wall_frame: bool = False,
                 plan: PlanFeatures | None = None, weights: str = "float32",
                 history: ObsHistory | None = None):
        if weights not in WEIGHT_FORMATS:
            raise ValueError(f"weights: expected one of {WEIGHT_FORMATS}, got {weights!r}")
        self.weights = weights
        self.model = model
        self.compiled = compiled
        self.members = list(members or [])
        self.obs_norm, self.act_norm = obs_norm, act_norm
        self.drop_fields = list(drop_fields)
        self.wall_frame = bool(wall_frame)          # wall_features() before the network
        self.plan = plan                            # and the plan's features after them
        self.history = history                      # and the memory's inputs last
        extra = ((WALL_FEATURES if self.wall_frame else 0) + (PLAN.dim if plan is not None else 0)
                 + (history.dim if history is not None else 0))
        self.obs_dim = int(self.obs_norm.mean.size) - extra
        self.mask = np.concatenate([field_mask(self.drop_fields, obs_layout(self.obs_dim)),
                                    np.ones(extra, np.float32)])
        # a wall observation with both feature sets: one compiled call computes them
        self._fused = (self.wall_frame and plan is not None and self.obs_dim == OBS_WALL.dim
                       and history is None)
        self.refresh()

    @property
    def networks(self) -> list[MLP]:
        """Every network the policy averages (the trained one first)."""
        return [self.model] + self.members

    def refresh(self) -> None:
        """Copy the torch weights into the numpy forward pass (after training steps).

        The observation standardisation is one multiply-add (the dropped fields' mask folded into
        it); the action de-standardisation is folded into the last layer; the members' weights
        are stacked so that an ensemble costs one matrix product per layer, not one per member.
        """
        per = []
        for net in self.networks:
            lin = [m for m in net.net if isinstance(m, nn.Linear)]
            per.append(([m.weight.detach().cpu().numpy().astype(np.float32).T for m in lin],
                        [m.bias.detach().cpu().numpy().astype(np.float32) for m in lin]))
        n_layers = len(per[0][0])
        if any(len(w) != n_layers for w, _ in per):
            raise ValueError("members: every network needs the same layers")
        self._w = [np.stack([w[i] for w, _ in per]) for i in range(n_layers)]
        self._b = [np.stack([b[i] for _, b in per])[:, None, :] for i in range(n_layers)]
        std, mean = self.act_norm.std, self.act_norm.mean
        self._w[-1] = self._w[-1] * std
        self._b[-1] = self._b[-1] * std + mean
        if self.weights == "int8":        # the hidden layers; the small output layer stays float
            if self.model.activation != "tanh" or self.obs_norm.clip is None:
                raise ValueError("weights: int8 needs bounded layer inputs (tanh activations and "
                                 f"clipped observations), got {self.model.activation!r}, clip "
                                 f"{self.obs_norm.clip}")
            self._w[:-1] = [quantize_int8(w, self.obs_norm.clip if i == 0 else 1.0)
                            for i, w in enumerate(self._w[:-1])]
        self._scale = (self.mask / self.obs_norm.std).astype(np.float32)
        self._shift = (self.obs_norm.mean * self._scale).astype(np.float32)
        self._clip = self.obs_norm.clip
        self._act = _NP_ACT[self.model.activation]
        self._fast: Any = None          # built at the first single-observation predict

    def _compiled_forward(self) -> Any:
        if self._fast is None:
            from morph_gym_baselines.inference import try_compile

            fast = try_compile(self._w, [b[:, 0, :] for b in self._b], self._scale, self._shift,
                               self._clip, self.model.activation)
            self._fast = fast if fast is not None else False
        return self._fast

    def sibling(self, net: MLP | None = None) -> "ImitationPolicy":
        """A policy with this one's normalisation and input features and the network ``net``
        (default: a freshly initialised one of this one's shape, torch's current seed)."""
        if net is None:
            net = MLP(self.model.net[0].in_features, ACTION_DIM, self.model.hidden,
                      self.model.activation)
        return ImitationPolicy(net, self.obs_norm, self.act_norm, self.drop_fields,
                               compiled=self.compiled, wall_frame=self.wall_frame, plan=self.plan,
                               weights=self.weights,
                               history=None if self.history is None else self.history.fresh())

    def reset(self) -> None:
        """Forget the episode's observations (a policy with ``history``; else nothing)."""
        if self.history is not None:
            self.history.reset()

    def expand(self, obs: np.ndarray) -> np.ndarray:
        """The observation(s) ``(n, d)`` as the normalisation sees them (with
        :func:`wall_features` when ``wall_frame``, then the :class:`PlanFeatures`)."""
        return expand_features(obs, self.wall_frame, self.plan)

    def features(self, obs: np.ndarray, ep_ids: np.ndarray | None = None) -> np.ndarray:
        """The network input of rows ``obs``: standardised, clipped observation with dropped
        fields zeroed; with ``history``, its inputs from the rows' episodes (``ep_ids``)."""
        x = training_features(obs, self.wall_frame, self.plan, self.history, ep_ids)
        return self.obs_norm.normalize(x) * self.mask

    def training_inputs(self, obs: np.ndarray, ep_ids: np.ndarray) -> torch.Tensor:
        """:meth:`features` of training rows, as the tensor :func:`fit_bc` indexes."""
        return torch.from_numpy(self.features(obs, ep_ids))

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The action(s) for ``obs`` (d,) or (n, d); SB3 signature."""
        o = real_array(obs, "obs", np.float32)
        single = o.ndim == 1
        d = self.obs_dim
        if o.shape[-1] != d or o.ndim not in (1, 2):
            raise ValueError(f"obs: expected shape ({d},) or (n, {d}), got {o.shape}")
        if single and self._fused and self.compiled and self._compiled_forward():
            # the whole per-step cost in two compiled calls: features, then the network
            if not expand_wall_row(o, self.plan, self._fast.input):
                raise ValueError("obs: non-finite values")
            return self._fast.run(), None
        if self.wall_frame or self.plan is not None or self.history is not None:
            if not np.isfinite(o).all():
                raise ValueError("obs: non-finite values")
            raw = o.reshape(-1, d)
            o = self.expand(raw)
            if self.history is not None:
                o = np.concatenate([o, self.history.step(raw, episode_start)], axis=1)
            o = o[0] if single else o
        if single and self.compiled and self._compiled_forward():
            return self._fast(o), None
        if not np.isfinite(o).all():
            raise ValueError("obs: non-finite values")
        h = o.reshape(-1, o.shape[-1]) * self._scale - self._shift
        if self._clip is not None:
            np.clip(h, -self._clip, self._clip, out=h)
        last = len(self._w) - 1
        for i, (w, b) in enumerate(zip(self._w, self._b)):
            h = (w.matmul(h) if isinstance(w, Int8Weights) else np.matmul(h, w)) + b
            if i < last:
                h = self._act(h)
        a = h[0] if len(h) == 1 else h.mean(axis=0)
        a = np.clip(a, -1.0, 1.0).astype(np.float32, copy=False)
        return (a[0] if single else a), None


# ---------------------------------------------------------------------------------------------
def _split_by_episode(ep_ids: np.ndarray, fraction: float, rng: np.random.Generator
                      ) -> tuple[np.ndarray, np.ndarray]:
    eps = np.unique(ep_ids)
    n_val = int(round(fraction * len(eps)))
    if fraction > 0 and len(eps) >= 2:
        n_val = max(1, min(n_val, len(eps) - 1))
    else:
        n_val = 0
    val_eps = rng.permutation(eps)[:n_val]
    val = np.isin(ep_ids, val_eps)
    return np.flatnonzero(~val), np.flatnonzero(val)


def fit_bc(policy: ImitationPolicy, obs: np.ndarray, act: np.ndarray, ep_ids: np.ndarray,
           training: dict[str, Any], seed: int, epochs: int | None = None,
           progress: bool = True, desc: str = "bc", curve: list[dict[str, Any]] | None = None,
           extra: dict[str, Any] | None = None) -> dict[str, float]:
    """Behaviour cloning of ``policy`` on ``(obs, act)``, validation split by episode id.

    ``training.loss`` (MSE or Huber) in standardised action units, each label weighted by
    ``training.near_entrance``, Adam, early stopping after ``patience`` epochs without a better
    validation loss (the best weights are restored; with ``training.ema_decay`` > 0 the weights
    scored and restored are the moving average of the steps' weights). Appends one row per epoch
    to ``curve``.
    Returns ``{"train_loss", "val_loss", "epochs", "best_epoch"}`` (and for a sensor student with
    an auxiliary head that epoch's ``aux_*`` metrics, :func:`~morph_gym_baselines.depth.
    aux_metrics`, on the validation split). Keys ``training`` lacks take
    their :data:`DEFAULTS`.
    """
    t = {**DEFAULTS["training"], **training}
    rng = np.random.default_rng(seed)
    torch.manual_seed(seed)
    tr, va = _split_by_episode(np.asarray(ep_ids), float(t["val_fraction"]), rng)
    ep_ids = np.asarray(ep_ids)
    if t.get("mirror", False):         # mirrored copies stay on their episode's side of the split
        mo, ma = mirror(obs, act)
        n = len(ma)
        obs, act = _concat([obs, mo]), np.concatenate([act, ma])
        tr, va = np.concatenate([tr, tr + n]), np.concatenate([va, va + n])
        ep_ids = np.concatenate([ep_ids, ep_ids + int(ep_ids.max()) + 1])   # episodes of their own
    # x[j]: the network input of rows j (a tensor, or the student's own indexable inputs)
    x = policy.training_inputs(obs, ep_ids)
    y = torch.from_numpy(policy.act_norm.normalize(act))
    w = (torch.ones(len(act), 1) if float(t["near_entrance"]["gain"]) == 0.0 else
         torch.from_numpy(label_weights(obs, t["near_entrance"]).astype(np.float32))[:, None])
    # a sensor student's auxiliary head: its loss joins the action's in training; validation and
    # early stopping see the action's alone, so they compare with a student without the head
    aux_y = policy.aux_targets(obs) if hasattr(policy, "aux_targets") else None
    aux_w = float(getattr(policy, "aux_weight", 0.0))
    model = policy.model
    decay = float(t["ema_decay"])
    ema = (torch.optim.swa_utils.AveragedModel(
        model, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(decay))
        if decay > 0.0 else None)
    scored = model if ema is None else ema.module   # what validation scores and the fit keeps
    opt = torch.optim.Adam(model.parameters(), lr=float(t["lr"]),
                           weight_decay=float(t["weight_decay"]))
    bs = int(t["batch_size"])
    n_epochs = int(epochs if epochs is not None else t["epochs"])
    patience = int(t["patience"])
    best, best_state, best_epoch, since = math.inf, None, 0, 0
    tr_loss = va_loss = math.nan
    aux_va: dict[str, float] = {}
    loss_fn = elementwise_loss(t)

    def outputs(j: Any, net: torch.nn.Module = model) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The action and (with the head) the auxiliary outputs of ``net`` on rows ``j``."""
        return (net(x[j]), None) if aux_y is None else net.forward_aux(x[j])

    def loss_on(idx: np.ndarray) -> tuple[float, dict[str, float]]:
        scored.eval()
        total, aux_rows = 0.0, []
        with torch.no_grad():
            for j in np.array_split(idx, max(1, len(idx) // 8192)):
                pred, aux_pred = outputs(j, scored)
                if aux_pred is not None:
                    aux_rows.append((aux_pred, aux_y[j]))
                total += float((w[j] * loss_fn(pred, y[j])).sum())
        metrics = (policy.aux_metrics(torch.cat([a for a, _ in aux_rows]),
                                      torch.cat([b for _, b in aux_rows])) if aux_rows else {})
        return total / (float(w[idx].sum()) * ACTION_DIM), metrics

    bar = tqdm(range(1, n_epochs + 1), desc=desc, unit="epoch", disable=not progress,
               leave=False)
    for epoch in bar:
        model.train()
        perm = tr[rng.permutation(len(tr))]
        total = 0.0
        for s in range(0, len(perm), bs):
            j = torch.from_numpy(perm[s:s + bs])
            pred, aux_pred = outputs(j)
            loss = (w[j] * loss_fn(pred, y[j])).sum() / (w[j].sum() * ACTION_DIM)
            if aux_pred is not None:
                loss = loss + aux_w * aux_loss(aux_pred, aux_y[j]).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            if ema is not None:
                ema.update_parameters(model)
            total += float(loss.detach()) * len(j)
        tr_loss = total / max(1, len(perm))
        va_loss, va_aux = loss_on(va) if len(va) else (tr_loss, {})
        if curve is not None:
            curve.append({**(extra or {}), "epoch": epoch, "train_loss": tr_loss,
                          "val_loss": va_loss, **va_aux})
        if va_loss < best - 1e-6:
            best, best_epoch, since, aux_va = va_loss, epoch, 0, va_aux
            best_state = copy.deepcopy(scored.state_dict())
        else:
            since += 1
        bar.set_postfix(train=f"{tr_loss:.4f}", val=f"{va_loss:.4f}", best=best_epoch)
        if since >= patience:
            break
    if best_state is not None:
        model.load_state_dict(best_state)
    elif ema is not None:              # (no epoch ran) the average is the model itself
        model.load_state_dict(scored.state_dict())
    policy.refresh()
    return {"train_loss": tr_loss, "val_loss": best, "epochs": epoch, "best_epoch": best_epoch,
            **aux_va}


def beta_schedule(iteration: int, beta: dict[str, Any], iterations: int) -> float:
    """Expert share of DAgger iteration ``iteration >= 1`` (iteration 0 is pure expert data)."""
    b0 = float(beta["start"])
    if beta["schedule"] == "exponential":
        return b0 * float(beta["decay"]) ** (iteration - 1)
    if beta["schedule"] == "linear":
        return b0 * max(0.0, 1.0 - (iteration - 1) / max(1, iterations - 1))
    return b0


class _DaggerPilot:
    """DAgger's executor: the expert labels every state; its action is executed with probability
    ``beta`` or, with the fallback on, when the learner strays from it (``max_deviation``) or the
    clearance is low (``min_clearance``); the learner's otherwise."""

    def __init__(self, learner: ImitationPolicy, expert: Any, beta: float,
                 rng: np.random.Generator, fallback: dict[str, Any]):
        self.learner, self.expert, self.beta, self.rng = learner, expert, beta, rng
        self.use_fb = bool(fallback.get("enabled", False))
        self.dev_max = float(fallback.get("max_deviation", math.inf))
        self.clear_min = float(fallback.get("min_clearance", -math.inf))
        self.clearance = math.inf       # the last observed clearance (set by the loop)
        self.fails0 = getattr(expert, "fallbacks", None)
        self.labels: list[np.ndarray] = []
        self.failed_labels: list[bool] = []
        self.by = 0
        self.stats = {"queries": 0, "expert_steps": 0, "fallback_steps": 0, "steps": 0,
                      "expert_ms": 0.0, "failed_labels": 0}

    def reset(self) -> None:
        for policy in (self.expert, self.learner):     # (a learner with memory starts afresh)
            if hasattr(policy, "reset"):
                policy.reset()
        self.fails0 = getattr(self.expert, "fallbacks", None)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        st = self.stats
        t0 = time.perf_counter()
        a_exp, _ = self.expert.predict(expert_view(obs), deterministic=True)
        st["expert_ms"] += (time.perf_counter() - t0) * 1e3
        a_exp = np.asarray(a_exp, dtype=np.float32).reshape(-1)
        st["queries"] += 1
        fails = getattr(self.expert, "fallbacks", None)   # the NMPC counts its failed solves
        failed = fails is not None and self.fails0 is not None and fails > self.fails0
        self.fails0 = fails
        st["failed_labels"] += int(failed)
        self.failed_labels.append(failed)
        self.labels.append(a_exp)
        a_l, _ = self.learner.predict(obs)
        if self.rng.random() < self.beta:
            a, self.by = a_exp, 1
            st["expert_steps"] += 1
        elif self.use_fb and (float(np.max(np.abs(a_l - a_exp))) > self.dev_max
                              or self.clearance < self.clear_min):
            a, self.by = a_exp, 2
            st["fallback_steps"] += 1
        else:
            a, self.by = a_l, 0
        return np.asarray(a, np.float32), None


def dagger_rollout(env: gym.Env, learner: ImitationPolicy, expert: Any, seed: int, beta: float,
                   rng: np.random.Generator, fallback: dict[str, Any],
                   drop_failed: bool = False, episodes: list[EpisodeBuffer] | None = None
                   ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """One DAgger episode: the mixture acts, the expert labels every visited state.

    Returns ``(observations, expert_actions, stats)`` with ``stats`` counting expert queries,
    steps executed by the expert (beta draws and fallbacks) and the outcome. ``episodes``: append
    the whole episode there as a Minari ``EpisodeBuffer`` (the fields of
    :mod:`morph_gym_baselines.dataset`, plus ``infos["expert_failed"]``, True where the expert's
    solve failed, and ``infos["executor"]``: 0 learner, 1 expert by the beta draw, 2 expert by the
    fallback; -1 on the final observation), every label kept.
    """
    pilot = _DaggerPilot(learner, expert, beta, rng, fallback)
    rec = EpisodeRecorder()
    who: list[int] = []

    def on_reset(obs, info):
        rec.on_reset(obs, info)
        pilot.clearance = float(info["clearance"])

    def on_step(step):
        rec.on_step(step)
        who.append(pilot.by)
        pilot.clearance = float(step.info["clearance"])

    result = rollout(env, pilot, seed, on_reset=on_reset, on_step=on_step)
    st, A, failed_l = pilot.stats, pilot.labels, pilot.failed_labels
    st["steps"] = result.steps
    st["success"] = result.success
    st["collision"] = result.collision
    if episodes is not None:
        extra = {"expert_failed": np.asarray(failed_l + [False]),
                 "executor": np.asarray(who + [-1], np.int64)}
        episodes.append(rec.buffer(None, seed, A, extra))
    keep = ~(np.asarray(failed_l, bool) & drop_failed)
    obs = with_aux_targets(stack_observations(rec.obs[:-1]), rec.infos)
    obs = {k: v[keep] for k, v in obs.items()} if isinstance(obs, dict) else obs[keep]
    return obs, np.asarray(A, np.float32)[keep], st


# ---------------------------------------------------------------------------------------------
def _mlp(state_dict: dict[str, Any], hidden: list[int], activation: str, n_in: int) -> MLP:
    """An MLP of the policy's shape holding ``state_dict`` (eval mode)."""
    net = MLP(n_in, ACTION_DIM, [int(h) for h in hidden], activation)
    net.load_state_dict(state_dict)
    return net.eval()


def expand_features(obs: np.ndarray, wall: bool, plan: PlanFeatures | None) -> np.ndarray:
    """Observations ``(n, d)`` with the features a student computes itself appended."""
    o = np.asarray(obs, dtype=np.float32)
    x = wall_features(o) if wall else o
    return x if plan is None else np.concatenate([x, plan(o)], axis=1)


def training_features(obs: np.ndarray, wall: bool, plan: PlanFeatures | None,
                      history: ObsHistory | None, ep_ids: np.ndarray | None) -> np.ndarray:
    """Training rows ``(n, d)`` as the normalisation sees them: :func:`expand_features`, then
    the memory's inputs from the rows' episodes (``ep_ids``, needed with a ``history``)."""
    x = expand_features(obs, wall, plan)
    if history is None:
        return x
    if ep_ids is None:
        raise ValueError("ep_ids: a student with network.history needs the rows' episodes")
    return np.concatenate([x, history.training(obs, ep_ids)], axis=1)


def _new_policy(obs: np.ndarray, act: np.ndarray, network: dict[str, Any],
                training: dict[str, Any], env_cfg: Any = None,
                exact: dict[str, Any] | None = None, ep_ids: np.ndarray | None = None) -> Any:
    """A fresh student for the data ``(obs, act)`` (``ep_ids``: the rows' episodes, which a
    student with ``network.history`` needs), its normalisation fitted on it."""
    if network.get("type", "mlp") in SENSOR_STUDENTS:
        return DepthPolicy.create(obs, act, network, training)
    wall = bool(network.get("wall_features", False))
    plan = PlanFeatures(env_cfg, exact) if network.get("plan_features", False) else None
    history = _history(network)
    x = training_features(obs, wall, plan, history, ep_ids)
    model = MLP(x.shape[1], ACTION_DIM, list(network["hidden"]), network["activation"])
    return ImitationPolicy(model, Normalizer.fit(x, clip=OBS_CLIP),
                           Normalizer.fit(act, eps=float(training["action_std_floor"])),
                           network.get("drop_fields", []), wall_frame=wall, plan=plan,
                           history=history)


def _continued_policy(path: str | Path, network: dict[str, Any], n_in: int) -> ImitationPolicy:
    """The checkpoint ``dagger.init`` names, checked against the config's network and data."""
    policy = load("dagger", path)
    history = _history(network)
    found = {"hidden": policy.model.hidden, "activation": policy.model.activation,
             "members": len(policy.networks), "wall_features": policy.wall_frame,
             "plan_features": policy.plan is not None,
             "history": None if policy.history is None else policy.history.spec()}
    want = {"hidden": [int(h) for h in network["hidden"]], "activation": network["activation"],
            "members": int(network["members"]),
            "wall_features": bool(network.get("wall_features", False)),
            "plan_features": bool(network.get("plan_features", False)),
            "history": None if history is None else history.spec()}
    wrong = {k: v for k, v in found.items() if v != want[k]}
    if wrong:
        raise ValueError(f"dagger.init: {path} holds {wrong}; the config's network has "
                         f"{ {k: want[k] for k in wrong} }")
    if list(policy.drop_fields) != list(network.get("drop_fields", [])):
        raise ValueError(f"dagger.init: {path} drops {policy.drop_fields}, the config "
                         f"{network.get('drop_fields', [])}")
    if policy.obs_dim != n_in:
        raise ValueError(f"dagger.init: {path} reads observations of {policy.obs_dim} entries, "
                         f"the data holds {n_in}")
    for net in policy.networks:
        net.train()
    return policy


def _expert_dataset(cfg: dict[str, Any], env: gym.Env, expert: Callable[..., Any], progress: bool,
                    envs: dict[Any, gym.Env] | None = None,
                    shrink: Callable[[Any], Any] = lambda obs: obs) -> dict[str, Any]:
    """The data the learner starts from: the Minari dataset(s) ``dataset.id`` (their first
    ``dataset.episodes`` episodes, in the listed order), else a fresh expert recording (written
    as the dataset ``dataset.save`` when set). Returns ``obs``, ``act`` (labels), ``ep``
    (episode ids), ``episodes`` and the expert's rates and speed on that data."""
    d = cfg["dataset"]
    want = int(d["episodes"])
    stats: dict[str, Any] = {}
    if d["id"]:
        ids = [d["id"]] if isinstance(d["id"], (str, Path)) else list(d["id"])
        source: Any = [open_dataset(i, d["root"]) for i in ids]
        n_ep = sum(ds.total_episodes for ds in source)
        if n_ep < want:
            raise ValueError(f"dataset.id: {', '.join(map(str, ids))} hold {n_ep} episodes; "
                             f"dataset.episodes asks for {want}")
        metas = [summary(ds) for ds in source]
        secs = sum(m.get("seconds", math.nan) for m in metas)
        steps = sum(m.get("total_steps", math.nan) for m in metas)
        ms = sum(m.get("expert_compute_ms_mean", math.nan) * m.get("total_steps", math.nan)
                 for m in metas)
        stats = {"transitions_per_second": steps / secs if secs > 0 else math.nan,
                 "expert_compute_ms_mean": ms / steps if steps > 0 else math.nan}
    elif d["cycle_tiers"] and envs and len(envs) > 1:
        # episode k flies tier k mod len(tiers), seed dataset.seed + k
        tiers, source, metas = list(envs), [], []
        for k in tqdm(range(want), desc="dataset (tiers)", unit="ep", disable=not progress):
            tier = tiers[k % len(tiers)]
            bufs, meta = record_episodes(expert(tier), 1, int(d["seed"]) + k, env=envs[tier],
                                         progress=False, noise=float(d["noise"]))
            source += bufs
            metas.append(meta)
        secs = sum(m["seconds"] for m in metas)
        steps = sum(m["total_steps"] for m in metas)
        stats = {"transitions_per_second": steps / secs if secs > 0 else math.nan,
                 "expert_compute_ms_mean": sum(m["expert_compute_ms_mean"] * m["total_steps"]
                                               for m in metas) / max(1, steps)}
        if d["save"]:
            raise ValueError("dataset.save: a recording that cycles the tiers is kept in memory")
    else:
        source, meta = record_episodes(expert(), want, int(d["seed"]), env=env, progress=progress,
                                       noise=float(d["noise"]))
        stats = {k: meta[k] for k in ("transitions_per_second", "expert_compute_ms_mean")}
        if d["save"]:
            create_dataset(d["save"], source, env, meta, root=d["root"])
    if (isinstance(source, list) and source and isinstance(source[0], EpisodeBuffer)
            and isinstance(source[0].observations, dict)):
        # episode by episode, each shrunk (the tiers' privileged vectors differ in size)
        parts = [transitions([b]) for b in source[:want]]
        obs = _concat([shrink(with_aux_targets(p[0], b.infos)) for b, p in zip(source, parts)])
        act = np.concatenate([p[1] for p in parts])
        ep = np.concatenate([np.full(len(p[1]), k, np.int64) for k, p in enumerate(parts)])
        seeds = np.concatenate([p[3] for p in parts])
    else:
        obs, act, ep, seeds = transitions(source, want)
        obs = shrink(obs)
    if int(seeds.max()) >= TRAINING_SEED_LIMIT:
        raise ValueError(f"dataset.id: {d['id']} holds reset seeds >= {TRAINING_SEED_LIMIT} (the "
                         "benchmark's held-out seeds)")
    success, failed = outcomes(source, want)
    return {"obs": obs, "act": act, "ep": ep, "episodes": len(seeds),
            "success_rate": float(success.mean()), "failure_rate": float(failed.mean()), **stats}


def _save_dagger_data(dataset_id: str, saved: MinariDataset | None,
                      episodes: list[EpisodeBuffer], env: gym.Env, iteration: int, beta: float,
                      cfg: dict[str, Any]) -> MinariDataset:
    """Write one DAgger iteration's relabelled episodes to the Minari dataset ``dataset_id``
    (under ``dataset.root``): created at the first iteration, extended at the next ones; each
    episode's metadata holds its ``dagger_iteration`` and ``beta``."""
    first = 0 if saved is None else saved.total_episodes
    if saved is None:
        d = cfg["dagger"]
        meta = {"env_id": env.spec.id if env.spec is not None else None, "expert": cfg["expert"],
                "behaviour": "DAgger mixture", "seed": int(d["seed"]),
                "episodes_per_iteration": int(d["episodes_per_iteration"]),
                "dagger": d, "expert_datasets": cfg["dataset"]["id"]}
        saved = create_dataset(
            dataset_id, episodes, env, meta, root=cfg["dataset"]["root"],
            description="morph-gym DAgger rollouts: the beta-mixture of learner and expert flies "
                        "(infos['executor']: 0 learner, 1 expert by the beta draw, 2 expert by the "
                        "fallback), infos['expert_action'] is the expert's label of every state "
                        "(infos['expert_failed']: its solve failed); episode metadata: "
                        "dagger_iteration, beta.")
    else:
        saved.update_dataset_from_buffer(episodes)
    saved.storage.update_episode_metadata(
        [{"dagger_iteration": int(iteration), "beta": float(beta)} for _ in episodes],
        range(first, first + len(episodes)))
    return saved


def _evaluate(policy: ImitationPolicy, envs: dict[str | None, gym.Env], ev: dict[str, Any]
              ) -> dict[str, Any]:
    """Validation rollouts of the learner alone, ``eval.episodes`` on each env; the summary
    pooled over them, with ``per_tier`` rates when there are several."""
    from morph_gym.evaluate import evaluate, summarize

    episodes, per = [], {}
    for tier, env in envs.items():
        summary, eps = evaluate(policy, int(ev["episodes"]), int(ev["seed"]), env=env,
                                progress=False)
        episodes += eps
        per[tier] = summary
    if len(envs) == 1:
        return next(iter(per.values()))
    return {**summarize(episodes), "per_tier": {t: _rates(s) for t, s in per.items()}}


def _fit_row(fit: dict[str, Any]) -> dict[str, Any]:
    """What an iteration's row of the DAgger log keeps of its fit: the validation loss, and a
    sensor student's auxiliary-head metrics when it has the head."""
    return {"val_loss": fit["val_loss"], **{k: v for k, v in fit.items() if k.startswith("aux_")}}


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)


# a weight this large in magnitude is corruption, not training (the networks here hold O(1)
# weights); int8 layers would otherwise scale it into every other weight of its row
_WEIGHT_BOUND = 1e6


def write_checkpoint(obj: dict[str, Any], path: Path) -> Path:
    """``torch.save`` ``obj`` at ``path`` atomically, with its content hash beside it
    (``NAME.pt.sha256``, checked by :func:`load`)."""
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)
    write_digest(path)
    return path


def _check_tensors(obj: Any, path: Path, where: str = "") -> None:
    """``ValueError`` naming the file and the entry of a checkpoint whose tensor holds NaN,
    inf or a weight beyond :data:`_WEIGHT_BOUND`."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            _check_tensors(v, path, f"{where}.{k}" if where else str(k))
    elif isinstance(obj, (list, tuple)):
        for k, v in enumerate(obj):
            _check_tensors(v, path, f"{where}[{k}]")
    elif isinstance(obj, torch.Tensor) and obj.is_floating_point():
        if not torch.isfinite(obj).all():
            raise ValueError(f"--model: {path}: {where} holds NaN or inf")
        if obj.numel() and float(obj.abs().max()) > _WEIGHT_BOUND:
            raise ValueError(f"--model: {path}: {where} holds a value of magnitude "
                             f"{float(obj.abs().max()):.3g} (corrupt)")


def _save(kind: str, policy: Any, cfg: dict[str, Any], seed: int, out_dir: Path,
          result: dict[str, Any]) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{kind}.pt"
    if hasattr(policy, "checkpoint"):          # the depth student's own format
        write_checkpoint({"kind": kind, **policy.checkpoint()}, path)
    else:
        _save_mlp(kind, policy, cfg, path)
    write_json(out_dir / f"{kind}.json",
               {"kind": kind, "seed": seed, "config": cfg, "result": result,
                "torch": torch.__version__}, indent=2, default=float)
    return path


def _save_mlp(kind: str, policy: ImitationPolicy, cfg: dict[str, Any], path: Path) -> None:
    write_checkpoint({"kind": kind, "state_dict": policy.model.state_dict(),
                "members": [m.state_dict() for m in policy.members],
                "obs_mean": torch.from_numpy(policy.obs_norm.mean),
                "obs_std": torch.from_numpy(policy.obs_norm.std),
                "act_mean": torch.from_numpy(policy.act_norm.mean),
                "act_std": torch.from_numpy(policy.act_norm.std),
                "hidden": [int(h) for h in cfg["network"]["hidden"]],
                "activation": cfg["network"]["activation"],
                "drop_fields": list(policy.drop_fields), "wall_frame": policy.wall_frame,
                "plan": None if policy.plan is None else policy.plan.spec(),
                "history": None if policy.history is None else policy.history.spec(),
                "weights": policy.weights}, path)


def _plot_dagger(rows: list[dict[str, Any]], expert_rate: float | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    q = [r["expert_queries"] for r in rows]
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.plot(q, [r["success_rate_passable"] for r in rows], "o-", label="DAgger: success (passable)")
    ax.plot(q, [r["collision_rate"] for r in rows], "s--", label="DAgger: collision rate")
    if expert_rate is not None and math.isfinite(expert_rate):
        ax.axhline(expert_rate, color="k", lw=0.8, ls=":", label="expert success (its dataset)")
    for r in rows:
        ax.annotate(f"i={r['iteration']}", (r["expert_queries"], r["success_rate_passable"]),
                    textcoords="offset points", xytext=(3, 4), fontsize=7)
    ax.set_xlabel("expert queries (labelled states)")
    ax.set_ylabel("rate on validation episodes")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def train(kind: Kind, config: dict[str, Any], out_dir: Path, seed: int, expert: Any = None,
          progress: bool = True) -> Path:
    """Train a ``"bc"`` or ``"dagger"`` policy; returns the checkpoint path (``out_dir/kind.pt``).

    Writes next to it ``kind.json`` (the resolved config, the seed and the final metrics),
    ``learning_curve.csv`` (per epoch) and, for DAgger, ``dagger_curve.csv`` and
    ``dagger_success_vs_queries.png`` (success and collisions on the validation episodes against
    the cumulative number of expert queries). ``expert`` defaults to the config's ``expert``
    (``"nmpc"``: ``morph_gym.nmpc.NMPCPolicy``; ``"scripted"``).
    """
    if kind not in ("bc", "dagger"):
        raise ValueError(f"kind: expected 'bc' or 'dagger', got {kind!r}")
    cfg = resolve_config(config)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(cfg["training"]["threads"]))
    tiers: list[str | None] = list(cfg["tiers"] or [None])
    envs = {t: gym.make(morph_gym.TIERS[t] if t else "MorphEntrance-v0", **cfg["env"])
            for t in tiers}
    env = envs[tiers[0]]
    made: dict[str | None, Any] = {t: expert for t in tiers} if expert is not None else {}

    def get_expert(tier: str | None = tiers[0]) -> Any:
        """The expert of a tier's env, built only when needed (not for BC on a saved dataset)."""
        if tier not in made:
            made[tier] = make_expert(cfg["expert"], envs[tier], **cfg["expert_options"])
        return made[tier]

    t_start = time.perf_counter()
    save_data = cfg["dagger"]["save_data"] if kind == "dagger" else None
    if save_data and dataset_exists(save_data, cfg["dataset"]["root"]):
        raise ValueError(f"dagger.save_data: the dataset {save_data} exists already")
    shrink = _compactor(cfg["network"])       # the observations as the aggregate keeps them
    data = _expert_dataset(cfg, env, get_expert, progress, envs, shrink)
    obs, act, ep = data["obs"], data["act"], data["ep"]
    init = cfg["dagger"]["init"] if kind == "dagger" else None
    if init:
        policy = _continued_policy(init, cfg["network"], obs.shape[1])
        learners = [policy] + [policy.sibling(net) for net in policy.members]
    else:
        torch.manual_seed(seed)                   # the initial weights follow the seed too
        policy = _new_policy(obs, act, cfg["network"], cfg["training"], env.unwrapped.cfg,
                             cfg["expert_options"].get("exact"), ep_ids=ep)
        learners = [policy]                       # one per network the policy averages
        for k in range(1, int(cfg["network"]["members"])):
            torch.manual_seed(seed + k)
            learners.append(policy.sibling())
    curve: list[dict[str, Any]] = []

    def fit_all(o: np.ndarray, a: np.ndarray, e: np.ndarray, fit_seed: int, desc: str,
                **kw: Any) -> dict[str, float]:
        """Fit every network (network k with fit_seed + k); the first one's fit summary."""
        fits = [fit_bc(p, o, a, e, cfg["training"], fit_seed + k, progress=progress,
                       desc=desc if len(learners) == 1 else f"{desc} net{k}",
                       curve=curve if k == 0 else None, **kw)
                for k, p in enumerate(learners)]
        policy.members = [p.model for p in learners[1:]]
        policy.refresh()
        return fits[0] if len(fits) == 1 else {
            **fits[0], "val_loss": float(np.mean([f["val_loss"] for f in fits])),
            "members_val_loss": [f["val_loss"] for f in fits]}

    if init:
        fit = {"val_loss": math.nan, "init": str(init)}
    else:
        fit = fit_all(obs, act, ep, seed, f"{kind} it0" if kind == "dagger" else "bc",
                      extra={"iteration": 0} if kind == "dagger" else None)
    queries = len(act)
    result: dict[str, Any] = {"dataset_episodes": data["episodes"],
                              "dataset_transitions": int(len(act)),
                              "expert_dataset_success_rate": data["success_rate"],
                              "expert_dataset_failure_rate": data["failure_rate"],
                              "expert_compute_ms_mean": data["expert_compute_ms_mean"],
                              "dataset_transitions_per_second": data["transitions_per_second"],
                              "fit": fit}
    if kind == "dagger":
        d = cfg["dagger"]
        rng = np.random.default_rng(seed + 1)
        ev = _evaluate(policy, envs, cfg["eval"])
        rows = [{"iteration": 0, "beta": 1.0, "expert_queries": queries,
                 "dataset_transitions": len(act), "fallback_steps": 0, "expert_steps": 0,
                 "rollout_success": math.nan, "rollout_collision": math.nan,
                 "expert_ms_per_query": data["expert_compute_ms_mean"],
                 **_fit_row(fit), **_rates(ev)}]
        O, A, E = [obs], [act], [ep]
        next_ep = int(ep.max()) + 1
        keep = int(d["ensemble_last"])
        if keep < 1:
            raise ValueError(f"dagger.ensemble_last: must be >= 1, got {keep}")
        snapshots: list[dict[str, Any]] = []
        def states() -> list[dict[str, Any]]:
            return [copy.deepcopy(p.model.state_dict()) for p in learners]

        best = (validation_score(rows[0]), 0, states())
        saved: MinariDataset | None = None
        rollout_tiers = tier_cycle(tiers, d["tier_weights"])
        bar = tqdm(range(1, int(d["iterations"]) + 1), desc="dagger", unit="it",
                   disable=not progress)
        for it in bar:
            beta = beta_schedule(it, d["beta"], int(d["iterations"]))
            stats = []
            eps_bar = tqdm(range(int(d["episodes_per_iteration"])), desc=f"rollouts it{it}",
                           unit="ep", disable=not progress, leave=False)
            recorded: list[EpisodeBuffer] = []
            for k in eps_bar:
                s = int(d["seed"]) + (it - 1) * int(d["episodes_per_iteration"]) + k
                tier = rollout_tiers[k % len(rollout_tiers)]
                o, a, st = dagger_rollout(envs[tier], policy, get_expert(tier), s, beta, rng,
                                          d["fallback"], bool(d["drop_failed_labels"]),
                                          episodes=recorded if save_data else None)
                O.append(shrink(o))
                A.append(a)
                E.append(np.full(len(a), next_ep))
                next_ep += 1
                stats.append(st)
            queries += sum(st["queries"] for st in stats)
            if d["max_labels"] is not None:       # the oldest episodes beyond the cap go
                _cap(O, A, E, int(d["max_labels"]))
            all_o, all_a, all_e = _concat(O), np.concatenate(A), np.concatenate(E)
            fit = fit_all(all_o, all_a, all_e, seed + it, f"dagger it{it}",
                          epochs=int(d["epochs_per_iteration"]), extra={"iteration": it})
            ev = _evaluate(policy, envs, cfg["eval"])
            snapshots = (snapshots + [copy.deepcopy(policy.model.state_dict())])[-keep:]
            rows.append({"iteration": it, "beta": beta, "expert_queries": queries,
                         "dataset_transitions": len(all_a),
                         "fallback_steps": sum(st["fallback_steps"] for st in stats),
                         "failed_labels": sum(st["failed_labels"] for st in stats),
                         "expert_steps": sum(st["expert_steps"] for st in stats),
                         "rollout_success": float(np.mean([st["success"] for st in stats])),
                         "rollout_collision": float(np.mean([st["collision"] for st in stats])),
                         "expert_ms_per_query": sum(st["expert_ms"] for st in stats)
                         / max(1, sum(st["queries"] for st in stats)),
                         **_fit_row(fit), **_rates(ev)})
            if validation_score(rows[-1]) > best[0]:
                best = (validation_score(rows[-1]), it, states())
            bar.set_postfix(beta=f"{beta:.2f}", q=queries,
                            succ=f"{rows[-1]['success_rate_passable']:.2f}",
                            coll=f"{rows[-1]['collision_rate']:.2f}")
            _write_csv(out_dir / "dagger_curve.csv", rows)
            _write_csv(out_dir / "learning_curve.csv", curve)
            if save_data:                      # this iteration's relabelled episodes
                saved = _save_dagger_data(save_data, saved, recorded, env, it, beta, cfg)
            # a usable checkpoint after every iteration (long runs may be stopped early)
            last = _save(kind, policy, cfg, seed, out_dir,
                         {**result, "expert_queries": queries, "iterations": rows, "fit": fit,
                          "completed_iterations": it, "seconds": time.perf_counter() - t_start})
            if d["save_iterates"]:
                (out_dir / "iterates").mkdir(exist_ok=True)
                shutil.copyfile(last, out_dir / "iterates" / f"{kind}_{it:03d}.pt")
        _plot_dagger(rows, data["success_rate"], out_dir / "dagger_success_vs_queries.png")
        if d["keep"] == "best":
            for p, state in zip(learners, best[2]):
                p.model.load_state_dict(state)
            policy.refresh()
            result["kept_iteration"] = best[1]
        if len(snapshots) > 1:            # the policy averages the last `ensemble_last` iterates
            policy.members = [_mlp(sd, cfg["network"]["hidden"], cfg["network"]["activation"],
                                   policy.obs_norm.mean.size)
                              for sd in snapshots[:-1]]
            policy.refresh()
            result["ensemble_validation"] = _rates(_evaluate(policy, envs, cfg["eval"]))
        result.update({"expert_queries": queries, "iterations": rows, "fit": fit,
                       "completed_iterations": int(d["iterations"])})
    else:
        ev = _evaluate(policy, envs, cfg["eval"])
        result["validation_rollouts"] = _rates(ev)
    result["seconds"] = time.perf_counter() - t_start
    stats = {str(t): e.stats for t, e in made.items() if hasattr(e, "stats")}
    if stats:
        try:
            result["expert_stats"] = json.loads(json.dumps(
                stats[str(tiers[0])] if len(tiers) == 1 else stats, default=str))
        except (TypeError, ValueError, KeyError):
            pass
    _write_csv(out_dir / "learning_curve.csv", curve)
    return _save(kind, policy, cfg, seed, out_dir, result)


def _compactor(network: dict[str, Any]) -> Callable[[Any], Any]:
    """How the training data keeps observations: as they are, or for a sensor student its
    compact frames (:func:`morph_gym_baselines.depth.compact`)."""
    kind = network.get("type", "mlp")
    if kind in SENSOR_STUDENTS:
        return lambda obs: compact(obs, kind)
    return lambda obs: obs


def _concat(parts: list[Any]) -> Any:
    """Row-wise concatenation of observation arrays, or of Dict observations key by key."""
    if isinstance(parts[0], dict):
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    return np.concatenate(parts)


def _cap(O: list[Any], A: list[np.ndarray], E: list[np.ndarray], max_labels: int) -> None:
    """Drop whole episodes, oldest first, until at most ``max_labels`` labels remain (the newest
    part is kept whole; the lists hold aligned chunks: observations, labels, episode ids)."""
    total = sum(len(a) for a in A)
    while total > max_labels and len(A) > 1:
        ep = A[0], E[0]
        first = ep[1][0]
        n = int(np.count_nonzero(ep[1] == first))     # that chunk's first episode
        total -= n
        if n == len(ep[0]):
            O.pop(0), A.pop(0), E.pop(0)
        else:
            O[0] = ({k: v[n:] for k, v in O[0].items()} if isinstance(O[0], dict) else O[0][n:])
            A[0], E[0] = A[0][n:], E[0][n:]


def validation_score(rates: dict[str, Any]) -> float:
    """What ``dagger.keep: best`` maximises over the iterations' validation rollouts: passable
    success plus safe-stop rate minus collision rate (a rate of a kind the validation did not
    see counts as 0, and so does one a results file holds as null)."""
    def rate(key: str) -> float:
        v = rates[key]
        return 0.0 if v is None or math.isnan(float(v)) else float(v)

    return rate("success_rate_passable") + rate("success_rate_impassable") \
        - rate("collision_rate")


def _rates(summary: dict[str, Any]) -> dict[str, Any]:
    """The headline rates of an evaluation summary (with ``per_tier`` ones when it has them)."""
    out = {k: summary[k] for k in ("success_rate_passable", "success_rate_impassable",
                                   "collision_rate", "compute_ms_mean")}
    for tier, rates in summary.get("per_tier", {}).items():
        out.update({f"{tier}_{k}": v for k, v in rates.items() if k != "compute_ms_mean"})
    return out


def load(kind: Kind, path: str | Path, env: gym.Env | None = None) -> ImitationPolicy:
    """Load a checkpoint written by :func:`train` (the ``.pt`` file or its directory)."""
    path = Path(path)
    if path.is_dir():
        path = path / f"{kind}.pt"
    if not path.exists():
        raise FileNotFoundError(f"model: no checkpoint at {path}")
    if kind not in ("bc", "dagger"):
        raise ValueError(f"kind: expected 'bc' or 'dagger', got {kind!r}")
    try:
        verify_digest(path)
    except ValueError as e:
        raise ValueError(f"--model: {e}") from None
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:          # torch raises many kinds for a truncated or foreign file
        raise ValueError(f"--model: {path} is not a readable checkpoint "
                         f"({type(e).__name__}: {str(e)[:200]})") from None
    _check_tensors(ck, path)
    if isinstance(ck, dict) and ck.get("network_type") in SENSOR_STUDENTS:
        try:
            return from_checkpoint(ck)
        except (RuntimeError, KeyError, TypeError, ValueError) as e:
            raise ValueError(f"--model: {path}: not a readable depth-student checkpoint "
                             f"({str(e)[:200]})") from None
    missing = [k for k in ("hidden", "activation", "state_dict", "obs_mean", "obs_std",
                           "act_mean", "act_std") if not isinstance(ck, dict) or k not in ck]
    if missing:
        raise ValueError(f"--model: {path} is not a BC/DAgger checkpoint (missing {missing})")
    # BC and DAgger checkpoints hold the same network, so either loads as either kind.
    n_in = int(ck["obs_mean"].numel()) if isinstance(ck["obs_mean"], torch.Tensor) else -1
    try:
        nets = [_mlp(sd, ck["hidden"], ck["activation"], n_in)
                for sd in [ck["state_dict"]] + list(ck.get("members", []))]
    except (RuntimeError, KeyError, TypeError, ValueError, AttributeError) as e:
        raise ValueError(f"--model: {path}: weights do not fit a {n_in}->{ACTION_DIM} MLP of "
                         f"hidden sizes {ck['hidden']} ({str(e)[:200]})") from None
    policy = ImitationPolicy(nets[0], Normalizer(ck["obs_mean"].numpy(), ck["obs_std"].numpy(),
                                                 clip=OBS_CLIP),
                             Normalizer(ck["act_mean"].numpy(), ck["act_std"].numpy()),
                             ck.get("drop_fields", []), members=nets[1:],
                             wall_frame=bool(ck.get("wall_frame", False)),
                             plan=None if ck.get("plan") is None else PlanFeatures(**ck["plan"]),
                             weights=ck.get("weights", "float32"),
                             history=None if ck.get("history") is None
                             else ObsHistory(**ck["history"]))
    policy._compiled_forward()       # build it now, not inside the first timed predict()
    if policy.plan is not None:
        policy.plan.warm()           # likewise the features' kernels
    return policy


def ensemble(paths: list[str | Path], out: str | Path, kind: Kind = "dagger") -> Path:
    """Join checkpoints that share one normalisation (e.g. the snapshots of the last DAgger
    iterations of one run) into one averaging policy saved at ``out``; returns its path."""
    if len(paths) < 2:
        raise ValueError("paths: an ensemble needs at least two checkpoints")
    cks = [torch.load(Path(p), map_location="cpu", weights_only=True) for p in paths]
    first = cks[0]
    for p, ck in zip(paths, cks):
        for key in ("obs_mean", "obs_std", "act_mean", "act_std"):
            if not torch.equal(ck[key], first[key]):
                raise ValueError(f"{p}: its {key} differs from {paths[0]}'s (not one run)")
        if (ck["hidden"] != first["hidden"] or ck["activation"] != first["activation"]
                or ck.get("history") != first.get("history")):
            raise ValueError(f"{p}: another network shape or memory than {paths[0]}")
    members = [sd for ck in cks for sd in [ck["state_dict"]] + list(ck.get("members", []))]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_checkpoint({**first, "kind": kind, "state_dict": members[0], "members": members[1:],
                      "ensemble_of": [str(p) for p in paths]}, out)
    return out


def with_weights(path: str | Path, out: str | Path, weights: str) -> Path:
    """The checkpoint at ``path`` saved at ``out`` to act with ``weights`` (``"int8"``: the
    hidden layers' int8 forms; the float weights are kept, so ``"float32"`` undoes it)."""
    if weights not in WEIGHT_FORMATS:
        raise ValueError(f"weights: expected one of {WEIGHT_FORMATS}, got {weights!r}")
    ck = torch.load(Path(path), map_location="cpu", weights_only=True)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_checkpoint({**ck, "weights": weights}, out)
    return out


def reselect(run_dir: str | Path, candidates: int = 4, episodes: int = 40, seed: int = 9000,
             progress: bool = True) -> dict[str, Any]:
    """Choose a DAgger run's kept iterate on more validation episodes than its per-iteration
    validation flew: the ``candidates`` saved iterates with the best per-iteration
    :func:`validation_score`, each flown ``episodes`` episodes of every tier of the run (seeds
    ``seed``.., each tier's own config in the run's observation mode), scored by the sum over
    tiers of :func:`validation_score`. The best becomes the run's ``dagger.pt`` (with its
    digest); ``dagger.json`` records the choice. Returns ``{iteration: score}``."""
    from morph_gym.evaluate import evaluate, make_env

    run = Path(run_dir)
    meta_path = run / "dagger.json"
    meta = read_json(meta_path)
    cfg, result = meta["config"], meta["result"]
    rows = [r for r in result.get("iterations", []) if r["iteration"] >= 1]
    rows = [r for r in rows if (run / "iterates" / f"dagger_{r['iteration']:03d}.pt").is_file()]
    if not rows:
        raise ValueError(f"{run}: no saved iterates (dagger.save_iterates) to choose from")
    top = sorted(rows, key=lambda r: -validation_score(r))[:int(candidates)]
    mode = ((cfg.get("env") or {}).get("overrides") or {}).get("observation", {}).get("mode")
    over = {"observation": {"mode": mode}} if mode and mode != "privileged" else None
    tiers = cfg.get("tiers") or ["standard"]
    envs = {t: make_env(morph_gym.TIERS[t], overrides=over) for t in tiers}
    scores: dict[int, float] = {}
    for r in tqdm(top, desc=f"reselect {run.name}", unit="iterate", disable=not progress):
        it = int(r["iteration"])
        total = 0.0
        for tier, env in envs.items():
            policy = load("dagger", run / "iterates" / f"dagger_{it:03d}.pt", env)
            summary, _ = evaluate(policy, int(episodes), int(seed), env=env, progress=False)
            total += validation_score(summary)
        scores[it] = round(total, 4)
    best = max(scores, key=lambda k: (scores[k], -k))
    shutil.copyfile(run / "iterates" / f"dagger_{best:03d}.pt", run / "dagger.pt")
    write_digest(run / "dagger.pt")
    result.update(kept_iteration=best, candidates_validation=scores,
                  kept_by=f"the best of iterates {', '.join(map(str, sorted(scores)))} (the best "
                          f"{len(scores)} of the per-iteration validation) on {episodes} "
                          f"validation episodes of each tier (seeds {seed}..{seed + episodes - 1}, "
                          f"each tier's own config, observation mode {mode or 'privileged'}): "
                          "sum over tiers of passable success + safe stops - collisions")
    write_json(meta_path, meta, indent=2, default=float)
    return scores


def main(argv: list[str] | None = None) -> int:
    """``python -m morph_gym_baselines.imitation bc|dagger --config FILE --output DIR --seed S``."""
    import argparse


    if argv is None:
        import sys

        argv = sys.argv[1:]
    if argv and argv[0] == "ensemble":
        ep = argparse.ArgumentParser(prog="python -m morph_gym_baselines.imitation ensemble",
                                     description="Average checkpoints of one run into one policy.")
        ep.add_argument("checkpoints", nargs="+", type=Path)
        ep.add_argument("--output", type=Path, required=True, help="the .pt file to write")
        ep.add_argument("--kind", choices=["bc", "dagger"], default="dagger")
        a = ep.parse_args(argv[1:])
        print(f"saved {ensemble(a.checkpoints, a.output, a.kind)}")
        return 0
    if argv and argv[0] == "reselect":
        rp = argparse.ArgumentParser(prog="python -m morph_gym_baselines.imitation reselect",
                                     description="Choose a DAgger run's kept iterate on more "
                                                 "validation episodes (see reselect()).")
        rp.add_argument("run", type=Path, help="the run directory (with iterates/)")
        rp.add_argument("--candidates", type=int, default=4)
        rp.add_argument("--episodes", type=int, default=40)
        rp.add_argument("--seed", type=int, default=9000)
        a = rp.parse_args(argv[1:])
        if a.seed + a.episodes > TRAINING_SEED_LIMIT:
            rp.error(f"--seed/--episodes reach the benchmark's held-out seeds "
                     f"(>= {TRAINING_SEED_LIMIT})")
        print(json.dumps(reselect(a.run, a.candidates, a.episodes, a.seed)))
        return 0
    if argv and argv[0] == "weights":
        wp = argparse.ArgumentParser(prog="python -m morph_gym_baselines.imitation weights",
                                     description="Save a checkpoint that acts with int8 (or "
                                                 "float32) hidden-layer weights.")
        wp.add_argument("checkpoint", type=Path)
        wp.add_argument("format", choices=WEIGHT_FORMATS)
        wp.add_argument("--output", type=Path, required=True, help="the .pt file to write")
        a = wp.parse_args(argv[1:])
        print(f"saved {with_weights(a.checkpoint, a.output, a.format)}")
        return 0
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.imitation",
                                 description="Train a BC or DAgger policy on the NMPC expert "
                                             "(or `ensemble CKPT... --output FILE`, `weights "
                                             "CKPT int8 --output FILE`, `reselect RUN`).")
    ap.add_argument("kind", choices=["bc", "dagger"])
    ap.add_argument("--config", type=Path, help="YAML (default configs/train/<kind>.yaml)")
    ap.add_argument("--output", type=Path, help="checkpoint directory (default checkpoints/<kind>)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--expert", choices=["nmpc", "scripted"], help="override the config's expert")
    args = ap.parse_args(argv)
    from morph_gym_baselines import load_training_config

    config = load_training_config(args.config or Path(f"configs/train/{args.kind}.yaml"))
    if args.expert:
        config["expert"] = args.expert
    path = train(args.kind, config, args.output or Path(f"checkpoints/{args.kind}"), args.seed)
    print(f"saved {path}")
    print(json.dumps(json.loads(path.with_suffix(".json").read_text())["result"], indent=1,
                     default=float)[:4000])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
