"""``MorphEntrance-v0``: fly a morphing quadrotor through (or stop safely before) wall openings.

**Action** ``Box(-1, 1, (7,), float32)``, scaled inside the env to
``[T, phi_d, theta_d, ths1..ths4]``: ``a[0]`` maps ``[-1, 0, 1]`` to ``[T_min, g, T_max]``,
``a[1:3]`` times the roll/pitch bounds (0.21 rad), ``a[3:]`` maps ``[-1, 0, 1]`` to
``[0, pi/4, pi/2]`` (0 is the X configuration, +1 the H one). The zero action is hover, level, X.
The env applies the actuator limits: roll/pitch commands change by at most 0.1 rad per step, servos
slew at ``limits.servo_rate``. Out-of-range values are clipped; a NaN or a wrong shape raises.

**Observation** ``Box((27,), float32)``, relative to the vehicle; layout in
:data:`morph_gym.layout.OBS` (goal offset, velocity, roll/pitch, servo angles, next entrance's
centre offset, type one-hot, opening width/height, wall thickness, last applied command).

**Reward** (weights in ``configs/env/default.yaml``, section ``reward``), per step:
``progress * (d_prev - d)`` towards the active target (the pass point on the next passable
entrance's axis just behind its wall, a hold point ``hold_distance`` in front of an impassable
next wall, the goal once every entrance is passed) ``+ pass_bonus`` per entrance passed
``+ goal_bonus`` on reaching the final goal ``- collision`` on collision, ground contact or leaving
the flight box ``+ hold`` per step while safely held before an impassable wall
``- morph * mean((ths - pi/4)^2) - effort * mean(a^2) - smooth * mean((a - a_prev)^2)``.
Constraint reporting is separate from the reward: ``info["clearance"]``,
``info["constraint_violation"]``.

**Episode end**: ``terminated`` on a collision with a wall (judged from the real geometry,
continuously in time; with ``sim.terminate_on_collision: false`` the episode flies on through wall
contacts), ground contact, leaving the flight box, or reaching the final goal within
``goal_tolerance`` after passing every entrance; ``truncated`` only by the time limit,
``sim.episode_seconds / sim.dt`` steps (200 by default; the env applies it itself, so a changed
``dt`` keeps the episode's duration).

**Success** (``info["is_success"]``): on a passable scenario, every entrance passed and the final
goal reached without any wall contact; before an impassable entrance, no contact and the vehicle
held (slower than ``stop_speed``) in front of the wall, within ``hold_range`` of its face (read it
at the episode's last step).

**Info**: the same keys, numpy-typed, at reset and at every step (:data:`morph_gym.layout.INFO`):
``is_success, collision, ground_contact, out_of_bounds, passable, entrances_passed, clearance,
width_front, width_rear, distance_to_goal, distance_to_entrance, substeps, held, goal_index``, the
reward's terms ``reward_progress, reward_pass, reward_goal, reward_collision, reward_hold,
reward_morph, reward_effort, reward_smooth`` (they sum to the reward), ``failed`` (wall contact,
ground contact or leaving the flight box), ``constraint_violation`` and ``cost`` (1.0 on a step
with wall contact). The scenario is ``env.unwrapped.scenario``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from morph_gym.core import EPISODE_SCALES, Simulator, config_hash
from morph_gym.dynamics.rigid_body import latency_range
from morph_gym.entrances import Scenario, resolve_scenario
from morph_gym.layout import (ACTION_DIM, OBS_STATE_HIGH, OBS_STATE_INDEX, OBS_STATE_LOW,
                              OBS_WALL_HIGH, OBS_WALL_LOW, STATE)
from morph_gym.params import EnvConfig, load_config
from morph_gym.sensors import SENSOR_KEYS, SensorRig, frame_shape, sensor_config

__all__ = ["MorphEntranceEnv", "resolve_config", "check_action", "real_array", "check_seed", "check_options",
           "positive_int",
           "start_episode", "episode_draws", "observation_space", "sensor_observation",
           "sensor_view", "privileged_view", "PRIVILEGED_KEY"]

# the key of the privileged vector in a sensor mode's Dict observation (observation.privileged)
PRIVILEGED_KEY = "privileged"


def resolve_config(config: EnvConfig | str | Path | Mapping[str, Any] | None,
                   overrides: Mapping[str, Any] | None = None) -> EnvConfig:
    """An :class:`EnvConfig` from an object, a YAML path or packaged name (``"paper"``), a
    (partial) mapping merged over the default, or the default; then ``overrides``. Every merge is
    the strict deep merge of :mod:`morph_gym.config`."""
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ValueError(f"overrides: expected a mapping, got {type(overrides).__name__}")
    if isinstance(config, EnvConfig):
        return config.replace(**overrides) if overrides else config
    if config is None or isinstance(config, (str, Path)):
        return load_config(config, overrides)
    if isinstance(config, Mapping):
        cfg = load_config(None, config)
        return cfg.replace(**overrides) if overrides else cfg
    raise ValueError(f"config: expected an EnvConfig, a path or a mapping, got "
                     f"{type(config).__name__}")


def real_array(x: Any, name: str, dtype: Any = np.float64) -> np.ndarray:
    """``x`` as an array of ``dtype``; ``ValueError`` naming ``name`` when it does not hold real
    numbers (bools, complex numbers, strings, even numeric ones, objects), which numpy would
    otherwise convert or reject far from the caller."""
    a = np.asarray(x)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected real numbers, got dtype {a.dtype}")
    return a.astype(dtype, copy=False)


def check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The action as float64 of ``shape``; ``ValueError`` on a wrong shape, a non-real dtype
    (bool, complex, strings, objects) or NaN/inf."""
    a = real_array(action, "action")
    if a.shape != shape:
        raise ValueError(f"action: expected shape {shape}, got {a.shape}")
    a = a.astype(np.float64, copy=False)
    if not np.isfinite(a).all():
        raise ValueError(f"action: contains NaN or inf: {a}")
    return a


