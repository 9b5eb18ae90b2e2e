"""Gymnasium contract: check_env, truthful spaces, episode lengths, info schema, clear errors, strict inputs,
locked identities, render conventions, copies."""

from __future__ import annotations

import copy
import inspect
import pickle
import re

import gymnasium
import numpy as np
import pytest
from envs_helpers import BLOCK_IDS, PICK_IDS, REACH_IDS, TASK_IDS, active
from gymnasium.utils.env_checker import check_env

from sold_envs.core.rendering import Renderer
from sold_envs.core.validation import LockedKwargError, ResetNeeded
from sold_envs.registration import EnvFactory
from sold_envs.tasks.manipulate import PushEnv
from sold_envs.tasks.reach import ReachEnv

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
        (np.array(["0.1", "0", "0", "0"]), "numeric"),
        (["0.1", "0", "0", "0"], "numeric"),
        (np.array([True, False, True, False]), "numeric"),
        ([True, False, True, False], "numeric"),
        (np.array([0.1 + 0.5j, 0, 0, 0]), "numeric"),
        (np.array([0.1, 0, 0, 0], dtype=object), "numeric"),
    ],
)
def test_bad_actions_are_refused(make_env, action, message):
    env = make_env("SOLD/PushSpecific-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


@pytest.mark.parametrize(
    "action", [np.array([1, 0, -1, 0]), np.array([1, 0, -1, 0], np.int8), np.array([1.0, 0, -1, 0], np.float16)]
)
def test_real_numeric_actions_of_any_width_are_accepted(make_env, action):
    env = make_env("SOLD/ReachSpecific-v0", fast_render=True)
    env.reset(seed=0)
    moved = env.step(action)[4]["grip_pos"]
    env.reset(seed=0)
    np.testing.assert_array_equal(env.step(action.astype(np.float32))[4]["grip_pos"], moved)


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
        ("SOLD/PushSpecific-v0", {"render_mode": "human"}, "'human' is not supported"),
        ("SOLD/PushSpecific-v0", {"render_size": (64, 64, 3)}, "render_size"),
        ("SOLD/PushSpecific-v0", {"render_size": 8}, "render_size"),
        ("SOLD/PushSpecific-v0", {"target": "bluest"}, "target"),
        ("SOLD/PushDistinct-v0", {"distinct_distractor_colors": False}, "Specific tasks only"),
        ("SOLD/PushSpecific-v0", {"exact_air_probability": True}, "Pick tasks only"),
    ],
)
def test_bad_kwargs_are_refused(env_id, kwargs, message):
    with pytest.raises(ValueError, match=message):
        gymnasium.make(env_id, **kwargs)


def test_human_render_mode_is_refused_at_make():
    """Not at the first reset: Gymnasium's HumanRendering fallback (which needs pygame) is not applied."""
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        gymnasium.make("SOLD/ReachSpecific-v0", render_mode="human")
    with pytest.raises(ValueError, match="'human' is not supported"):
        ReachEnv(render_mode="human")


@pytest.mark.parametrize(
    "env_id, kwargs, points_to",
    [
        ("SOLD/ReachSpecific-v0", {"target": "distinct"}, "Use SOLD/ReachDistinct-v0"),
        ("SOLD/PushDistinct-v0", {"target": "specific"}, "Use SOLD/PushSpecific-v0"),
        ("SOLD/PickDistinct-v0", {"family": "push"}, "Use SOLD/PushDistinct-v0"),
        ("SOLD/PickSpecific-v0", {"family": "reach", "target": "distinct_groups"}, "Use SOLD/ReachDistinctGroups-v0"),
        ("SOLD/PushSpecific-v0", {"target": "specific_relative"}, "PushEnv(target='specific_relative')"),
        ("SOLD/ReachSpecific-v0", {"family": "throw"}, "sold-envs list"),
    ],
)
def test_identity_kwargs_are_locked(env_id, kwargs, points_to):
    """A registered id's family and target rule cannot be overridden: results keyed by id stay right."""
    with pytest.raises(LockedKwargError, match=re.escape(points_to)) as error:
        gymnasium.make(env_id, **kwargs)
    assert env_id in str(error.value) and "mislabelled" in str(error.value)


def test_identity_kwargs_with_their_own_values_are_accepted(make_env):
    env = make_env("SOLD/ReachSpecific-v0", target="specific", family="reach")
    assert env.task_name == "reach-specific" and env.spec.id == "SOLD/ReachSpecific-v0"
    # The family classes themselves build any target rule (the generic constructor).
    push_relative = PushEnv(target="specific_relative")
    assert push_relative.task_name == "push-specific_relative"
    push_relative.close()


