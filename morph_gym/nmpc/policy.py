"""``NMPCPolicy``: the geometry-aware NMPC as an SB3-style expert acting from the observation.

>>> policy = NMPCPolicy(env)                                       # default expert (exact.yaml)
>>> policy = NMPCPolicy(env, formulation="paper")                  # the packaged paper.yaml
>>> policy = NMPCPolicy(env, formulation="paper", solver="ipopt")  # ... with overrides on top
>>> policy = NMPCPolicy.from_config("configs/nmpc/paper.yaml", env)
>>> action, _ = policy.predict(obs, deterministic=True)

The observation is relative to the vehicle, so every solve is posed in a frame centred on the
vehicle (``x_0`` has ``p = 0``). The previous plan, shifted by one step and moved into the new
frame, warm-starts the next solve (with the multipliers); a failed or timed-out solve falls back to
the shifted previous plan (counted in :attr:`stats`).
"""

from __future__ import annotations

import gc
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from morph_gym.core import action_to_command, command_to_action
from morph_gym.entrances import CYLINDER, RECTANGLE, opening_passable, opening_room
from morph_gym.env import privileged_view, real_array
from morph_gym.layout import O_THICK, OBS, OBS_DIM, OBS_WALL, Layout
from morph_gym.nmpc.config import NMPCConfig, load_nmpc_config
from morph_gym.nmpc.estimator import ObservationFilter
from morph_gym.nmpc.model import (NMPC_INPUT, NMPC_PARAMS, NMPC_STATE, NO_ENTRANCE, NPS, NU, NX,
                                  PS_A, PS_ARM, PS_B, PS_CENTRE, PS_CYL, PS_HT, PS_QC, R_ARMS,
                                  R_PITCH, R_ROLL, U_ARMS, U_PITCH, U_ROLL, U_THRUST, X_CMD, X_POS,
                                  build_ocp)
from morph_gym.nmpc.solvers import Backend, SolveResult, make_backend
from morph_gym.nmpc.walls import WallPlanner
from morph_gym.params import EnvConfig

__all__ = ["NMPCPolicy", "obs_to_problem", "opening_shape", "check_obs", "clear_backend_cache"]

_BACKENDS: dict[str, Backend] = {}

# the thrust efficiencies the adaptation may estimate (thrust_adaptation): a vehicle from half to
# twice the model's vertical acceleration per unit of thrust command
THRUST_EFFICIENCY = (0.5, 2.0)


def clear_backend_cache() -> None:
    """Forget the solvers built in this process (the on-disk cache stays)."""
    _BACKENDS.clear()


def _env_config(env: Any) -> EnvConfig:
    if isinstance(env, EnvConfig):
        return env
    base = getattr(env, "unwrapped", env)
    cfg = getattr(base, "cfg", None)
    if not isinstance(cfg, EnvConfig):
        raise ValueError("env: expected a MorphEntrance env (or an EnvConfig)")
    return cfg


def fold_angle(half_opening: float, env_cfg: EnvConfig, margin: float) -> float:
    """Servo angle whose lateral span is the opening minus ``2 margin`` (pi/4 if X fits)."""
    v = env_cfg.vehicle
    c = (2.0 * (half_opening - margin - v.prop_radius) - v.body_width) / (2.0 * v.arm_length)
    lo, hi = env_cfg.limits.arm_range
    return float(np.clip(np.arccos(np.clip(c, 0.0, 1.0)), max(lo, math.pi / 4), hi))


def opening_shape(o: np.ndarray, env_cfg: EnvConfig) -> tuple:
    """The next opening of a standard observation with the vehicle's cross-section, as
    :func:`morph_gym.entrances.opening_passable` and ``opening_room`` take them (an opening
    must be ahead: ``entrance_type`` not all zero)."""
    v = env_cfg.vehicle
    size = o[OBS["opening_size"]]
    kind = CYLINDER if o[OBS["entrance_type"]][0] > 0.5 else RECTANGLE
    return (kind, 0.5 * size[0], 0.5 * size[1], v.half_width, 0.5 * v.body_height, v.prop_radius)


