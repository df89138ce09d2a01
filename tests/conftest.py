"""Shared fixtures: one default config per test session."""

import pytest

from morph_gym import load_config


@pytest.fixture(scope="session")
def cfg():
    return load_config()