def test_registration_keeps_the_kwargs_and_the_signature():
    spec = gymnasium.spec("SOLD/PushSpecific-v0")
    assert spec.kwargs == {"target": "specific"}
    assert isinstance(spec.entry_point, EnvFactory) and spec.entry_point.env_class is PushEnv
    assert inspect.signature(spec.entry_point).parameters["action_repeat"].default == 2


@pytest.mark.parametrize("flag", ["fast_render", "pixels", "distinct_distractor_colors", "exact_air_probability"])
@pytest.mark.parametrize("value", ["no", "False", 0, 1, None, np.float64(1.0)])
def test_flags_accept_only_bools(flag, value):
    with pytest.raises(ValueError, match=f"{flag} must be True or False"):
        gymnasium.make("SOLD/PickSpecific-v0", **{flag: value})


def test_numpy_bools_are_bools(make_env):
    env = make_env("SOLD/PickSpecific-v0", fast_render=np.bool_(True), exact_air_probability=np.True_)
    assert env.exact_air_probability is True and env._obs_key[3] is True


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


def test_render_without_a_render_mode_warns(make_env):
    """Gymnasium's convention (its classic-control envs): a warning and None."""
    env = make_env("SOLD/ReachSpecific-v0")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render mode"):
        assert env.render() is None


def test_deepcopy_gives_an_independent_env(make_env):
    env = make_env("SOLD/PushDistinct-v0", wrapped=True, render_mode="rgb_array", render_size=32)
    env.reset(seed=4)
    env.step(np.full(4, 0.3))
    env.render()
    copy_ = copy.deepcopy(env)  # renderers are not copied: the copy builds its own
    try:
        assert copy_.unwrapped._renderers == {} and copy_.unwrapped.model is not env.unwrapped.model
        for _ in range(3):
            a, b = env.step(np.full(4, -0.4)), copy_.step(np.full(4, -0.4))
            np.testing.assert_array_equal(a[0], b[0])
            assert a[1] == b[1]
        np.testing.assert_array_equal(env.render(), copy_.render())
        assert copy_.unwrapped.elapsed_sim_steps == env.unwrapped.elapsed_sim_steps == 8
    finally:
        copy_.close()


def test_renderer_refuses_copies_and_survives_partial_construction(make_env):
    env = make_env("SOLD/ReachSpecific-v0")
    env.reset(seed=0)
    (renderer,) = env._renderers.values()
    for copier in (copy.deepcopy, copy.copy, pickle.dumps):
        with pytest.raises(TypeError, match="GL context"):
            copier(renderer)
    partial = Renderer.__new__(Renderer)  # what a failed copy or constructor leaves for the collector
    partial.close()
    partial.__del__()
    with pytest.raises(ValueError, match="unknown camera"):
        Renderer(env.model, 16, 16, "nowhere")  # fails before any GL resource exists


@pytest.mark.parametrize("env_id", ["SOLD/PushDistinct-v0", "SOLD/ReachDistinctGroups-v0"])
def test_pixels_false_renders_no_observation_and_changes_nothing_else(make_env, env_id):
    """``pixels=False``: empty (0,) observations inside the observation space, and the same episode as with
    pixels (rewards, info, truncation) for the same seed and actions; render() and segmentation still work."""
    blind = make_env(env_id, pixels=False, render_mode="rgb_array", render_size=32)
    seeing = make_env(env_id)
    assert blind.observation_space.shape == (0,) and seeing.observation_space.shape == (64, 64, 3)
    actions = np.random.default_rng(0).uniform(-1, 1, (blind.max_episode_steps, 4)).astype(np.float32)
    (obs, info), (frame, reference) = blind.reset(seed=11), seeing.reset(seed=11)
    assert obs.shape == (0,) and obs.dtype == np.uint8 and blind.observation_space.contains(obs)
    assert frame.shape == (64, 64, 3)
    for action in actions:
        obs, reward, terminated, truncated, info = blind.step(action)
        frame, expected, *ends, reference = seeing.step(action)
        assert obs.shape == (0,) and reward == expected and [terminated, truncated] == ends
        assert info.keys() == reference.keys()
        for key, value in info.items():
            np.testing.assert_array_equal(value, reference[key], err_msg=key)
    assert truncated
    assert blind.render().shape == (32, 32, 3)
    np.testing.assert_array_equal(blind.render_segmentation(), seeing.render_segmentation())
    np.testing.assert_array_equal(blind.project(info["grip_pos"]), seeing.project(reference["grip_pos"]))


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
