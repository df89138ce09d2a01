"""Native batched ``MorphEntrance-v0``: one compiled step over all envs, no Python loop per env.

``gym.make_vec("MorphEntrance-v0", num_envs=1024, vectorization_mode="vector_entry_point")``.
Env ``i`` seeded with ``seed + i`` (the :class:`gymnasium.vector.SyncVectorEnv` convention) gives
exactly the trajectory of a single ``MorphEntrance-v0`` reset with that seed and fed the same
actions. Autoreset follows Gymnasium 1.x ``NEXT_STEP`` by default (``SAME_STEP`` selectable): the step
after an episode ends resets that env, ignores its action and returns its first observation with
reward 0. The time limit is applied here (``max_episode_steps``), ``truncated`` only by it.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from morph_gym.core import Simulator
from morph_gym.entrances import resolve_scenario
from morph_gym.env import (check_action, check_options, check_seed, episode_draws,
                           observation_space, positive_int, resolve_config, sensor_observation,
                           sensor_view)
from morph_gym.layout import ACTION_DIM, OBS_WALL_HIGH, OBS_WALL_LOW
from morph_gym.params import finite_number
from morph_gym.sensors import SENSOR_KEYS, SensorRig

__all__ = ["MorphEntranceVectorEnv"]

class MorphEntranceVectorEnv(VectorEnv):
    """``num_envs`` morphing quadrotors stepped together; same arguments as the single env plus
    ``num_envs``, ``max_episode_steps`` and ``autoreset_mode``."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20,
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, scenario: Any = None, config: Any = None,
                 overrides: Mapping[str, Any] | None = None, render_mode: str | None = None,
                 max_episode_steps: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 max_entrances: int = 4, max_goals: int = 4):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected one of {self.metadata['render_modes']}")
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode: {mode} is not supported (NEXT_STEP or SAME_STEP)")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.num_envs = positive_int("num_envs", num_envs)
        self.cfg = resolve_config(config, overrides)
        self.fixed_scenario = None if scenario is None else resolve_scenario(scenario)
        self.max_episode_steps = (self.cfg.sim.max_episode_steps if max_episode_steps is None
                                  else positive_int("max_episode_steps", max_episode_steps))
        # the sensor first: it refuses frames that would not fit before anything is allocated
        self.sensor = (SensorRig(self.cfg, self.num_envs)
                       if self.cfg.observation.mode in SENSOR_KEYS else None)
        self.sim = Simulator(self.cfg, self.num_envs, positive_int("max_entrances", max_entrances),
                             positive_int("max_goals", max_goals))
        if self.fixed_scenario is not None:
            self.sim.check_scenario(self.fixed_scenario)
        self.render_mode = render_mode
        self.single_action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)
        self._low = OBS_WALL_LOW[:self.sim.obs_dim]
        self._high = OBS_WALL_HIGH[:self.sim.obs_dim]
        self.single_observation_space = observation_space(self.cfg, self.sim.obs_dim)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._rngs: list[np.random.Generator] = [seeding.np_random()[0]
                                                 for _ in range(self.num_envs)]
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._done = np.ones(self.num_envs, dtype=np.bool_)
        self._started = False
        self._truncated = np.zeros(self.num_envs, dtype=np.bool_)
        self._obs_std = self.cfg.noise.observation_std
        self._all = np.ones(self.num_envs, dtype=np.bool_)
        self._renderer = None
        self._start_states: dict[str, np.ndarray] | None = None
        self._start_prob = 0.0

    def set_start_states(self, states: Mapping[str, np.ndarray] | None,
                         probability: float = 0.5) -> None:
        """Start a share ``probability`` of the episodes from recorded states instead of a
        scenario's start (expert-state resets, cf. Nair et al. 2018): ``states`` stacks
        :meth:`Simulator.snapshot` rows (one key per ``Simulator.STATE_ARRAYS``) plus ``steps``
        (the episode steps already taken, so the time limit stays that episode's). A restored
        state brings its own scenario (it replaces a fixed ``scenario`` too). ``None`` switches
        it off. Every row is checked as :meth:`Simulator.restore` checks a snapshot (rows
        without ``config_hash``, from datasets recorded without it, by everything else) before
        anything is stored: a refused pool (``ValueError`` naming the array and row) leaves the
        previous one in place."""
        if states is None:
            self._start_states, self._start_prob = None, 0.0
            return
        p = finite_number("probability", probability)
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"probability: must be in [0, 1], got {probability}")
        if not isinstance(states, Mapping):
            raise ValueError(f"start states: expected a mapping of arrays, got "
                             f"{type(states).__name__}")
        if "steps" not in states:
            raise ValueError("start states: missing ['steps']")
        steps = np.asarray(states["steps"])
        if steps.ndim != 1 or len(steps) == 0:
            raise ValueError("start states: every array needs the same, non-zero number of rows")
        if any(np.ndim(v) < 1 or len(v) != len(steps) for k, v in states.items()
               if k in Simulator.STATE_ARRAYS):
            raise ValueError("start states: every array needs the same, non-zero number of rows")
        if steps.dtype.kind not in "iu" and not (
                steps.dtype.kind == "f" and np.isfinite(steps).all()
                and (steps == np.round(steps)).all()):
            raise ValueError(f"start states['steps']: expected integers, got dtype {steps.dtype}")
        if (steps < 0).any():
            raise ValueError(f"start states['steps'][{int(np.flatnonzero(steps < 0)[0])}]: "
                             "a negative step count")
        if np.any(steps >= self.max_episode_steps):
            raise ValueError("start states: a state is at or past the time limit")
        rows, _ = self.sim.check_states(states, lambda k, j: f"start states[{k!r}]" + (
            "" if j is None else f"[{j}]"), "start states", legacy=True)
        rows["steps"] = steps.astype(np.int64)
        self._start_states = rows
        self._start_prob = p

    @property
    def np_random_generators(self) -> list[np.random.Generator]:
        """Per-env generators (env ``i`` draws its scenarios from ``np_random_generators[i]``)."""
        return self._rngs

    def _reset_envs(self, idx: np.ndarray, scenario) -> None:
        """New episodes for envs ``idx``: per-env draws in the single env's order, one batched
        compiled placement for the random ones."""
        if len(idx) == 0:
            return
        draws = [episode_draws(self._rngs[i], self.sim.draws, self.cfg, scenario is not None)
                 for i in idx]
        if scenario is not None:
            for i, (_, scales, latency) in zip(idx, draws):
                self.sim.set_scenario(int(i), scenario, scales, latency)
        else:
            latency = None if draws[0][2] is None else np.array([d[2] for d in draws])
            self.sim.reset_random(idx, np.stack([d[0] for d in draws]),
                                  np.stack([d[1] for d in draws]), latency)
        self._steps[idx] = 0
        self._done[idx] = False
        if self.sensor is not None:
            for i in idx:
                self.sensor.new_key(int(i), self._rngs[i])
        pool = self._start_states
        if pool is not None:
            # drawn after the scenario, from the env's own generator: seeded runs reproduce
            for i in idx:
                rng = self._rngs[i]
                if rng.random() < self._start_prob:
                    j = int(rng.integers(len(pool["steps"])))
                    self.sim._write(int(i), {k: v[j] for k, v in pool.items()})
                    self._steps[i] = int(pool["steps"][j])
        if self.sensor is not None:
            # a new episode's ring holds its first frame (a restored state's too)
            fresh = np.zeros(self.num_envs, dtype=np.bool_)
            fresh[idx] = True
            self.sensor.capture(self.sim, self._steps, fresh, fresh)

    def _observations(self) -> np.ndarray | dict[str, np.ndarray]:
        obs = self.sim.obs.copy()
        if self._obs_std > 0.0:
            for i in range(self.num_envs):
                obs[i] += self._rngs[i].normal(0.0, self._obs_std, obs.shape[1]).astype(np.float32)
            np.clip(obs, self._low, self._high, out=obs)
        if self.sensor is None:
            return obs
        return sensor_observation(obs, self.sensor.out.copy(), self.sensor.key,
                                  self.cfg.observation.privileged)

    def _infos(self) -> dict[str, Any]:
        info: dict[str, Any] = self.sim.info_arrays()
        mask = self._all
        for name in list(info):
            info["_" + name] = mask
        return info

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):
        """New episodes (``options``: ``scenario`` for this reset, ``reset_mask`` booleans of
        shape ``(num_envs,)``: only those envs). A reset that fails (bad options, a start in
        collision) raises ``ValueError`` and changes neither the simulator nor the generators."""
        rngs = list(self._rngs)
        if seed is not None:
            if isinstance(seed, (list, tuple)):
                seeds = [check_seed(s) for s in seed]
            else:
                first = check_seed(seed)
                seeds = [first + i for i in range(self.num_envs)]
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds, got {len(seeds)}")
            for i, s in enumerate(seeds):
                if s is not None:
                    rngs[i] = seeding.np_random(s)[0]
        options = check_options(options, ("scenario", "reset_mask"))
        scenario = self.fixed_scenario
        if options.get("scenario") is not None:
            scenario = resolve_scenario(options["scenario"])
        mask = options.get("reset_mask")
        if mask is None:
            mask = self._all
        else:
            m = np.asarray(mask)
            if m.dtype != np.bool_:
                raise ValueError(f"reset_mask: expected booleans, got dtype {m.dtype}")
            if m.shape != (self.num_envs,):
                raise ValueError(f"reset_mask: expected shape ({self.num_envs},), got {m.shape}")
            mask = m
        if not self._started and not mask.all():
            raise ValueError("reset_mask: the first reset must reset every env")
        idx = np.flatnonzero(mask)
        # what the reset changes, put back if one of the new episodes cannot start
        old_rngs = self._rngs
        states = [r.bit_generator.state for r in old_rngs]
        rows = {k: getattr(self.sim, k)[idx].copy() for k in self.sim.STATE_ARRAYS}
        scenarios = list(self.sim._scenarios)
        steps, done = self._steps.copy(), self._done.copy()
        sensor = None if self.sensor is None else [self.sensor.snapshot(int(i)) for i in idx]
        self._rngs = rngs
        try:
            self._reset_envs(idx, scenario)
        except BaseException:
            self._rngs = old_rngs
            for r, st in zip(old_rngs, states):
                r.bit_generator.state = st
            for n, i in enumerate(idx):
                self.sim._write(int(i), {k: v[n] for k, v in rows.items()})
                if sensor is not None:
                    self.sensor.restore(int(i), sensor[n])
            self.sim._scenarios[:] = scenarios
            self._steps[:], self._done[:] = steps, done
            raise
        self._started = True
        self._truncated[:] = False
        return self._observations(), self._infos()

    def step(self, actions):
        if not self._started:
            raise RuntimeError("step() called before reset(); call reset() first")
        actions = check_action(actions, (self.num_envs, ACTION_DIM))
        mode = self.metadata["autoreset_mode"]
        reset_now = self._done.copy() if mode == AutoresetMode.NEXT_STEP else None
        if reset_now is not None:
            self._reset_envs(np.flatnonzero(reset_now), self.fixed_scenario)
            self.sim.active[reset_now] = False   # a reset env ignores this step's action
        self.sim.step(actions)
        if reset_now is not None:
            self.sim.active[reset_now] = True
        self._steps += 1
        if self.sensor is not None:
            # envs reset before this step already hold their first frame
            self.sensor.capture(self.sim, self._steps,
                                self._all if reset_now is None else ~reset_now)
        terminated = self.sim.terminated.copy()
        reward = self.sim.reward.copy()
        truncated = (self._steps >= self.max_episode_steps) & ~terminated
        if reset_now is not None and reset_now.any():
            terminated[reset_now] = False
            truncated[reset_now] = False
            reward[reset_now] = 0.0
            self._steps[reset_now] = 0
        done = terminated | truncated
        self._done = done.copy()
        obs = self._observations()
        infos = self._infos()
        if mode == AutoresetMode.SAME_STEP and done.any():
            final_obs = np.empty(self.num_envs, dtype=object)   # each done env's observation
            for i in np.flatnonzero(done):
                final_obs[i] = (obs[i] if self.sensor is None
                                else {k: v[i] for k, v in obs.items()})
            final_info = infos
            self._reset_envs(np.flatnonzero(done), self.fixed_scenario)
            obs = self._observations()
            infos = self._infos()
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
            self._done[:] = False
        return obs, reward, terminated, truncated, infos

    def set_difficulty(self, difficulty: float) -> None:
        """Curriculum: change ``randomization.difficulty`` (0..1) for the next episodes."""
        self.sim.set_difficulty(difficulty)
        self.cfg = self.sim.cfg

    def render(self):
        """An RGB frame of env 0; its path is the positions at the frames rendered in its episode."""
        if self.render_mode is None:
            return None
        from morph_gym.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.cfg, human=False)
        sc = self.sim.scenario(0)
        path = self._renderer.trail(sc, self.sim.S[0, :3], int(self._steps[0]))
        return self._renderer.draw(sc, self.sim.S[0], path, self.sim.info_dict(0),
                                   sensor_view(self.sensor, 0))

    def close_extras(self, **kwargs):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