def positive_int(name: str, value: Any) -> int:
    """``value`` as an int >= 1; ``ValueError`` naming ``name`` for anything else (bools,
    floats such as 2.7, strings)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or value < 1:
        raise ValueError(f"{name}: expected a positive integer, got {value!r}")
    return int(value)


def check_options(options: Any, known: tuple[str, ...]) -> Mapping[str, Any]:
    """``options`` of a reset (``None``: none) checked: a mapping whose keys are all ``known``
    (``ValueError`` naming a misspelt one)."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"options: expected a mapping, got {type(options).__name__}")
    unknown = sorted(str(k) for k in set(options) - set(known))
    if unknown:
        raise ValueError(f"options.{unknown[0]}: unknown reset option (expected some of "
                         f"{list(known)})")
    return options


def check_seed(seed: Any) -> int | None:
    """``seed`` as an int (or None); ``ValueError`` for anything else (floats, bools, strings)."""
    if seed is None:
        return None
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"seed: expected an integer or None, got {seed!r}")
    if seed < 0:
        raise ValueError(f"seed: must be >= 0, got {seed}")
    return int(seed)


def episode_draws(rng: np.random.Generator, n_uniforms: int, cfg: EnvConfig, fixed: bool
                  ) -> tuple[np.ndarray | None, np.ndarray, int | None]:
    """The random numbers of a new episode, drawn from ``rng`` in one fixed order shared by the
    single and the vector env: the scenario's uniforms (none for a fixed scenario), the
    attitude-lag scales (only with ``noise.tau_spread``), the servo-rate scale (only with
    ``noise.servo_rate_spread``), then, in the rigid-body model only, the body, arm and motor
    mass scales, the inertia scale, the motor-constant scale and the latency, each only with its
    spread (:data:`morph_gym.params.RIGID_BODY_SPREADS`). A spread of 0 draws nothing, so configs
    without it keep their episodes. Returns the uniforms, the :data:`EPISODE_SCALES` and the
    latency (None: the nominal)."""
    noise = cfg.noise
    u = None if fixed else rng.random(n_uniforms)
    scales = np.ones(len(EPISODE_SCALES))
    if noise.tau_spread > 0.0:
        scales[:2] = rng.uniform(1.0 - noise.tau_spread, 1.0 + noise.tau_spread, size=2)
    if noise.servo_rate_spread > 0.0:
        scales[2] = rng.uniform(1.0 - noise.servo_rate_spread, 1.0 + noise.servo_rate_spread)
    latency = None
    if cfg.dynamics.model == "rigid_body":
        if noise.mass_spread > 0.0:
            scales[3:6] = rng.uniform(1.0 - noise.mass_spread, 1.0 + noise.mass_spread, size=3)
        for k, spread in ((6, noise.inertia_spread), (7, noise.motor_constant_spread)):
            if spread > 0.0:
                scales[k] = rng.uniform(1.0 - spread, 1.0 + spread)
        if noise.latency_spread > 0:
            lo, hi = latency_range(cfg.dynamics.rigid_body, noise)
            latency = int(rng.integers(lo, hi + 1))
    return u, scales, latency


