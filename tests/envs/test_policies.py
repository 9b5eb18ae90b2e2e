"""Scripted oracle policies reach the issue's success rates; the random policy's rate is reported."""

from __future__ import annotations

import numpy as np
import pytest
from envs_helpers import PICK_IDS, PUSH_IDS, REACH_IDS, TASK_IDS, record_rate

from sold_envs.rollout import play_many

THRESHOLDS = {**dict.fromkeys(REACH_IDS, 0.90), **dict.fromkeys(PUSH_IDS, 0.75), **dict.fromkeys(PICK_IDS, 0.75)}


def _rate(make_env, env_id: str, policy: str, episodes: int, seed: int) -> float:
    env = make_env(env_id, wrapped=True, fast_render=True)
    rate = float(np.mean([e.success for e in play_many(env, policy, episodes, seed)]))
    record_rate(env_id, policy, episodes, rate)
    return rate


@pytest.mark.slow
@pytest.mark.parametrize("env_id", TASK_IDS)
def test_scripted_policy_50_episodes(make_env, env_id):
    assert _rate(make_env, env_id, "scripted", 50, seed=0) >= THRESHOLDS[env_id]


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_scripted_policy_smoke(make_env, env_id):
    assert _rate(make_env, env_id, "scripted", 8, seed=100) >= THRESHOLDS[env_id]


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_random_policy_rate_is_low(make_env, env_id):
    # Reported in the session summary; a broken success test (always true) would fail here.
    assert _rate(make_env, env_id, "random", 12, seed=0) <= 0.5
