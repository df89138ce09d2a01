"""Stepping the native vector env leaves torch's thread pool alone (SB3 users pin torch to one
thread; numba's OpenMP layer would otherwise reset it to numba's count)."""

from __future__ import annotations

import subprocess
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
