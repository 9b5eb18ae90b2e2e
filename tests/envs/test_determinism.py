"""Seeds reproduce whole episodes exactly; different seeds give different scenes."""

from __future__ import annotations

import numpy as np
import pytest
from envs_helpers import TASK_IDS, rollout


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_same_seed_same_episode(make_env, env_id):
    a, b = make_env(env_id), make_env(env_id)
    actions = np.random.default_rng(0).uniform(-1, 1, size=(a.max_episode_steps, 4))
    first = rollout(a, actions, seed=123)
    a.reset(seed=7)  # a different episode in between must not leak into the next seeded one
    second = rollout(b, actions, seed=123)
    again = rollout(a, actions, seed=123)
    assert len(first) == a.max_episode_steps + 1
    for run in (second, again):
        for (obs1, r1, i1), (obs2, r2, i2) in zip(first, run, strict=True):
            np.testing.assert_array_equal(obs1, obs2)
            assert r1 == r2
            for key in ("object_color_idx", "object_pos", "goal_pos", "grip_pos"):
                np.testing.assert_array_equal(i1[key], i2[key])


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_different_seeds_different_scenes(make_env, env_id):
    env = make_env(env_id, fast_render=True)
    scenes = []
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        scenes.append((obs, info["object_pos"], info["goal_pos"]))
    for i in range(len(scenes)):
        for j in range(i):
            assert not np.array_equal(scenes[i][0], scenes[j][0])
            assert not np.array_equal(scenes[i][1], scenes[j][1])


def test_unseeded_resets_continue_the_stream(make_env):
    env = make_env("SOLD/PushDistinct-v0", fast_render=True)
    env.reset(seed=0)
    _, one = env.reset()
    _, two = env.reset()
    assert not np.array_equal(one["object_pos"][0], two["object_pos"][0])
