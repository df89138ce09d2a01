"""The one episode loop, and the one definition of an episode's outcome.

Owns: flying a policy for one seeded episode (``rollout``) and what counts as failure and success
over an episode. Failure is ``info["failed"]`` at any step (wall contact, ground contact or
leaving the flight box; :mod:`morph_gym.core` derives it); success is ``info["is_success"]`` at
the last step of an episode without failure. Evaluation, datasets, DAgger, the paper runner and
the demo all fly through here and differ only in what they record (``on_step``).
``rollout_batch`` flies the same seeded episodes side by side in the native vector env (one
batched ``predict`` per step), for evaluations inside a training loop.

Imports nothing heavier than numpy and the env.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Protocol

import gymnasium as gym
import numpy as np

__all__ = ["Policy", "Step", "EpisodeResult", "TimingHistogram", "rollout", "rollout_batch"]


class Policy(Protocol):
    """Anything with SB3's ``predict`` signature (and optionally ``reset()``, called at the
    start of every episode)."""

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]: ...


@dataclass
class Step:
    """One step as the loop saw it: ``obs`` is what the policy acted on."""

    t: int
    obs: np.ndarray
    action: np.ndarray
    reward: float
    next_obs: np.ndarray
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    compute_ms: float


class TimingHistogram:
    """Compute times on a log grid (2 % wide bins from 1 us to 10 s): percentiles of runs over
    disjoint seed ranges merge exactly, and a JSON row stays a few hundred bytes."""

    LOW_MS, RATIO = 1e-3, 1.02
    N_BINS = int(math.ceil(math.log(1e7) / math.log(1.02)))

    def __init__(self, counts: dict[int, int] | None = None):
        self.counts: dict[int, int] = dict(counts or {})

    def add(self, ms: float) -> None:
        b = 0 if ms <= self.LOW_MS else min(self.N_BINS - 1,
                                            int(math.log(ms / self.LOW_MS) / math.log(self.RATIO)))
        self.counts[b] = self.counts.get(b, 0) + 1

    def merge(self, other: "TimingHistogram") -> "TimingHistogram":
        return TimingHistogram.combine((self, other))

    @classmethod
    def combine(cls, hists: "Iterable[TimingHistogram]") -> "TimingHistogram":
        """One histogram holding every count of ``hists``."""
        out = cls()
        for h in hists:
            for b, n in h.counts.items():
                out.counts[b] = out.counts.get(b, 0) + n
        return out

    @property
    def n(self) -> int:
        return sum(self.counts.values())

    def percentile(self, q: float) -> float:
        """The upper edge (ms) of the bin holding the ``q``-th percentile (nan when empty)."""
        total = self.n
        if total == 0:
            return math.nan
        rank, seen = q / 100.0 * total, 0
        for b in sorted(self.counts):
            seen += self.counts[b]
            if seen >= rank:
                return self.LOW_MS * self.RATIO ** (b + 1)
        return self.LOW_MS * self.RATIO ** (max(self.counts) + 1)

    def to_json(self) -> dict[str, int]:
        return {str(b): n for b, n in sorted(self.counts.items())}

    @classmethod
    def from_json(cls, d: dict[str, int]) -> "TimingHistogram":
        return cls({int(b): int(n) for b, n in d.items()})


@dataclass
class EpisodeResult:
    """One episode's outcome, as evaluation files store it (the compute-time histogram stays in
    memory; a file keeps one histogram for the whole run)."""

    seed: int | None
    passable: bool
    success: bool
    collision: bool                 # failure at any step: wall, ground or out of the flight box
    clearance_min: float
    steps: int
    time_to_goal: float | None
    action_change: float
    entrances_passed: int
    compute_ms_mean: float
    compute_ms_max: float
    compute_ms_p95: float
    # the tightest opening's clearance ratio (< 1: impassable; nan in files that predate it)
    clearance_ratio: float = math.nan
    compute_hist: TimingHistogram = field(default_factory=TimingHistogram, repr=False)

    def to_json(self) -> dict[str, Any]:
        """The row of an evaluation file (compute times to 4 significant digits: their noise is
        larger; every other value exact, so merged shards equal one run)."""
        return {k: float(f"{v:.4g}") if k.startswith("compute_ms") else v
                for k, v in vars(self).items() if k != "compute_hist"}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "EpisodeResult":
        """The row of an evaluation file back; a number written as null (JSON has no NaN or
        inf) is inf for the clearances (none measured, no opening), NaN for the others, and
        ``time_to_goal`` stays None (the goal was not reached)."""
        row = {k: v for k, v in d.items() if k != "compute_hist"}
        for k, v in row.items():
            if v is None and k != "time_to_goal":
                row[k] = math.inf if k.startswith("clearance") else math.nan
        return cls(**row)


def _tightest_ratio(scenario: Any, vehicle: Any, limits: Any) -> float:
    """The clearance ratio of a scenario's tightest opening (inf without one)."""
    return float(min((e.clearance_ratio(vehicle, limits) for e in scenario.entrances),
                     default=math.inf))


