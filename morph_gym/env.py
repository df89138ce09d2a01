"""``MorphEntrance-v0``: fly a morphing quadrotor through (or stop safely before) wall openings.

**Action** ``Box(-1, 1, (7,), float32)``, scaled inside the env to
``[T, phi_d, theta_d, ths1..ths4]``: ``a[0]`` maps ``[-1, 0, 1]`` to ``[T_min, g, T_max]``,
``a[1:3]`` times the roll/pitch bounds (0.21 rad), ``a[3:]`` maps ``[-1, 0, 1]`` to
``[0, pi/4, pi/2]`` (0 is the X configuration, +1 the H one). The zero action is hover, level, X.
The env applies the actuator limits: roll/pitch commands change by at most 0.1 rad per step, servos
slew at ``limits.servo_rate``. Out-of-range values are clipped; a NaN or a wrong shape raises.

**Observation** ``Box((27,), float32)``, relative to the vehicle; layout in
:data:`morph_gym.core.OBS_FIELDS` (goal offset, velocity, roll/pitch, servo angles, next entrance's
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
continuously in time), ground contact, leaving the flight box, or reaching the final goal within
``goal_tolerance`` after passing every entrance; ``truncated`` only by the time limit
(``max_episode_steps``, 200 steps = 10 s by default).

**Success** (``info["is_success"]``): on a passable scenario, every entrance passed and the final
goal reached without collision; before an impassable entrance, no collision and the vehicle held
(slower than ``stop_speed``) in front of the wall, within ``hold_range`` of its face (read
it at the episode's last step).

**Info**: ``is_success, collision, ground_contact, out_of_bounds, passable, entrances_passed,
clearance, width_front, width_rear, distance_to_goal, distance_to_entrance, held, goal_index,
substeps, constraint_violation, scenario`` (the last only at reset).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from morph_gym.core import ACTION_DIM, OBS_HIGH, OBS_LOW, Simulator
from morph_gym.entrances import Scenario, resolve_scenario
from morph_gym.params import EnvConfig, load_config

__all__ = ["MorphEntranceEnv", "resolve_config", "check_action", "start_episode", "episode_draws"]


def resolve_config(config: EnvConfig | str | Path | Mapping[str, Any] | None,
                   overrides: Mapping[str, Any] | None = None) -> EnvConfig:
    """An :class:`EnvConfig` from an object, a YAML path, a (partial) mapping, or the default."""
    if isinstance(config, EnvConfig):
        return config.replace(**overrides) if overrides else config
    if config is None or isinstance(config, (str, Path)):
        return load_config(config, overrides)
    if isinstance(config, Mapping):
        merged = dict(config)
        if overrides:
            merged = {**merged, **overrides}
        return load_config(None, merged)
    raise ValueError(f"config: expected an EnvConfig, a path or a mapping, got {type(config)}")


def check_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    """The action as float64 of ``shape``; raises ``ValueError`` on a wrong shape or NaN/inf."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"action: expected shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"action: contains NaN or inf: {a}")
    return a


def episode_draws(rng: np.random.Generator, n_uniforms: int, tau_spread: float, fixed: bool
                  ) -> tuple[np.ndarray | None, np.ndarray]:
    """The random numbers of a new episode, drawn from ``rng`` in one fixed order shared by the
    single and the vector env: the scenario's uniforms (none for a fixed scenario), then the
    attitude-lag scales."""
    u = None if fixed else rng.random(n_uniforms)
    tau = np.ones(2) if tau_spread == 0.0 else rng.uniform(1.0 - tau_spread, 1.0 + tau_spread,
                                                           size=2)
    return u, tau


def start_episode(sim: Simulator, i: int, rng: np.random.Generator, cfg: EnvConfig,
                  fixed: Scenario | None) -> None:
    """Start a new episode of env ``i``: ``fixed`` or a random scenario (see episode_draws)."""
    u, tau = episode_draws(rng, sim.draws, cfg.noise.tau_spread, fixed is not None)
    if u is None:
        sim.set_scenario(i, fixed, tau)
    else:
        sim.reset_random(np.array([i]), u[None, :], tau[None, :])


class MorphEntranceEnv(gym.Env):
    """Single morphing-quadrotor env; see the module docstring for the full contract.

    Args:
        scenario: fixed scenario (mapping, YAML/JSON path, paper name, or :class:`Scenario`);
            ``None`` draws a random one at every reset.
        config: :class:`EnvConfig`, a YAML path or a partial mapping merged over the default.
        overrides: nested overrides merged over ``config``, e.g.
            ``{"randomization": {"difficulty": 0.3}}``.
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
        self.sim = Simulator(self.cfg, 1, max_entrances, max_goals)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.cfg.sim.dt))}
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
        self.observation_space = spaces.Box(OBS_LOW, OBS_HIGH, dtype=np.float32)
        self._action = np.zeros((1, ACTION_DIM))
        self._obs_std = self.cfg.noise.observation_std
        self._needs_reset = True
        self._renderer = None
        self._path: list[np.ndarray] = []

    @property
    def scenario(self) -> Scenario | None:
        """The scenario of the current episode."""
        return self.sim.scenario(0)

    @property
    def state(self) -> np.ndarray:
        """Full simulator state ``[p(3), v(3), phi, theta, ths(4)]`` (a copy)."""
        return self.sim.S[0].copy()

    def _observation(self) -> np.ndarray:
        obs = self.sim.obs[0].copy()
        if self._obs_std > 0.0:
            obs += self.np_random.normal(0.0, self._obs_std, obs.shape).astype(np.float32)
            np.clip(obs, OBS_LOW, OBS_HIGH, out=obs)
        return obs

    def _info(self) -> dict[str, Any]:
        info = self.sim.info_dict(0)
        info["constraint_violation"] = int(info["clearance"] < 0.0)
        return info

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        fixed = self.fixed_scenario
        if options and options.get("scenario") is not None:
            fixed = resolve_scenario(options["scenario"])
        start_episode(self.sim, 0, self.np_random, self.cfg, fixed)
        self._needs_reset = False
        self._path = [self.sim.S[0, :3].copy()]
        info = self._info()
        info["scenario"] = self.scenario.to_dict()
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("step() called before reset() or after the episode ended; "
                               "call reset() first")
        self._action[0] = check_action(action, (ACTION_DIM,))
        self.sim.step(self._action)
        terminated = bool(self.sim.terminated[0])
        self._needs_reset = terminated
        if self.render_mode is not None:
            self._path.append(self.sim.S[0, :3].copy())
            if self.render_mode == "human":
                self.render()
        return self._observation(), float(self.sim.reward[0]), terminated, False, self._info()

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
                                    self.sim.info_dict(0))
        return frame if self.render_mode == "rgb_array" else None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
