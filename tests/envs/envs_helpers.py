"""Helpers shared by the sold-envs tests (ids, rollouts, the success-rate table)."""

from __future__ import annotations

import sold_envs

TASK_IDS = [task.id for task in sold_envs.list_tasks()]
REACH_IDS = [t for t in TASK_IDS if "/Reach" in t]
PUSH_IDS = [t for t in TASK_IDS if "/Push" in t]
PICK_IDS = [t for t in TASK_IDS if "/Pick" in t]
BLOCK_IDS = PUSH_IDS + PICK_IDS


def active(info: dict, key: str):
    """The rows of a per-object info array that belong to this episode's objects."""
    return info[key][: info["num_objects"]]


_RATES: list[tuple[str, str, int, float]] = []


def record_rate(env_id: str, policy: str, episodes: int, rate: float) -> None:
    """Collect a success rate for the table printed at the end of the session."""
    _RATES.append((env_id, policy, episodes, rate))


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