def start_episode(sim: Simulator, i: int, rng: np.random.Generator, cfg: EnvConfig,
                  fixed: Scenario | None) -> None:
    """Start a new episode of env ``i``: ``fixed`` or a random scenario (see episode_draws)."""
    u, scales, latency = episode_draws(rng, sim.draws, cfg, fixed is not None)
    if u is None:
        sim.set_scenario(i, fixed, scales, latency)
    else:
        sim.reset_random(np.array([i]), u[None, :], scales[None, :],
                         None if latency is None else np.array([latency]))


def observation_space(cfg: EnvConfig, obs_dim: int) -> spaces.Space:
    """One env's observation space: the privileged ``Box`` of ``obs_dim`` entries, or in a
    sensor mode the ``Dict`` of the sensor's frame (``(1, H, W)`` depth or ``(1, Z, Z)`` ToF, in
    ``[0, max_range]``), ``"state"`` (:data:`morph_gym.layout.OBS_STATE`) and, with
    ``observation.privileged``, ``"privileged"``."""
    low, high = OBS_WALL_LOW[:obs_dim], OBS_WALL_HIGH[:obs_dim]
    privileged = spaces.Box(low, high, dtype=np.float32)
    mode = cfg.observation.mode
    if mode not in SENSOR_KEYS:
        return privileged
    sensor = sensor_config(cfg)
    shape = frame_shape(cfg)
    parts: dict[str, spaces.Space] = {
        SENSOR_KEYS[mode]: spaces.Box(0.0, float(sensor.max_range), shape, np.float32),
        "state": spaces.Box(OBS_STATE_LOW, OBS_STATE_HIGH, dtype=np.float32)}
    if cfg.observation.privileged:
        parts[PRIVILEGED_KEY] = privileged
    return spaces.Dict(parts)


def sensor_observation(privileged: np.ndarray, frames: np.ndarray, key: str, with_privileged: bool
                       ) -> dict[str, np.ndarray]:
    """A sensor mode's observation (one env's rows or a batch's): the ``frames`` under ``key``,
    the state taken from the ``privileged`` vector(s), and those too when asked."""
    out = {key: frames, "state": privileged[..., OBS_STATE_INDEX]}
    if with_privileged:
        out[PRIVILEGED_KEY] = privileged
    return out


def privileged_view(obs: Any) -> Any:
    """What a privileged controller (the expert, a teacher) acts on: the observation itself, or
    in a sensor mode its ``"privileged"`` vector; ``ValueError`` when a sensor-mode observation
    lacks it (make the env with ``observation.privileged: true``)."""
    if not isinstance(obs, Mapping):
        return obs
    if PRIVILEGED_KEY not in obs:
        raise ValueError("observation: a privileged controller acts on the opening's geometry; "
                         "make the env with overrides {'observation': {'privileged': true}}")
    return obs[PRIVILEGED_KEY]


def sensor_view(rig: SensorRig | None, i: int) -> tuple[str, np.ndarray, float] | None:
    """What the renderer shows of env ``i``'s sensor (``None`` without one): a title, the
    observed frame and its range."""
    if rig is None:
        return None
    title = f"DEPTH {rig.w}X{rig.h}" if rig.key == "depth" else f"TOF {rig.w}X{rig.h} ZONES"
    return title, rig.out[i], rig.high


