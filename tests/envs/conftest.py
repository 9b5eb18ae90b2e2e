"""Fixtures for the sold-envs tests: envs are always closed, so no GL context outlives its test."""

from __future__ import annotations

import gymnasium
import pytest
from envs_helpers import _RATES


@pytest.fixture
def make_env():
    """``make_env(id, **kwargs)`` -> the unwrapped env; every env made is closed after the test."""
    envs = []

    def make(env_id: str, wrapped: bool = False, **kwargs):
        env = gymnasium.make(env_id, **kwargs)
        envs.append(env)
        return env if wrapped else env.unwrapped

    yield make
    for env in envs:
        env.close()


def pytest_terminal_summary(terminalreporter):
    if _RATES:
        terminalreporter.section("success rates (info['success'] at the last step)")
        for env_id, policy, episodes, rate in sorted(_RATES):
            terminalreporter.write_line(f"{env_id:<32} {policy:<9} {episodes:>3} episodes  {rate:6.1%}")
