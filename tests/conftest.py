"""Shared fixtures: one default config for the whole test run; the env and the scripted expert the
dataset and imitation tests share."""

import gymnasium as gym
import pytest

from morph_gym import load_config


@pytest.fixture(scope="session")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def env():
    return gym.make("MorphEntrance-v0")


@pytest.fixture(scope="module")
def expert(env):
    """The scripted PD expert (fast, deterministic) instead of the NMPC."""
    from morph_gym_baselines import dataset as ds

    return ds.ScriptedExpert(env)