class MorphEntranceEnv(gym.Env):
    """Single morphing-quadrotor env; see the module docstring for the full contract.

    Args:
        scenario: fixed scenario (mapping, YAML/JSON path, paper name, or :class:`Scenario`);
            ``None`` draws a random one at every reset.
        config: :class:`EnvConfig`, a YAML path, a packaged config name (``"paper"``) or a
            partial mapping merged over the default.
        overrides: nested overrides merged over ``config`` (strictly: an unknown key raises),
            e.g. ``{"randomization": {"difficulty": 0.3}}``.
        render_mode: ``"rgb_array"`` or ``"human"``.
        max_entrances, max_goals: capacity of the scenario arrays.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(self, scenario: Any = None, config: Any = None,
                 overrides: Mapping[str, Any] | None = None, render_mode: str | None = None,
                 max_entrances: int = 4, max_goals: int = 4):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.cfg = resolve_config(config, overrides)
        self.fixed_scenario = None if scenario is None else resolve_scenario(scenario)
        self.sim = Simulator(self.cfg, 1, positive_int("max_entrances", max_entrances),
                             positive_int("max_goals", max_goals))
        if self.fixed_scenario is not None:
            self.sim.check_scenario(self.fixed_scenario)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.cfg.sim.dt))}
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
        self._low = OBS_WALL_LOW[:self.sim.obs_dim]
        self._high = OBS_WALL_HIGH[:self.sim.obs_dim]
        self.observation_space = observation_space(self.cfg, self.sim.obs_dim)
        self.sensor = SensorRig(self.cfg, 1) if self.cfg.observation.mode in SENSOR_KEYS else None
        self._one = np.ones(1, dtype=np.bool_)
        self.max_episode_steps = self.cfg.sim.max_episode_steps
        self._action = np.zeros((1, ACTION_DIM))
        self._obs_std = self.cfg.noise.observation_std
        # what a snapshot must come from: this config (the curriculum's difficulty aside)
        self._config_hash = config_hash(self.cfg, drop=(("randomization", "difficulty"),))
        self._steps = 0
        self._needs_reset = True
        self._renderer = None
        self._path: list[np.ndarray] = []

    def set_max_episode_steps(self, steps: int) -> None:
        """Change the time limit (in steps) from ``sim.episode_seconds / sim.dt`` to ``steps``."""
        self.max_episode_steps = positive_int("max_episode_steps", steps)

    @property
    def scenario(self) -> Scenario | None:
        """The scenario of the current episode."""
        return self.sim.scenario(0)

    @property
    def state(self) -> np.ndarray:
        """Full simulator state (a copy), laid out as :data:`morph_gym.layout.STATE`."""
        return self.sim.S[0].copy()

    @property
    def position(self) -> np.ndarray:
        """The vehicle's world-frame position (a copy)."""
        return self.sim.S[0, STATE["position"]].copy()

    def snapshot(self) -> dict[str, Any]:
        """The complete episode state (simulator arrays, step count, random generator, the
        config's hash), for :meth:`restore`: the restored env continues exactly as this one
        would."""
        snap = {"sim": self.sim.snapshot(0), "steps": self._steps,
                "needs_reset": self._needs_reset, "path": [p.copy() for p in self._path],
                "rng": self.np_random.bit_generator.state, "config": self._config_hash}
        if self.sensor is not None:
            snap["sensor"] = self.sensor.snapshot(0)
        return snap

    def restore(self, snap: Mapping[str, Any]) -> None:
        """Put the env in the state :meth:`snapshot` recorded (an env of the same config,
        ``randomization.difficulty`` aside). Everything is checked before anything is written:
        a refused snapshot (``ValueError`` naming the field) leaves the env as it was."""
        if not isinstance(snap, Mapping):
            raise ValueError(f"snapshot: expected a mapping, got {type(snap).__name__}")
        missing = ({"sim", "steps", "needs_reset", "path", "rng", "config"}
                   | ({"sensor"} if self.sensor is not None else set())) - set(snap)
        if missing:
            raise ValueError(f"snapshot: missing {sorted(missing)}")
        if not isinstance(snap["config"], (int, np.integer)) or isinstance(snap["config"], bool) \
                or int(snap["config"]) != self._config_hash:
            raise ValueError(f"snapshot['config']: {snap['config']!r} is not this env's config "
                             f"({self._config_hash}): the snapshot comes from another config")
        if not isinstance(snap["sim"], Mapping):
            raise ValueError(f"snapshot['sim']: expected a mapping, got "
                             f"{type(snap['sim']).__name__}")
        rows, scenarios = self.sim.check_states(
            {k: np.asarray(v)[None] for k, v in snap["sim"].items()},
            lambda k, j: f"snapshot['sim'][{k!r}]", "snapshot['sim']")
        steps = snap["steps"]
        if isinstance(steps, (bool, np.bool_)) or not isinstance(steps, (int, np.integer)) \
                or steps < 0:
            raise ValueError(f"snapshot['steps']: expected an integer >= 0, got {steps!r}")
        if not isinstance(snap["needs_reset"], (bool, np.bool_)):
            raise ValueError(f"snapshot['needs_reset']: expected true or false, got "
                             f"{snap['needs_reset']!r}")
        path = snap["path"]
        if isinstance(path, (str, bytes, Mapping)) or not hasattr(path, "__len__"):
            raise ValueError(f"snapshot['path']: expected a list of positions, got {path!r}")
        path = [np.asarray(p) for p in path]
        for k, p in enumerate(path):
            if p.shape != (3,) or p.dtype.kind not in "iuf" or not np.isfinite(p).all():
                raise ValueError(f"snapshot['path'][{k}]: expected 3 finite numbers, got "
                                 f"{p.tolist()}")
        rng = type(self.np_random.bit_generator)()
        try:
            rng.state = snap["rng"]
        except (TypeError, ValueError, KeyError) as e:
            raise ValueError(f"snapshot['rng']: not a state of this env's "
                             f"{type(rng).__name__} generator ({e})") from None
        sensor = None
        if self.sensor is not None:
            sensor = self.sensor.check_snapshot(snap["sensor"])
        # everything checked: write
        if sensor is not None:
            self.sensor.restore(0, sensor)
        self.sim._write(0, {k: v[0] for k, v in rows.items()})
        self.sim._scenarios[0] = scenarios[0]
        self._steps = int(steps)
        self._needs_reset = bool(snap["needs_reset"])
        self._path = [p.astype(np.float64) for p in path]
        self.np_random.bit_generator.state = rng.state

    def _observation(self) -> np.ndarray | dict[str, np.ndarray]:
        obs = self.sim.obs[0].copy()
        if self._obs_std > 0.0:
            obs += self.np_random.normal(0.0, self._obs_std, obs.shape).astype(np.float32)
            np.clip(obs, self._low, self._high, out=obs)
        if self.sensor is None:
            return obs
        return sensor_observation(obs, self.sensor.out[0].copy(), self.sensor.key,
                                  self.cfg.observation.privileged)

    def _capture(self, fresh: bool) -> None:
        if self.sensor is not None:
            self.sensor.capture(self.sim, np.array([self._steps]), self._one,
                                self._one if fresh else None)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new episode; ``options={"scenario": ...}`` flies that scenario this once. A reset
        that fails (bad options, a start in collision) raises ``ValueError`` and changes neither
        the simulator nor the random generator (the env still needs a reset)."""
        seed = check_seed(seed)
        fixed = self.fixed_scenario
        scenario = check_options(options, ("scenario",)).get("scenario")
        if scenario is not None:
            fixed = resolve_scenario(scenario)
        # the generator as it is: put back if the new episode cannot start
        rng, rng_seed = self._np_random, self._np_random_seed
        rng_state = None if rng is None else rng.bit_generator.state
        self._needs_reset = True     # stays so if the new episode cannot start
        try:
            super().reset(seed=seed)
            start_episode(self.sim, 0, self.np_random, self.cfg, fixed)
        except BaseException:
            self._np_random, self._np_random_seed = rng, rng_seed
            if rng is not None:
                rng.bit_generator.state = rng_state
            raise
        self._needs_reset = False
        self._steps = 0
        if self.sensor is not None:
            self.sensor.new_key(0, self.np_random)
        self._capture(fresh=True)
        self._path = [self.position]
        if self.render_mode == "human":
            self.render()
        return self._observation(), self.sim.info_dict(0)

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("step() called before reset() or after the episode ended; "
                               "call reset() first")
        self._action[0] = check_action(action, (ACTION_DIM,))
        self.sim.step(self._action)
        self._steps += 1
        self._capture(fresh=False)
        terminated = bool(self.sim.terminated[0])
        truncated = not terminated and self._steps >= self.max_episode_steps
        self._needs_reset = terminated or truncated
        if self.render_mode is not None:
            self._path.append(self.position)
            if self.render_mode == "human":
                self.render()
        return (self._observation(), float(self.sim.reward[0]), terminated, truncated,
                self.sim.info_dict(0))

    def set_difficulty(self, difficulty: float) -> None:
        """Curriculum: change ``randomization.difficulty`` (0..1) for the next episodes."""
        self.sim.set_difficulty(difficulty)
        self.cfg = self.sim.cfg

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        from morph_gym.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.cfg, human=self.render_mode == "human")
        frame = self._renderer.draw(self.scenario, self.sim.S[0], np.asarray(self._path),
                                    self.sim.info_dict(0), sensor_view(self.sensor, 0))
        return frame if self.render_mode == "rgb_array" else None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
