"""Gymnasium contract: check_env, truthful spaces, episode lengths, info schema, clear errors."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from envs_helpers import BLOCK_IDS, PICK_IDS, REACH_IDS, TASK_IDS, active
from gymnasium.utils.env_checker import check_env

from sold_envs.core.validation import ResetNeeded

INFO_KEYS = {
    "success",
    "reward_terms",
    "grip_pos",
    "object_pos",
    "target_index",
    "target_pos",
    "goal_pos",
    "object_color_idx",
    "object_rgb",
    "num_distractors",
}


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_check_env(make_env, env_id):
    env = make_env(env_id, render_mode="rgb_array", render_size=64)
    check_env(env, skip_render_check=False)


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_spaces_are_truthful(make_env, env_id):
    env = make_env(env_id)
    assert env.observation_space == gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.uint8 and obs.shape == (64, 64, 3) and obs.flags.c_contiguous
    obs2, *_ = env.step(env.action_space.sample())
    assert obs2.dtype == np.uint8 and obs2.shape == (64, 64, 3)
    assert not np.shares_memory(obs, obs2)
    assert obs.std() > 10  # a real frame, not a blank buffer


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_info_schema(make_env, env_id):
    env = make_env(env_id)
    _, info = env.reset(seed=3)
    _, reward, _, _, step_info = env.step(np.zeros(4, np.float32))
    for i in (info, step_info):
        assert INFO_KEYS <= set(i)
        n = i["num_objects"]
        assert n == i["num_distractors"] + 1
        assert isinstance(i["success"], bool)
        # Fixed shapes (5 rows, active objects first) so that vector envs can stack infos.
        assert (
            i["object_pos"].shape == (5, 3) and i["object_color_idx"].shape == (5,) and i["object_rgb"].shape == (5, 3)
        )
        assert np.all(np.isinf(i["object_pos"][n:])) and np.all(i["object_color_idx"][n:] == -1)
        assert np.isfinite(active(i, "object_pos")).all() and np.all(active(i, "object_color_idx") >= 0)
        rgb = active(i, "object_rgb")
        assert np.all((0 <= rgb) & (rgb <= 1))
        assert i["target_index"] == 0
        np.testing.assert_array_equal(i["target_pos"], i["object_pos"][0])
        assert ("delta_e_to_red" in i) == ("Relative" in env_id)
        assert ("goal_in_air" in i) == (env_id in PICK_IDS)
        if env_id in REACH_IDS:
            np.testing.assert_array_equal(i["goal_pos"], i["target_pos"])
    assert isinstance(reward, float)


@pytest.mark.parametrize(("env_id", "agent_steps"), [("SOLD/ReachDistinct-v0", 25), ("SOLD/PushSpecific-v0", 50)])
@pytest.mark.parametrize("repeat", [1, 2])
def test_episode_length_and_truncation_only(make_env, env_id, agent_steps, repeat):
    env = make_env(env_id, action_repeat=repeat, fast_render=True)
    env.reset(seed=0)
    expected = agent_steps * 2 // repeat
    assert env.max_episode_steps == expected
    assert env.metadata["render_fps"] == pytest.approx(25 / repeat)
    flags = []
    for _ in range(expected):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        flags.append((terminated, truncated))
    assert flags == [(False, False)] * (expected - 1) + [(False, True)]
    with pytest.raises(ResetNeeded, match="call reset"):
        env.step(env.action_space.sample())
    env.reset(seed=1)
    env.step(env.action_space.sample())  # fine again after reset


def test_step_before_reset_is_refused(make_env):
    env = make_env("SOLD/ReachSpecific-v0")
    with pytest.raises(ResetNeeded, match="before step"):
        env.step(np.zeros(4))


@pytest.mark.parametrize(
    "action, message",
    [
        (np.zeros(3), "shape"),
        (np.zeros((1, 4)), "shape"),
        (np.array([0.0, np.nan, 0.0, 0.0]), "finite"),
        (np.array([np.inf, 0.0, 0.0, 0.0]), "finite"),
        ("left", "numeric"),
    ],
)
def test_bad_actions_are_refused(make_env, action, message):
    env = make_env("SOLD/PushSpecific-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_out_of_range_actions_are_clipped(make_env):
    env = make_env("SOLD/ReachSpecific-v0")
    env.reset(seed=0)
    _, _, _, _, big = env.step(np.array([5.0, -5.0, 5.0, 9.0]))
    env.reset(seed=0)
    _, _, _, _, unit = env.step(np.array([1.0, -1.0, 1.0, 1.0]))
    np.testing.assert_array_equal(big["grip_pos"], unit["grip_pos"])


@pytest.mark.parametrize(
    "env_id, kwargs, message",
    [
        ("SOLD/ReachSpecific-v0", {"num_distractors": 5}, "outside the range"),
        ("SOLD/ReachSpecific-v0", {"num_distractors": -1}, "outside the range"),
        ("SOLD/ReachDistinct-v0", {"num_distractors": 1}, "outside the range"),
        ("SOLD/ReachDistinctGroups-v0", {"num_distractors": 3}, "outside the range"),
        ("SOLD/PushSpecific-v0", {"num_distractors": (3, 1)}, "min <= max"),
        ("SOLD/PushSpecific-v0", {"num_distractors": 2.5}, "int"),
        ("SOLD/PushSpecific-v0", {"camera": "nowhere"}, "camera must be one of"),
        ("SOLD/PushSpecific-v0", {"image_size": 8}, "image_size"),
        ("SOLD/PushSpecific-v0", {"action_repeat": 3}, "divid"),
        ("SOLD/PushSpecific-v0", {"action_repeat": 0}, "positive"),
        ("SOLD/PushSpecific-v0", {"reward_type": "shaped"}, "reward_type"),
        ("SOLD/PushSpecific-v0", {"render_mode": "rgb"}, "render_mode"),
        ("SOLD/PushSpecific-v0", {"target": "bluest"}, "target"),
        ("SOLD/PushDistinct-v0", {"distinct_distractor_colors": False}, "Specific tasks only"),
        ("SOLD/PushSpecific-v0", {"exact_air_probability": True}, "Pick tasks only"),
    ],
)
def test_bad_kwargs_are_refused(env_id, kwargs, message):
    with pytest.raises(ValueError, match=message):
        gymnasium.make(env_id, **kwargs)


def test_bad_reset_options_are_refused(make_env):
    env = make_env("SOLD/ReachDistinct-v0")
    with pytest.raises(ValueError, match="outside the range"):
        env.reset(seed=0, options={"num_distractors": 0})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(seed=0, options={"distractors": 2})


@pytest.mark.parametrize("env_id", ["SOLD/PickSpecific-v0", "SOLD/ReachDistinctGroups-v0"])
def test_render_modes_and_sizes(make_env, env_id):
    env = make_env(env_id, render_mode="rgb_array", render_size=(96, 128), image_size=48, camera="topview")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (48, 48, 3)
    frame = env.render()
    assert frame.shape == (96, 128, 3) and frame.dtype == np.uint8
    assert make_env(env_id).render() is None  # no render_mode: nothing to render


def test_fast_render_differs_only_at_edges(make_env):
    sharp = make_env("SOLD/PushDistinct-v0", fast_render=True)
    smooth = make_env("SOLD/PushDistinct-v0")
    a, _ = sharp.reset(seed=5)
    b, _ = smooth.reset(seed=5)
    diff = np.abs(a.astype(int) - b.astype(int)).max(axis=2)
    assert 0 < (diff > 0).mean() < 0.3  # MSAA changes edge pixels, not the picture
    assert np.abs(a.astype(float).mean() - b.astype(float).mean()) < 3


@pytest.mark.parametrize("env_id", BLOCK_IDS[:1] + REACH_IDS[:1])
def test_sparse_reward(make_env, env_id):
    env = make_env(env_id, reward_type="sparse", fast_render=True)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(4))
    assert reward == sum(info["reward_terms"].values()) == (0.0 if info["success"] else -2.0)
    assert isinstance(reward, float)
