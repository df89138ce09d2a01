"""Stepping the native vector env leaves torch's thread pool alone (SB3 users pin torch to one
thread; numba's OpenMP layer would otherwise reset it to numba's count)."""

from __future__ import annotations

import subprocess
import time
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_CHECK = r"""
import time
import numpy as np
import torch
torch.set_num_threads(1)
import gymnasium as gym
import morph_gym  # noqa: F401

net = torch.nn.Sequential(torch.nn.Linear(27, 64), torch.nn.Tanh(), torch.nn.Linear(64, 64),
                          torch.nn.Tanh(), torch.nn.Linear(64, 7))
opt = torch.optim.Adam(net.parameters())
x = torch.randn(1024, 27)


def train_ms(n=30):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        opt.zero_grad()
        net(x).pow(2).mean().backward()
        opt.step()
        times.append(time.perf_counter() - t0)
    return 1e3 * sorted(times)[n // 2]


train_ms(5)
before = train_ms()
for n in (64, 1024):
    vec = gym.make_vec("MorphEntrance-v0", num_envs=n, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    acts = np.random.default_rng(0).uniform(-1, 1, (n, 7)).astype(np.float32)
    for _ in range(20):
        vec.step(acts)
        assert torch.get_num_threads() == 1, (n, torch.get_num_threads())
after = train_ms()
print(before, after)
"""


def test_vector_env_keeps_torch_on_one_thread():
    out = subprocess.run([sys.executable, "-c", _CHECK], cwd=ROOT, capture_output=True,
                         text=True, timeout=600, env={**__import__("os").environ,
                                                      "NUMBA_NUM_THREADS": "2"})
    assert out.returncode == 0, out.stderr[-2000:]
    before, after = map(float, out.stdout.split())
    # the clash made this 20-60x slower; a loose bound keeps the test robust on a busy machine
    assert after < 4.0 * before + 1.0, (before, after)


# --- thread defaults, the serial/parallel choice, the bench's thread lines ---------------------

_ENV_CHECK = r"""
import json, os
import morph_gym  # noqa: F401
import numba
from morph_gym.system import thread_description
print(json.dumps({"env": {k: os.environ.get(k) for k in
                          ("OMP_WAIT_POLICY", "NUMBA_NUM_THREADS", "NUMBA_THREADING_LAYER")},
                  "threads": numba.get_num_threads(), "layer": numba.threading_layer(),
                  "line": thread_description()}))
"""


def _run_env_check(**env):
    import json
    import os

    base = {k: v for k, v in os.environ.items()
            if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME",
                         "NUMBA_NUM_THREADS", "NUMBA_THREADING_LAYER")}
    out = subprocess.run([sys.executable, "-c", _ENV_CHECK], cwd=ROOT, capture_output=True,
                         text=True, timeout=300, env={**base, **env})
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_thread_defaults_set_when_the_user_set_nothing():
    got = _run_env_check()
    assert got["env"]["OMP_WAIT_POLICY"] == "passive"
    assert got["env"]["NUMBA_NUM_THREADS"] is None and got["env"]["NUMBA_THREADING_LAYER"] is None
    assert "OMP_WAIT_POLICY=passive (morph-gym default)" in got["line"]
    assert f"layer {got['layer']}, {got['threads']} threads" in got["line"]


def test_user_thread_settings_win():
    got = _run_env_check(OMP_WAIT_POLICY="active", NUMBA_NUM_THREADS="1",
                         NUMBA_THREADING_LAYER="workqueue")
    assert got["env"] == {"OMP_WAIT_POLICY": "active", "NUMBA_NUM_THREADS": "1",
                          "NUMBA_THREADING_LAYER": "workqueue"}
    assert got["threads"] == 1 and got["layer"] == "workqueue"
    assert "OMP_WAIT_POLICY=active (set by the user)" in got["line"]
    # a variable that also decides the wait keeps the default out
    assert _run_env_check(GOMP_SPINCOUNT="1000")["env"]["OMP_WAIT_POLICY"] is None


