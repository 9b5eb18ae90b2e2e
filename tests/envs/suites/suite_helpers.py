"""Helpers for the suite tests. A suite test needs its extra: in its tox env (SOLD_REQUIRE_EXTRAS lists
it) a missing package is an error; elsewhere (a plain checkout) the module is skipped."""

from __future__ import annotations

import importlib
import os

import numpy as np
import pytest

from sold_envs.core.rendering import Renderer
from sold_envs.protocol import RunInfo, config_sha256


def require(module: str, extra: str):
    if extra in os.environ.get("SOLD_REQUIRE_EXTRAS", "").split(","):
        return importlib.import_module(module)
    return pytest.importorskip(module, reason=f"needs sold-envs[{extra}]")


def count_renders(monkeypatch) -> list[int]:
    """Count Renderer.render calls (patched on the class) while a test runs."""
    calls = [0]
    original = Renderer.render

    def counted(self, data):
        calls[0] += 1
        return original(self, data)

    monkeypatch.setattr(Renderer, "render", counted)
    return calls


def interleaved_equals_alone(make, ids_kwargs, steps: int = 4) -> None:
    """Two envs of different models, frames rendered alternately, equal the frames each renders alone."""
    alone = []
    for env_id, kwargs in ids_kwargs:
        env = make(env_id, **kwargs)
        frames = [env.reset(seed=3)[0]]
        rng = np.random.default_rng(0)
        frames += [env.step(rng.uniform(-1, 1, env.action_space.shape))[0] for _ in range(steps)]
        alone.append(frames)
        env.close()
    envs = [make(env_id, **kwargs) for env_id, kwargs in ids_kwargs]  # both created first
    together = [[env.reset(seed=3)[0]] for env in envs]
    rngs = [np.random.default_rng(0) for _ in envs]
    for _ in range(steps):
        for env, rng, frames in zip(envs, rngs, together, strict=True):
            frames.append(env.step(rng.uniform(-1, 1, env.action_space.shape))[0])
    for a, b in zip(alone, together, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def run_info(env_id: str, episode_length: int) -> RunInfo:
    return RunInfo(
        method="random",
        method_version="0",
        env_id=env_id,
        seed=0,
        action_repeat=2,
        episode_length=episode_length,
        observation_shape=[64, 64, 3],
        budget_env_steps=2 * episode_length,
        config={},
        config_sha256=config_sha256({}),
        sold_envs_version="0.1.0",
    )
