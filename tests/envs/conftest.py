"""Fixtures for the sold-envs tests: envs are always closed, so no GL context outlives its test."""

from __future__ import annotations

import gymnasium
import pytest

import sold_envs

TASK_IDS = [task.id for task in sold_envs.list_tasks()]
REACH_IDS = [t for t in TASK_IDS if "/Reach" in t]
PUSH_IDS = [t for t in TASK_IDS if "/Push" in t]
PICK_IDS = [t for t in TASK_IDS if "/Pick" in t]
BLOCK_IDS = PUSH_IDS + PICK_IDS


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


def active(info: dict, key: str):
    """The rows of a per-object info array that belong to this episode's objects."""
    return info[key][: info["num_objects"]]


_RATES: list[tuple[str, str, int, float]] = []


def record_rate(env_id: str, policy: str, episodes: int, rate: float) -> None:
    """Collect a success rate for the table printed at the end of the session."""
    _RATES.append((env_id, policy, episodes, rate))


def pytest_terminal_summary(terminalreporter):
    if _RATES:
        terminalreporter.section("success rates (info['success'] at the last step)")
        for env_id, policy, episodes, rate in sorted(_RATES):
            terminalreporter.write_line(f"{env_id:<32} {policy:<9} {episodes:>3} episodes  {rate:6.1%}")


def rollout(env, actions, seed):
    """Reset with ``seed`` and apply ``actions``; return the list of (obs, reward, info) per step."""
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info)]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, info))
        if terminated or truncated:
            break
    return out
