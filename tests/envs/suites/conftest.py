"""Fixtures for the dm_control / Meta-World wrapper tests."""

from __future__ import annotations

import gymnasium
import pytest


@pytest.fixture
def make():
    """``make(id, **kwargs)`` -> a wrapped env that is closed after the test."""
    envs = []

    def _make(env_id, **kwargs):
        envs.append(gymnasium.make(env_id, **kwargs))
        return envs[-1]

    yield _make
    for env in envs:
        env.close()
