"""Gripper: blocked in Reach/Push, usable in Pick; the arm base never moves."""

from __future__ import annotations

import numpy as np
import pytest
from envs_helpers import PICK_IDS, PUSH_IDS, REACH_IDS

from sold_envs.policies import PickPolicy


@pytest.mark.parametrize("env_id", REACH_IDS[:1] + PUSH_IDS)
@pytest.mark.parametrize("grip_command", [-1.0, 1.0, 0.3])
def test_gripper_blocked(make_env, env_id, grip_command):
    env = make_env(env_id, fast_render=True)
    env.reset(seed=0)
    for _ in range(6):
        _, _, _, _, info = env.step(np.array([0.2, 0.0, -0.2, grip_command]))
        np.testing.assert_array_equal(info["gripper_qpos"], [0.0, 0.0])


@pytest.mark.parametrize("env_id", PICK_IDS)
def test_gripper_opens_and_closes_in_pick(make_env, env_id):
    env = make_env(env_id, fast_render=True)
    env.reset(seed=0)
    for _ in range(3):
        _, _, _, _, info = env.step(np.array([0.0, 0.0, 0.0, 1.0]))
    np.testing.assert_allclose(info["gripper_qpos"], [0.0625, 0.0625], atol=2e-3)  # the fork's joint limit
    for _ in range(3):
        _, _, _, _, info = env.step(np.array([0.0, 0.0, 0.0, -1.0]))
    assert np.all(info["gripper_qpos"] < 0.005)


def test_scripted_grasp_lifts_the_block(make_env):
    env = make_env("SOLD/PickSpecific-v0", fast_render=True)
    _, info = env.reset(seed=3, options={"num_distractors": 0})
    rest_z = info["target_pos"][2]
    policy = PickPolicy()
    policy.reset()
    lifted = 0.0
    for _ in range(env.max_episode_steps):
        _, _, _, _, info = env.step(policy(info))
        lifted = max(lifted, info["target_pos"][2] - rest_z)
    assert lifted > 0.02 or info["success"]  # friction and mass let the fingers carry 2 kg
    assert info["success"]


@pytest.mark.parametrize("env_id", ["SOLD/PushDistinct-v0", "SOLD/PickDistinct-v0"])
def test_robot_base_stays_put(make_env, env_id):
    env = make_env(env_id, fast_render=True)
    env.reset(seed=0)
    base = env.model.body("robot0:base_link").id
    start = env.data.xpos[base].copy()
    rng = np.random.default_rng(0)
    for _ in range(env.max_episode_steps):
        env.step(rng.uniform(-1, 1, 4))
    np.testing.assert_allclose(env.data.xpos[base], start, atol=1e-5)