def check_obs(obs: Any, layout: Layout = OBS) -> np.ndarray:
    """``obs`` as a float array of shape ``(layout.dim,)``; ``ValueError`` for another shape or a
    non-finite entry (naming its field), so that nothing non-finite ever reaches a solver."""
    o = real_array(obs, "obs")
    if o.shape != (layout.dim,):
        raise ValueError(f"obs: expected shape ({layout.dim},), got {o.shape}")
    bad = np.flatnonzero(~np.isfinite(o))
    if bad.size:
        where = [f"{f.name}[{i - f.start}] = {o[i]} (obs[{i}])"
                 for i in bad for f in layout if f.start <= i < f.stop]
        raise ValueError(f"obs: non-finite entries: {', '.join(where)}")
    return o


def obs_to_problem(obs: np.ndarray, env_cfg: EnvConfig, cfg: NMPCConfig
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Initial state ``x0`` (:data:`~morph_gym.nmpc.model.NMPC_STATE`) and stage parameters
    ``ps`` (:data:`~morph_gym.nmpc.model.NMPC_PARAMS`) from one observation (checked by
    :func:`check_obs`)."""
    o = check_obs(obs)
    prev = action_to_command(o[OBS["last_command"]], env_cfg)
    ent, kind1h = o[OBS["entrance_offset"]], o[OBS["entrance_type"]]    # one-hot (cyl, rect)
    size, thick = o[OBS["opening_size"]], o[O_THICK]                    # (y, z) extents
    x0 = np.zeros(NX)
    for name in ("velocity", "attitude", "arms"):
        x0[NMPC_STATE[name]] = o[OBS[name]]
    x0[NMPC_STATE["last_command"]] = prev[U_THRUST:U_ARMS]
    ps = np.zeros(NPS)
    ps[PS_ARM] = math.pi / 4
    ps[NMPC_PARAMS["goal"]] = o[OBS["goal_offset"]]
    if kind1h.sum() > 0.5:
        cylinder = kind1h[0] > 0.5
        ps[PS_CYL] = 1.0 if cylinder else 0.0
        ps[NMPC_PARAMS["centre"]] = ent
        ps[PS_A], ps[PS_B], ps[PS_HT] = 0.5 * size[0], 0.5 * size[1], 0.5 * thick
        dist = float(np.linalg.norm(ent))
        ps[PS_QC] = 1.0 if dist <= cfg.weights["centre_radius"] else 0.0
        sec = cfg.exact if cfg.formulation == "exact" else cfg.paper
        v = env_cfg.vehicle
        shape = opening_shape(o, env_cfg)
        passable = opening_passable(*shape)
        if passable and cfg.formulation == "exact":
            # spend part of the spare room on lateral margin (radius / half width; the arms
            # are what clips a rim): a wide hole is crossed with centimetres to spare, the
            # narrowest with the geometric minimum. This share is not taken in z: a rectangle's
            # height must leave the body room to pitch while it is in the wall.
            room = opening_room(*shape)
            extra = min(float(sec["margin_max"]), float(sec["margin_room"]) * room)
            # under declared observation noise the plan must not ride the rim: a margin that
            # grows with the noise, on every axis, capped by a share of the room on that axis
            noise = float(sec["noise_margin"]) * env_cfg.noise.observation_std
            share = float(sec["noise_room"])
            ps[PS_A] -= extra + min(noise, share * room)
            if not cylinder:
                ps[PS_B] -= min(noise, share * (ps[PS_B] - max(shape[4], shape[5])))
        # the fold is kept until the centre is past the back face (paper); the exact expert keeps
        # it until the rear arm tips are `unfold_gap` behind it, so that it does not unfold along
        # the rim with millimetres to spare (what a learner imitating it cannot reproduce)
        behind = 0.5 * thick
        if cfg.formulation == "exact":
            behind += v.front_extent + float(sec["unfold_gap"])
        ahead = ent[0]                   # along x, the flight direction
        fold = float(sec["fold_distance"])
        if passable and fold > 0 and (dist <= fold or ahead <= 0) and ahead > -behind:
            ps[PS_ARM] = fold_angle(ps[PS_A], env_cfg, float(sec["fold_margin"]))
        if passable and cfg.formulation == "exact" and sec["axis_approach"] and ahead > 0 \
                and ps[PS_QC] > 0:
            # near a passable opening still ahead, the goal's lateral and vertical pull would
            # balance the centre term off the opening's axis: a hover in front of the wall is
            # then a local minimum (the vehicle parks). The reference's y and z are the opening's
            # until its centre is reached; the goal's x stays and draws the vehicle through.
            ps[NMPC_PARAMS["goal"]][1:] = ent[1:]
        if cfg.formulation == "exact":
            if not passable and cfg.exact["hold_impassable"]:
                # the vehicle cannot fit: aim at a hold point in front of the wall (in X)
                stand = 0.5 * thick + float(cfg.exact["slab_margin"]) + v.front_extent \
                    + float(cfg.exact["hold_gap"])
                ps[NMPC_PARAMS["goal"]] = ent - np.array([stand, 0.0, 0.0])
    else:
        ps[PS_CYL:PS_QC] = NO_ENTRANCE[:PS_QC - PS_CYL]
        ps[PS_QC] = 0.0
    return x0, ps


class NMPCPolicy:
    """The NMPC expert.

    ``NMPCPolicy(env)`` is the default expert (``configs/nmpc/exact.yaml``);
    ``NMPCPolicy(env, formulation="paper")`` is the packaged ``configs/nmpc/paper.yaml`` (the same
    config as ``NMPCPolicy.from_config("paper", env)``), and further keyword overrides merge on
    top of the chosen formulation's file.

    Args:
        env: a ``MorphEntrance`` env (wrapped or not) or its :class:`EnvConfig`: the model's
            constants and actuator limits come from it.
        config: an :class:`NMPCConfig`, a YAML path or a packaged name (``"exact"``, ``"paper"``);
            with it, ``formulation`` is an override like any other key.
        verbose: print build/compile messages.
        **overrides: config keys, e.g. ``formulation="paper", solver="ipopt", horizon=30``.
    """

    def __init__(self, env: Any, config: NMPCConfig | str | Path | None = None,
                 verbose: bool = True, **overrides: Any):
        self.env_cfg = _env_config(env)
        if isinstance(config, NMPCConfig):
            self.cfg = config.replace(**overrides) if overrides else config
        else:
            self.cfg = load_nmpc_config(config, **overrides)
        if abs(self.cfg.ts - self.env_cfg.sim.dt) > 1e-12:
            raise ValueError(f"ts: {self.cfg.ts} differs from the env's control period "
                             f"{self.env_cfg.sim.dt}; the warm-start shift assumes they match")
        key = repr((self.env_cfg.to_dict(), self.cfg.to_dict()))
        t0 = time.perf_counter()
        new = key not in _BACKENDS
        if new:
            ocp = build_ocp(self.env_cfg, self.cfg)
            _BACKENDS[key] = make_backend(ocp, self.cfg, verbose=verbose)
        self.backend = _BACKENDS[key]
        self.ocp = self.backend.ocp
        self.N = self.cfg.horizon
        sec = self.cfg.exact if self.cfg.formulation == "exact" else self.cfg.paper
        # envs that observe the wall (turned walls, polygon openings): morph_gym.nmpc.walls
        self.walls = WallPlanner(self.env_cfg, self.cfg) if self.ocp.walls else None
        self.obs_layout = OBS_WALL if self.walls is not None else OBS
        self.multistart = bool(sec["multistart"]) and self.walls is None
        # under declared observation noise the exact expert acts on a filtered observation
        self.obs_std = self.env_cfg.noise.observation_std
        # an observed last command further than this from the one sent: not the one sent (a
        # new episode, or another policy acted); six declared noise stds wider than without noise
        self.command_tol = 0.02 + 6.0 * self.obs_std
        self.filter = (ObservationFilter(sec["filter"])
                       if self.obs_std > 0.0 and self.cfg.formulation == "exact" else None)
        self.fold_horizon = self.cfg.formulation == "paper" and bool(sec["fold_horizon"])
        self.reset()
        if new:
            self._warm_up()
        self.startup_seconds = time.perf_counter() - t0

    @classmethod
    def from_config(cls, path: str | Path, env: Any, verbose: bool = True,
                    **overrides: Any) -> "NMPCPolicy":
        """Build from a YAML file or packaged name (merged over the default) plus keyword
        overrides."""
        return cls(env, config=load_nmpc_config(path, **overrides), verbose=verbose)

    def _warm_up(self) -> None:
        """One throw-away step on a made-up observation (an opening 1 m ahead), then a full
        garbage collection and ``gc.freeze()``, so that no control step pays a first-call cost.

        The first step of a process otherwise loads numba's cached command conversions and maps
        the solver's memory (7-9 ms on top of the solve). The cyclic garbage collector's full
        collections scan every object of the process (95 ms on average in a ``morph-gym
        evaluate`` process, one every ~25 episodes); frozen objects are left out of them (they
        are still freed when their last reference goes, only reference cycles among them stay),
        and :meth:`predict` pauses the collector, so that no collection runs inside a control
        step. A solve leaves nothing behind that changes the next one (the next result is
        bit-identical).
        """
        o = np.zeros(self.obs_layout.dim)
        if self.walls is not None:
            o[OBS_WALL["wall_normal"]] = (1.0, 0.0, 0.0)
            o[OBS_WALL["wall_axis"]] = (0.0, 1.0, 0.0)
        o[OBS["goal_offset"]] = (3.0, 0.0, 0.0)
        o[OBS["arms"]] = math.pi / 4
        o[OBS["entrance_offset"]] = (1.0, 0.0, 0.0)
        o[OBS["entrance_type"]] = (1.0, 0.0)                 # a cylinder
        o[OBS["opening_size"]] = (0.6, 0.6)
        o[O_THICK] = 0.1
        hover = self.ocp.u_ref.copy()
        hover[NMPC_INPUT["arms"]] = math.pi / 4
        o[OBS["last_command"]] = command_to_action(hover, self.env_cfg)
        self.predict(o)
        self.reset()
        self.reset_stats()
        gc.collect()
        gc.freeze()

    # ------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Start a new episode: forget the plan and the warm start (stats are kept)."""
        self._plan: SolveResult | None = None
        self._age = 0                 # steps since the plan was computed
        # a failed solve's iterate that is still a trajectory of the model (PANOC's: single
        # shooting) warm-starts the next solve, so that a solve cut short by the time limit is
        # continued at the next step instead of restarted; the applied input still falls back
        self._seed: SolveResult | None = None
        self._seed_age = 0
        self._last_action: np.ndarray | None = None
        self._in_flight: list[np.ndarray] | None = None   # commands applied, not yet acted on
        # the thrust efficiency (thrust_adaptation): the vehicle's vertical acceleration per unit
        # of thrust command as the model has it, and the prediction it is checked against
        self._eff = 1.0
        self._check: tuple[float, float] | None = None
        if getattr(self, "filter", None) is not None:
            self.filter.reset()
        if not hasattr(self, "_times"):
            self.reset_stats()

    def reset_stats(self) -> None:
        """Clear the timing/iteration/fallback statistics."""
        self._times: list[float] = []
        self._iters: list[int] = []
        self.fallbacks = 0
        self.failures: dict[str, int] = {}

    @property
    def stats(self) -> dict[str, Any]:
        """Solve time mean/p95/max (ms), iterations, fallbacks, solve count, failure statuses."""
        t = np.asarray(self._times) * 1e3
        it = np.asarray(self._iters, dtype=float)
        return {"solves": int(t.size),
                "solve_ms_mean": float(t.mean()) if t.size else math.nan,
                "solve_ms_p95": float(np.percentile(t, 95)) if t.size else math.nan,
                "solve_ms_max": float(t.max()) if t.size else math.nan,
                "iterations_mean": float(it.mean()) if it.size else math.nan,
                "iterations_max": int(it.max()) if it.size else 0,
                "fallbacks": int(self.fallbacks), "failures": dict(self.failures),
                "backend": self.backend.name, "formulation": self.cfg.formulation,
                "build_seconds": float(self.backend.build_seconds),
                "compiled": self.backend.compiled}

    # ------------------------------------------------------------------------------------------
    def _is_new_episode(self, obs: np.ndarray) -> bool:
        if self._plan is None or self._last_action is None:
            return False
        # the thresholds widen by six declared noise stds (a false alarm drops the warm start)
        if self.cfg.new_episode_on_command and \
                np.max(np.abs(obs[OBS["last_command"]] - self._last_action)) > self.command_tol:
            return True
        v_pred = self._plan.X[min(self._age, self.N), NMPC_STATE["velocity"]]
        return bool(np.max(np.abs(obs[OBS["velocity"]] - v_pred)) > 0.5 + 6.0 * self.obs_std)

    def _guess(self, x0: np.ndarray):
        """Shifted previous plan in the current frame, or a hover guess."""
        N = self.N
        seeded = self._seed is not None
        P, a = (self._seed, self._seed_age) if seeded else (self._plan, self._age)
        if P is None or not self.cfg.warm_start:
            U = np.tile(self.ocp.u_ref, (N, 1))
            U[:, NMPC_INPUT["arms"]] = x0[NMPC_STATE["arms"]]
            X = np.tile(x0, (N + 1, 1))
            return X, U, None
        idx = np.minimum(np.arange(N) + a, N - 1)
        U = P.U[idx].copy()
        X = P.X[np.minimum(np.arange(N + 1) + a, N)].copy()
        pos = NMPC_STATE["position"]
        X[:, pos] -= P.X[a, pos]         # move into the frame of the current position
        X[0] = x0
        duals = None
        if a == 1 and self.cfg.warm_start_duals and not seeded:
            if self.backend.name == "panoc" and isinstance(P.duals, np.ndarray):
                duals = P.duals
            elif self.backend.name == "ipopt" and isinstance(P.duals, tuple):
                duals = P.duals          # the backend shifts them by one stage
            elif self.backend.name == "rti" and P.duals is not None:
                duals = P.duals          # marks a warm start: one SQP iteration suffices
        return X, U, duals

    def _through_guess(self, x0: np.ndarray, ps: np.ndarray):
        """A guess that lines up on the entrance axis, folds to H, crosses slowly, then flies on.

        Remedy for the parking local minimum (docs/model.md, section 9.6): a solver warm-started
        from a plan that stops in front of the wall keeps stopping; this second start, in the order
        the geometry needs (centre, fold, cross), lets it find the way through when there is one.
        The cheaper successful solution of the two starts wins.
        """
        N, ts = self.N, self.cfg.ts
        c = ps[NMPC_PARAMS["centre"]]
        goal = ps[NMPC_PARAMS["goal"]]
        ex = self.cfg.exact
        speed = float(ex["guess_speed"])
        band = self.env_cfg.vehicle.front_extent + ps[PS_HT] + float(ex["slab_margin"])
        ap = c - np.array([band + 0.15, 0.0, 0.0])
        bp = c + np.array([band + 0.05, 0.0, 0.0])
        lo, hi = self.env_cfg.limits.arm_range
        move = self.ocp.rate_bound[R_ARMS]
        n_fold = int(np.ceil((hi - np.pi / 4) / move)) + 1
        arms = NMPC_STATE["arms"]
        aligned = np.linalg.norm(c[1:]) < 0.01 and np.min(x0[arms]) > hi - 0.05
        # (position, speed to reach it, dwell steps after it, arms while heading to it)
        legs = [] if aligned and ap[0] < 0 else [(ap, speed, n_fold, np.pi / 4)]
        legs += [(bp, 0.5 * speed, 0, hi), (goal, speed, 0, np.pi / 4)]
        pos, traj, arm_ref = np.zeros(3), [], []
        for target, v, dwell, arm in legs:
            d = np.linalg.norm(target - pos)
            n = max(int(np.ceil(d / (v * ts))), 1)
            for i in range(1, n + 1):
                traj.append(pos + (target - pos) * i / n)
                arm_ref.append(arm)
            for _ in range(dwell):
                traj.append(target.copy())
                arm_ref.append(hi)
            pos = target
        while len(traj) < N:
            traj.append(pos.copy())
            arm_ref.append(np.pi / 4)
        p_, v_, att = (NMPC_STATE[n] for n in ("position", "velocity", "attitude"))
        X = np.tile(x0, (N + 1, 1))
        X[1:, p_] = np.asarray(traj[:N])
        X[1:, v_] = np.diff(X[:, p_], axis=0) / ts
        X[1:, att] = 0.0
        U = np.tile(self.ocp.u_ref, (N, 1))
        ths = x0[arms].copy()
        for k in range(N):
            ths = np.clip(arm_ref[k], ths - move, ths + move)
            U[k, NMPC_INPUT["arms"]] = ths
            X[k + 1, arms] = ths
        X[1:, NMPC_STATE["last_command"]] = U[:, U_THRUST:U_ARMS]
        return X, U, None

    def _parked(self, ps: np.ndarray) -> bool:
        """Whether a passable entrance lies ahead and the current plan stops in front of it."""
        if ps[PS_A] > 100.0 or not self._passable(ps):
            return False
        front = ps[PS_CENTRE] - ps[PS_HT]
        if self._plan is None:
            return True
        X = self._plan.X
        return bool(X[-1, X_POS] - X[self._age, X_POS] < front)

    def _horizon_reaches_ball(self, X: np.ndarray, ps: np.ndarray) -> bool:
        """Whether the warm start ``X`` (the previous plan, shifted, in the current frame) comes
        within ``paper.d_safe`` (plus ``paper.fold_reach``) of a passable entrance's centre: the
        paper formulation's fold trigger (``paper.fold_horizon``, docs/model.md, section 9.6)."""
        if ps[PS_A] > 100.0 or not self._passable(ps):
            return False
        d = np.linalg.norm(X[1:, NMPC_STATE["position"]] - ps[NMPC_PARAMS["centre"]], axis=1)
        return bool(d.min() <= float(self.cfg.paper["d_safe"]) + float(self.cfg.paper["fold_reach"]))

    def _passable(self, ps: np.ndarray) -> bool:
        v = self.env_cfg.vehicle
        kind = CYLINDER if ps[PS_CYL] > 0.5 else RECTANGLE
        return opening_passable(kind, ps[PS_A], ps[PS_B], v.half_width, 0.5 * v.body_height,
                                v.prop_radius)

    def problem(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x0, ps)`` of one checked observation: :func:`obs_to_problem`, or for an env that
        observes the wall its state with :class:`~morph_gym.nmpc.walls.WallPlanner`'s
        parameters."""
        if self.walls is None:
            return obs_to_problem(obs, self.env_cfg, self.cfg)
        x0, _ = obs_to_problem(obs[:OBS_DIM], self.env_cfg, self.cfg)
        return x0, self.walls.params(obs)[0]

    def plan(self, obs: np.ndarray) -> SolveResult:
        """Solve once from ``obs`` (no fallback); the raw :class:`SolveResult`."""
        x0, ps = self.problem(check_obs(obs, self.obs_layout))
        return self.backend.solve(x0, ps, self._guess(x0))

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The action (float32, (7,), in [-1, 1]) for one observation; SB3 signature.

        A batch of one observation (shape ``(1, 27)``, or ``(1, 67)`` on an env that observes
        the wall, as from a one-env VecEnv) gives ``(1, 7)``; a sensor-mode observation (a Dict)
        is read through its ``"privileged"`` key;
        the controller keeps one warm start, so it serves one env at a time. An observation of
        another shape or with a non-finite entry raises ``ValueError`` (:func:`check_obs`) before
        the controller's state or the solver is touched. Python's cyclic garbage collector is
        paused while it runs (see :meth:`_warm_up`).
        """
        obs = real_array(privileged_view(obs), "obs")
        if obs.ndim == 2 and obs.shape[0] == 1:
            start = None if episode_start is None else np.asarray(episode_start).reshape(-1)[:1]
            a, _ = self.predict(obs[0], state, start, deterministic)
            return a[None, :], None
        obs = check_obs(obs, self.obs_layout)
        # the cyclic garbage collector waits until the action is out: a collection that falls
        # due now runs at the caller's next allocation, not inside the control step
        collecting = gc.isenabled()
        gc.disable()
        try:
            return self._act(obs, episode_start)
        finally:
            if collecting:
                gc.enable()

    def _ahead(self, x0: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """The state ``latency_steps`` control steps after ``x0`` under the commands in flight,
        the model's prediction of where the vehicle is when the action chosen now reaches it.

        The commands in flight are the last ``latency_steps`` commands the vehicle was given: at
        an episode's start the one it holds; then each step the observed last command, or, when
        that is the expert's own last action (within the observation's precision), that action
        exactly. So the prediction also holds when the expert labels another policy's states
        (DAgger)."""
        if self._in_flight is None:
            held = np.empty(NU)
            held[:3] = x0[X_CMD:X_CMD + 3]
            held[U_THRUST] /= self._eff
            held[NMPC_INPUT["arms"]] = x0[NMPC_STATE["arms"]]
            self._in_flight = [held] * self.cfg.latency_steps
        else:
            seen = obs[OBS["last_command"]]
            own = self._last_action
            mine = own is not None and np.max(np.abs(seen - own)) <= self.command_tol
            last = action_to_command(own if mine else seen, self.env_cfg)
            self._in_flight = self._in_flight[1:] + [last]
        x = x0
        for u in self._in_flight:
            x = np.asarray(self.ocp.F(x, self._effective(u))).ravel()
        return x

    def _effective(self, u: np.ndarray) -> np.ndarray:
        """A command as sent to the vehicle, in the model's terms: its thrust times the estimated
        thrust efficiency."""
        if self._eff == 1.0:
            return u
        u = u.copy()
        u[U_THRUST] *= self._eff
        return u

    def _adapt(self, raw: np.ndarray) -> None:
        """Correct the thrust efficiency by the vertical velocity's prediction error: with the
        efficiency off by ``de``, the vehicle gains ``de T cos(phi) cos(theta) ts`` more vertical
        speed in a step than predicted (``T`` the thrust acting)."""
        if self._check is None:
            return
        v_pred, per_unit = self._check
        err = float(raw[OBS["velocity"]][2]) - v_pred
        self._eff = float(np.clip(self._eff + self.cfg.thrust_adaptation * err / per_unit,
                                  *THRUST_EFFICIENCY))

    def _act(self, obs: np.ndarray, episode_start: Any) -> tuple[np.ndarray, None]:
        """:meth:`predict` for one checked observation."""
        if episode_start is not None and bool(np.any(episode_start)):
            self.reset()
        elif self._is_new_episode(obs):
            self.reset()
        self._age += 1
        if self.cfg.thrust_adaptation:
            self._adapt(obs)
        if self.filter is not None:
            # the filter reads the standard entries; a wall observation keeps its wall part
            std = self.filter.update(obs[:OBS_DIM], command_tol=self.command_tol)
            obs = np.concatenate([std, obs[OBS_DIM:]]) if self.walls is not None else std
        self._seed_age += 1
        x0, ps = self.problem(obs)
        x0[X_CMD + U_THRUST] *= self._eff              # the observed command, in the model's terms
        x_seen = x0
        if self.cfg.latency_steps:
            x0 = self._ahead(x0, obs)
        try:
            guesses = [self._guess(x0)]
            if self.fold_horizon and self._horizon_reaches_ball(guesses[0][0], ps):
                ps[PS_ARM] = fold_angle(ps[PS_A], self.env_cfg, float(self.cfg.paper["fold_margin"]))
            if self.multistart and self._parked(ps):
                guesses.append(self._through_guess(x0, ps))
            res, ok, status, seconds, iters = None, False, "no solve", 0.0, 0
            for i, g in enumerate(guesses):
                r = self.backend.solve(x0, ps, g)
                seconds += r.seconds
                iters += r.iterations
                r_ok = r.success and bool(np.all(np.isfinite(r.U)) and np.all(np.isfinite(r.X)))
                # the through-start wins if it gets past the wall (a 2 s horizon cannot see that
                # crossing pays off, so its cost may be higher than parking), else the cheaper
                commit = i > 0 and r.X[-1, X_POS] > ps[PS_CENTRE] + ps[PS_HT]
                if r_ok and (not ok or commit or r.cost < res.cost):
                    res, ok = r, True
                elif res is None:
                    res, status = r, r.status
            status = res.status if res is not None else status
        except Exception as exc:  # a crashing solver must not end the episode
            res, ok, status = None, False, f"exception: {type(exc).__name__}"
        if res is not None:
            self._times.append(seconds)
            self._iters.append(iters)
        if ok:
            self._plan, self._age = res, 0
            self._seed = None
            u = res.U[0]
        else:
            if self.backend.iterate_is_trajectory and res is not None \
                    and np.all(np.isfinite(res.U)) and np.all(np.isfinite(res.X)):
                self._seed, self._seed_age = res, 0
            self.fallbacks += 1
            self.failures[status] = self.failures.get(status, 0) + 1
            if self._plan is not None and self._age < self.N:
                u = self._plan.U[self._age]                  # shifted previous plan
            else:
                u = self.ocp.u_ref.copy()
                u[NMPC_INPUT["arms"]] = x0[NMPC_STATE["arms"]]
                self._plan = None
            # respect the actuator rate limits the plan assumed
            u = u.copy()
            rb = self.ocp.rate_bound
            for ui, ri in ((U_ROLL, R_ROLL), (U_PITCH, R_PITCH)):
                u[ui] = np.clip(u[ui], x0[X_CMD + ui] - rb[ri], x0[X_CMD + ui] + rb[ri])
        if self._eff != 1.0:
            u = u.copy()
            u[U_THRUST] /= self._eff                     # the command that gives the model's thrust
        action = np.clip(command_to_action(np.clip(u, self.ocp.u_lb, self.ocp.u_ub),
                                           self.env_cfg), -1.0, 1.0).astype(np.float32)
        self._last_action = action.astype(float)
        # what the vehicle acts on during this step: this action, or with a latency the oldest
        # command in flight (the one _ahead applied first)
        applied = self._in_flight[0] if self._in_flight else \
            action_to_command(action, self.env_cfg)
        if self.filter is not None or self.cfg.thrust_adaptation:
            x1 = np.asarray(self.ocp.F(x_seen, self._effective(applied))).ravel()
        if self.cfg.thrust_adaptation:
            phi, theta = x_seen[NMPC_STATE["attitude"]]
            per_unit = max(applied[U_THRUST] * math.cos(phi) * math.cos(theta), 1.0) * self.cfg.ts
            self._check = (float(x1[NMPC_STATE["velocity"]][2]), per_unit)
        if self.filter is not None:
            self.filter.predict(self._last_action, x1[NMPC_STATE["position"]],
                                x1[NMPC_STATE["velocity"]], x1[NMPC_STATE["attitude"]],
                                x1[NMPC_STATE["arms"]])
        return action, None
