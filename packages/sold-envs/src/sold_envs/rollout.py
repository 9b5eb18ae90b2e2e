"""Play episodes with a policy: returns, success and optional video frames (CLI, demos, tests)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import gymnasium
import numpy as np

from sold_envs.policies.scripted import RandomPolicy, has_scripted_policy, scripted_policy

POLICIES = ("random", "scripted")


@dataclass
class Episode:
    """One played episode. ``success`` / ``success_any`` are None for envs without a success signal
    (dm_control: its metric is the return)."""

    seed: int
    episode_return: float = 0.0
    length: int = 0  # agent steps
    success: bool | None = None  # info["success"] at the last step (the paper's metric)
    success_any: bool | None = None  # at any agent step
    frames: list[np.ndarray] = field(default_factory=list)


def default_policy(env: gymnasium.Env) -> str:
    """``'scripted'`` where the env has an oracle (the eight tasks, Meta-World), else ``'random'``."""
    return "scripted" if has_scripted_policy(env) else "random"


def make_policy(env: gymnasium.Env, name: str, seed: int | None = None) -> Callable[[dict[str, Any]], np.ndarray]:
    """``'scripted'`` (the env's oracle) or ``'random'`` (uniform, seeded by ``seed``)."""
    if name == "scripted":
        return scripted_policy(env)
    if name == "random":
        return RandomPolicy(env.action_space, seed=seed)
    raise ValueError(f"policy must be one of {list(POLICIES)}, got {name!r}")


def play(
    env: gymnasium.Env,
    policy: Callable[[dict[str, Any]], np.ndarray],
    seed: int,
    video: bool = False,
    on_step: Callable[[], None] | None = None,
) -> Episode:
    """Run one episode from ``reset(seed=seed)``; with ``video`` keep ``env.render()`` frames."""
    episode = Episode(seed=seed)
    _, info = env.reset(seed=seed)
    getattr(policy, "reset", lambda: None)()
    if video:
        episode.frames.append(env.render())
    done = False
    while not done:
        _, reward, terminated, truncated, info = env.step(policy(info))
        done = terminated or truncated
        episode.episode_return += float(reward)
        episode.length += 1
        if "success" in info:
            episode.success = bool(info["success"])
            episode.success_any = bool(episode.success_any) or episode.success
        if video:
            episode.frames.append(env.render())
        if on_step is not None:
            on_step()
    return episode


def play_many(
    env: gymnasium.Env,
    policy_name: str,
    episodes: int,
    seed: int,
    video: bool = False,
    on_step: Callable[[], None] | None = None,
) -> Iterator[Episode]:
    """Episodes with seeds ``seed, seed + 1, ...``; the random policy is seeded with ``seed`` too."""
    policy = make_policy(env, policy_name, seed=seed)
    for i in range(episodes):
        yield play(env, policy, seed + i, video=video, on_step=on_step)
