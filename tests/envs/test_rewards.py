"""The paper's rewards and 5 cm success: hand-computed values, recomputed from info, action repeat."""

from __future__ import annotations

import math

import numpy as np
import pytest
from envs_helpers import BLOCK_IDS, REACH_IDS, TASK_IDS, rollout

from sold_envs.tasks import rewards


def test_constants_from_the_paper():
    assert (rewards.T1, rewards.T2, rewards.D_M) == (20.0, 10.0, 0.05)
    assert (rewards.GOAL_WEIGHT, rewards.GRIP_WEIGHT) == (0.9, 0.1)


def test_reach_reward_hand_computed():
    grip = np.array([1.0, 0.5, 0.5])
    terms = rewards.reach_terms(grip, grip + np.array([0.03, 0.04, 0.0]))  # 5 cm away
    assert terms == {"reach": pytest.approx(math.exp(-1.0), abs=1e-15)}  # exp(-20 * 0.05) = 0.367879...
    assert rewards.reach_terms(grip, grip)["reach"] == 1.0


def test_manipulate_reward_hand_computed():
    grip, block, goal = np.zeros(3), np.array([0.1, 0.0, 0.0]), np.array([0.1, 0.0, 0.2])
    terms = rewards.manipulate_terms(grip, block, goal)
    assert terms["goal"] == pytest.approx(0.9 * math.exp(-4.0), abs=1e-15)  # 0.9 e^{-20 * 0.2} = 0.016484...
    assert terms["grip"] == pytest.approx(0.1 * math.exp(-1.0), abs=1e-15)  # 0.1 e^{-10 * 0.1} = 0.036788...
    assert sum(terms.values()) == pytest.approx(0.0532720, abs=1e-7)  # 0.016484 + 0.036788


def test_success_flips_exactly_at_5cm():
    origin = np.zeros(3)
    assert rewards.is_success(origin, np.array([0.05 - 1e-12, 0.0, 0.0]))
    assert not rewards.is_success(origin, np.array([0.05, 0.0, 0.0]))  # strict <
    assert not rewards.is_success(origin, np.array([0.03, 0.04, 1e-9]))
    assert rewards.sparse_terms(True) == {"sparse": 0.0} and rewards.sparse_terms(False) == {"sparse": -1.0}


def _paper_reward(env_id: str, info: dict) -> float:
    if env_id in REACH_IDS:
        return math.exp(-20 * np.linalg.norm(info["grip_pos"] - info["target_pos"]))
    return 0.9 * math.exp(-20 * np.linalg.norm(info["target_pos"] - info["goal_pos"])) + 0.1 * math.exp(
        -10 * np.linalg.norm(info["grip_pos"] - info["target_pos"])
    )


def _paper_success(env_id: str, info: dict) -> bool:
    position = info["grip_pos"] if env_id in REACH_IDS else info["target_pos"]
    return bool(np.linalg.norm(position - info["goal_pos"]) < 0.05)


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_reward_recomputed_from_info(make_env, env_id):
    env = make_env(env_id, action_repeat=1, fast_render=True)
    actions = np.random.default_rng(1).uniform(-1, 1, size=(env.max_episode_steps, 4))
    for _, reward, info in rollout(env, actions, seed=11)[1:]:
        assert reward == pytest.approx(_paper_reward(env_id, info), abs=1e-12)
        assert reward == sum(info["reward_terms"].values())
        assert 0.0 <= reward <= 1.0
        assert info["success"] == _paper_success(env_id, info)


@pytest.mark.parametrize("env_id", ["SOLD/ReachSpecific-v0", "SOLD/PickDistinct-v0"])
def test_action_repeat_sums_rewards_and_reports_the_last_step(make_env, env_id):
    """Repeat 2 equals two raw steps with the same action: summed reward and terms, last step's info."""
    raw, repeated = make_env(env_id, action_repeat=1, fast_render=True), make_env(env_id, fast_render=True)
    actions = np.random.default_rng(2).uniform(-1, 1, size=(repeated.max_episode_steps, 4))
    fine = rollout(raw, np.repeat(actions, 2, axis=0), seed=5)
    coarse = rollout(repeated, actions, seed=5)
    assert len(fine) == 2 * len(coarse) - 1
    for t, (obs, reward, info) in enumerate(coarse[1:], start=1):
        (_, r1, i1), (obs2, r2, i2) = fine[2 * t - 1], fine[2 * t]
        assert reward == sum(info["reward_terms"].values())
        assert reward == pytest.approx(r1 + r2, abs=1e-12)
        for name, value in info["reward_terms"].items():
            assert value == pytest.approx(i1["reward_terms"][name] + i2["reward_terms"][name], abs=1e-12)
        assert info["success"] == i2["success"]
        np.testing.assert_array_equal(info["target_pos"], i2["target_pos"])
        np.testing.assert_array_equal(obs, obs2)  # the observation is rendered after the last repeat
        assert 0.0 <= reward <= 2.0


@pytest.mark.parametrize("env_id", BLOCK_IDS)
def test_manipulation_terms(make_env, env_id):
    env = make_env(env_id, fast_render=True)
    _, info = env.reset(seed=0)
    assert set(info["reward_terms"]) == {"goal", "grip"}
    assert 0 < info["reward_terms"]["grip"] <= 0.1 and 0 < info["reward_terms"]["goal"] <= 0.9
    assert not info["success"]  # goals start >= 10.36 cm from every block (envs.md §3.1)


@pytest.mark.parametrize("offset, expected", [(-1e-9, True), (0.0, False), (1e-9, False)])
def test_success_flips_at_5cm_in_the_env(make_env, offset, expected):
    """Put the Reach target 5 cm (+- 1 nm) from where the gripper will be after one step."""
    env = make_env("SOLD/ReachSpecific-v0", fast_render=True)
    action = np.array([0.3, -0.2, 0.1, 0.0])
    env.reset(seed=4)
    grip = env.step(action)[4]["grip_pos"]  # the arm's motion does not depend on the (visual) sphere
    env.reset(seed=4)
    env.model.site_pos[env.ids.object_sites[0]] = grip + np.array([0.0, 0.0, 0.05 + offset])
    info = env.step(action)[4]
    np.testing.assert_array_equal(info["grip_pos"], grip)
    assert np.linalg.norm(info["target_pos"] - info["grip_pos"]) == pytest.approx(0.05 + offset, abs=1e-15)
    assert info["success"] is expected