def rollout(env: gym.Env, policy: Policy, seed: int | None, *,
            on_step: Callable[[Step], None] | None = None,
            on_reset: Callable[[np.ndarray, dict[str, Any]], None] | None = None,
            options: dict[str, Any] | None = None, max_steps: int | None = None
            ) -> EpisodeResult:
    """Fly ``policy`` for one episode from ``env.reset(seed=seed, options=options)`` to its end
    (termination, the time limit, or ``max_steps``); ``on_reset`` sees the first observation and
    info, ``on_step`` every step. ``predict`` is timed."""
    obs, info = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset()
    if on_reset is not None:
        on_reset(obs, info)
    base = env.unwrapped
    passable = base.scenario.passable(base.cfg.vehicle, base.cfg.limits)
    ratio = _tightest_ratio(base.scenario, base.cfg.vehicle, base.cfg.limits)
    dt = base.cfg.sim.dt
    clear = float(info["clearance"])
    failed = bool(info["failed"])
    prev = None
    change_sum, hist = 0.0, TimingHistogram()
    total_ms, max_ms, steps = 0.0, 0.0, 0
    while True:
        t0 = time.perf_counter()
        action, _ = policy.predict(obs, deterministic=True)
        ms = (time.perf_counter() - t0) * 1e3
        hist.add(ms)
        total_ms += ms
        max_ms = max(max_ms, ms)
        action = np.asarray(action, dtype=np.float32)
        if prev is not None:
            change_sum += float(np.mean(np.abs(action - prev)))
        prev = action
        next_obs, reward, term, trunc, info = env.step(action)
        if on_step is not None:
            on_step(Step(steps, obs, action, float(reward), next_obs, bool(term), bool(trunc),
                         info, ms))
        steps += 1
        obs = next_obs
        clear = min(clear, float(info["clearance"]))
        failed = failed or bool(info["failed"])
        if term or trunc or (max_steps is not None and steps >= max_steps):
            break
    success = bool(info["is_success"]) and not failed
    return EpisodeResult(
        seed=seed, passable=passable, success=success, collision=failed,
        clearance_min=clear, steps=steps,
        time_to_goal=steps * dt if (success and passable) else None,
        action_change=change_sum / (steps - 1) if steps > 1 else 0.0,
        entrances_passed=int(info["entrances_passed"]),
        compute_ms_mean=total_ms / steps, compute_ms_max=max_ms,
        compute_ms_p95=hist.percentile(95), clearance_ratio=ratio, compute_hist=hist)


def rollout_batch(venv: Any, policy: Policy, seeds: list[int]) -> list[EpisodeResult]:
    """One episode per seed, all flown together in ``venv`` (a
    :class:`morph_gym.vector_env.MorphEntranceVectorEnv` with ``len(seeds)`` envs, same-step
    autoreset): episode ``i`` is the one ``rollout(env, policy, seeds[i])`` flies, with the same
    outcome definitions; ``predict`` sees the whole batch, and its time is shared evenly."""
    n = venv.num_envs
    if len(seeds) != n:
        raise ValueError(f"seeds: expected {n} seeds (one per env), got {len(seeds)}")
    if venv.autoreset_mode != gym.vector.AutoresetMode.SAME_STEP:
        raise ValueError("venv: rollout_batch needs autoreset_mode SAME_STEP")
    obs, info = venv.reset(seed=list(seeds))
    if hasattr(policy, "reset"):
        policy.reset()
    passable = [venv.sim.scenario(i).passable(venv.cfg.vehicle, venv.cfg.limits) for i in range(n)]
    ratios = [_tightest_ratio(venv.sim.scenario(i), venv.cfg.vehicle, venv.cfg.limits)
              for i in range(n)]
    dt = venv.cfg.sim.dt
    clear = np.asarray(info["clearance"], dtype=np.float64).copy()
    failed = np.asarray(info["failed"], dtype=np.bool_).copy()
    running = np.ones(n, dtype=np.bool_)
    steps = np.zeros(n, dtype=np.int64)
    change = np.zeros(n)
    success = np.zeros(n, dtype=np.bool_)
    passed = np.zeros(n, dtype=np.int64)
    hist, total_ms, max_ms = TimingHistogram(), 0.0, 0.0
    prev = None
    while running.any():
        t0 = time.perf_counter()
        action, _ = policy.predict(obs, deterministic=True)
        ms = (time.perf_counter() - t0) * 1e3 / n
        hist.add(ms)
        total_ms += ms
        max_ms = max(max_ms, ms)
        action = np.asarray(action, dtype=np.float32).reshape(n, -1)
        if prev is not None:
            change += np.where(running, np.mean(np.abs(action - prev), axis=1), 0.0)
        prev = action
        obs, _, term, trunc, info = venv.step(action)
        done = (term | trunc) & running
        last = info.get("final_info", info)
        live = np.where(done, True, running)
        src = {k: np.where(done, last[k], info[k]) for k in ("clearance", "failed")}
        clear = np.where(live, np.minimum(clear, src["clearance"]), clear)
        failed = failed | (live & src["failed"])
        steps += running
        success = np.where(done, last["is_success"], success)
        passed = np.where(done, last["entrances_passed"], passed)
        running &= ~done
    steps_total = int(steps.max())
    out = []
    for i in range(n):
        ok = bool(success[i]) and not bool(failed[i])
        out.append(EpisodeResult(
            seed=int(seeds[i]), passable=bool(passable[i]), success=ok,
            collision=bool(failed[i]), clearance_min=float(clear[i]), steps=int(steps[i]),
            time_to_goal=int(steps[i]) * dt if (ok and passable[i]) else None,
            action_change=float(change[i] / (steps[i] - 1)) if steps[i] > 1 else 0.0,
            entrances_passed=int(passed[i]), compute_ms_mean=total_ms / max(1, steps_total),
            compute_ms_max=max_ms, compute_ms_p95=hist.percentile(95),
            clearance_ratio=ratios[i]))
    return out