def test_apply_thread_defaults_keeps_given_values():
    from morph_gym.system import apply_thread_defaults

    env = {"OMP_WAIT_POLICY": "active"}
    assert apply_thread_defaults(env) == {} and env == {"OMP_WAIT_POLICY": "active"}
    env = {}
    assert apply_thread_defaults(env) == {"OMP_WAIT_POLICY": "passive"}


def test_thread_choice_takes_the_faster_and_probes_the_other():
    from morph_gym.system import ThreadChoice

    choice = ThreadChoice(probe_every=10)
    cost = {True: 0.0, False: 0.0}             # seconds per call of parallel / serial

    def run(n):
        picks = []
        for _ in range(n):
            p = choice.parallel()
            picks.append(p)
            choice.done(time.perf_counter() - cost[p])
        return picks

    cost.update({True: 1e-3, False: 4e-3})     # idle: parallel faster
    picks = run(40)
    assert picks[:4] == [True, True, False, False]     # each once untimed, once timed
    # serial probes after 10 calls, then (having lost) 20: the wait doubles
    assert [i for i, p in enumerate(picks) if not p] == [2, 3, 13, 33]
    cost.update({True: 8e-3})                  # busy: serial faster
    picks = run(40)
    # the moving average crosses after 2 calls; parallel probes after 10, then 20 calls
    assert [i for i, p in enumerate(picks) if p] == [0, 1, 11, 31]
    cost.update({True: 1e-3})                  # idle again: the next probe (40 on) switches back
    picks = run(40)
    assert picks.index(True) == 31 and all(picks[31:])


def test_serial_and_parallel_steps_are_bit_identical(monkeypatch):
    """Stepping on one thread, or on two switching between the serial and the parallel kernel
    call by call, gives the same numbers."""
    import gymnasium as gym
    import numba
    import numpy as np
    import pytest

    import morph_gym  # noqa: F401
    from morph_gym import core
    from morph_gym.system import ThreadChoice

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("one numba thread here")
    n, steps = 96, 60
    acts = np.random.default_rng(1).uniform(-1, 1, (steps, n, 7)).astype(np.float32)
    acts[:, :, 0] = 0.2 * acts[:, :, 0] + 0.05

    class Alternate(ThreadChoice):             # the serial and the parallel kernel in turn
        def __init__(self, probe_every):
            super().__init__(probe_every)
            self.runs = [0, 0]

        def parallel(self):
            p = self.runs[0] > self.runs[1]
            self.runs[p] += 1
            return p

        def done(self, t0):
            pass

    def run(threads):
        numba.set_num_threads(threads)
        try:
            vec = gym.make_vec("MorphEntrance-v0", num_envs=n,
                               vectorization_mode="vector_entry_point", max_episode_steps=40)
            out = [vec.reset(seed=3)[0]]
            for a in acts:
                o, r, te, tr, info = vec.step(a)
                out += [o, r, te, tr, info["clearance"]]
            return out, getattr(vec.unwrapped.sim, "_threads", None)
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)

    one, _ = run(1)
    monkeypatch.setattr(core, "ThreadChoice", Alternate)
    mixed, choice = run(2)
    assert choice.runs == [steps // 2, steps // 2]
    for a, b in zip(one, mixed):
        assert np.array_equal(a, b)


def test_bench_names_layer_and_threads_and_runs_beside_a_busy_process(capsys):
    from morph_gym import bench

    with bench.busy_neighbour(30) as proc:
        assert proc.poll() is None
    assert proc.poll() is not None            # terminated on leaving
    assert bench.main(["--only", "sim", "--sizes", "64", "--steps", "200",
                       "--vector-steps", "1280"]) == 0
    out = capsys.readouterr().out
    assert "threads: numba threading layer " in out and " threads, " in out
    for row in ("the same, one numba thread", "the same, beside a busy process",
                "beside it, one numba thread", "target defaults >= one numba thread, idle",
                "target defaults >= one numba thread, beside a busy process"):
        assert row in out, row
