"""Contract of the TD-MPC2 adapter (baselines.md §3.5.1), stated without TD-MPC2 itself.

The protocol TD-MPC2's trainer speaks (§3.1): ``reset()`` without arguments returns the observation only;
``step(a)`` returns ``(obs, reward, done, info)`` with a float reward and float ``info['success']``;
``info['terminated']`` is False unless the env terminated; observations are 3 stacked CHW uint8 frames,
newest last; ``max_episode_steps`` in agent steps. On top, our protocol (B4): simulator steps counted
with the env's own action repeat, evaluation episodes kept out of the training records.
"""

import json

import gymnasium
import numpy as np
import pytest

from baselines.tdmpc2.adapter import TaskConfigError, TdMpc2Env, make_env, parse_task
from sold_envs.protocol import RunWriter, eval_episode_seed, eval_index

REACH = "SOLD/ReachSpecific-v0"  # 25 agent steps = 50 simulator steps per episode (E6)


def cfg(task=f"ours-{REACH}", seed=0, obs="rgb"):
    return {"task": task, "obs": obs, "seed": seed}


def adapter(writer=None, **kwargs) -> TdMpc2Env:
    return make_env(cfg(**kwargs), writer=writer, fast_render=True)


def raw(seed=None):
    """The bare env; with ``seed``, reset once and return (env, first frame)."""
    env = gymnasium.make(REACH, fast_render=True)
    return env if seed is None else (env, env.reset(seed=seed)[0])


def chw(frame):
    return frame.transpose(2, 0, 1)


def test_unknown_tasks_raise_value_error_so_the_upstream_chain_moves_on():
    for task in ("dog-run", "mt30", REACH, "SOLD-ReachSpecific-v0"):
        with pytest.raises(ValueError):
            make_env(cfg(task=task))
    # an ours-* task with settings we cannot serve must not look like "not my task"
    with pytest.raises(TaskConfigError) as error:
        make_env(cfg(obs="state"))
    assert not isinstance(error.value, ValueError)


def test_task_spellings():
    assert parse_task(f"ours-{REACH}") == REACH
    assert parse_task("ours-SOLD-ReachSpecific-v0") == REACH  # path-safe spelling, mapped back
    assert parse_task("ours-CartPole-v1") == "CartPole-v1"  # a registered id without namespace stays as is
    assert parse_task("walker-walk") is None
    with pytest.raises(gymnasium.error.Error):  # an unknown ours-* id: gymnasium's own error, not a ValueError
        make_env(cfg(task="ours-SOLD/NoSuchTask-v0"))


def test_spaces_horizon_and_action_repeat():
    env = adapter()
    assert env.observation_space == gymnasium.spaces.Box(0, 255, (9, 64, 64), np.uint8)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert env.max_episode_steps == 25  # agent steps
    assert env.env_action_repeat == 2  # inside the env; the adapter does one env step per agent step
    push = make_env(cfg(task="ours-SOLD/PushSpecific-v0"), fast_render=True)
    assert push.max_episode_steps == 50


def test_reset_returns_obs_only_seeded_once_with_the_first_frame_repeated():
    env = adapter(seed=3)
    obs = env.reset()
    assert isinstance(obs, np.ndarray) and obs.shape == (9, 64, 64) and obs.dtype == np.uint8
    _, first = raw(seed=3)  # the run seed reaches the env on the first reset
    for k in range(3):
        np.testing.assert_array_equal(obs[3 * k : 3 * k + 3], chw(first))
    with pytest.raises(TypeError):
        env.reset(seed=1)  # upstream calls reset() without arguments; the adapter takes none
    second = env.reset()  # later resets continue the env's random stream instead of reseeding
    assert not np.array_equal(second, obs)
    assert np.array_equal(adapter(seed=3).reset(), obs) and not np.array_equal(adapter(seed=4).reset(), obs)


def test_step_protocol_and_frame_order_newest_last():
    env = adapter(seed=0)
    twin, previous = raw(seed=0)
    obs = env.reset()
    rng = np.random.default_rng(0)
    for t in range(4):
        action = rng.uniform(-1, 1, 4).astype(np.float32)
        result = env.step(action)
        assert len(result) == 4
        new_obs, reward, done, info = result
        frame = twin.step(action)[0]
        assert type(reward) is float and type(info["success"]) is float
        assert info["terminated"] is False and done is False
        np.testing.assert_array_equal(new_obs[6:9], chw(frame))  # newest last
        np.testing.assert_array_equal(new_obs[3:6], chw(previous))
        np.testing.assert_array_equal(new_obs[0:6], obs[3:9])  # the stack shifts by one frame
        assert t == 0 or not np.array_equal(frame, previous)  # the frames differ, so the order is tested
        obs, previous = new_obs, frame


def test_episodes_end_at_the_horizon_by_truncation_and_count_simulator_steps(tmp_path):
    env = adapter(writer=RunWriter(tmp_path))
    for _ in range(2):
        env.reset()
        dones = [env.step(np.zeros(4))[2:] for _ in range(25)]
        assert [d for d, _ in dones] == [False] * 24 + [True]
        assert all(info["terminated"] is False for _, info in dones)
    lines = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert [line["env_steps"] for line in lines] == [50, 100]  # agent steps x the env's repeat of 2
    assert [line["length"] for line in lines] == [50, 50]
    assert all(isinstance(line["success_final"], bool) for line in lines)
    assert env.train_env_steps == 100


def test_evaluation_episodes_are_kept_out_of_training(tmp_path):
    env = adapter(writer=RunWriter(tmp_path), seed=5)
    plain = adapter(seed=5)  # the same training stream, never evaluated
    for k in range(2):
        index = eval_index(3_000 * k)  # the launcher numbers evaluations by their steps (sold_envs.protocol)
        with env.evaluating(index) as episodes:
            for i in range(2):
                obs = env.reset()
                _, first = raw(seed=eval_episode_seed(index, i))  # the protocol's shared evaluation seeds
                np.testing.assert_array_equal(obs[6:9], chw(first))
                done = False
                while not done:
                    done = env.step(np.ones(4))[2]
        assert [e.length for e in episodes] == [25, 25]
        assert all(isinstance(e.success_final, bool) and isinstance(e.success_any, bool) for e in episodes)
        assert env.train_env_steps == 50 * k  # evaluation steps are not training steps
        np.testing.assert_array_equal(env.reset(), plain.reset())  # the training stream is untouched
        for _ in range(25):
            env.step(np.zeros(4)), plain.step(np.zeros(4))
    assert len((tmp_path / "episodes.jsonl").read_text().splitlines()) == 2  # training episodes only
    env.reset()
    with pytest.raises(RuntimeError, match="training episode"):
        with env.evaluating(2):
            pass


def test_the_final_evaluation_may_follow_an_unfinished_training_episode(tmp_path):
    """Upstream's loop ends one agent step into a new episode; the final evaluation comes after it."""
    env = adapter(writer=RunWriter(tmp_path), seed=5)
    env.reset()
    for _ in range(25):
        env.step(np.zeros(4))
    env.reset()
    env.step(np.zeros(4))  # the (steps + 1)-th agent step opens an episode that never ends
    index = eval_index(1_000_000)
    assert index == 334  # the paper's budget: one past the 999,000-step evaluation (333)
    with env.evaluating(index, final=True) as episodes:
        obs = env.reset()
        np.testing.assert_array_equal(obs[6:9], chw(raw(seed=eval_episode_seed(334, 0))[1]))
        while not env.step(np.ones(4))[2]:
            pass
    assert len(episodes) == 1 and env.train_env_steps == 52
    assert len((tmp_path / "episodes.jsonl").read_text().splitlines()) == 1  # the unfinished one is not written


class NoSuccessImages(gymnasium.Env):
    """A 3-step image env without a success signal (DMC-like), action repeat 2."""

    action_repeat, max_episode_steps = 2, 3

    def __init__(self, dtype=np.uint8):
        self.observation_space = gymnasium.spaces.Box(0, 255, (8, 8, 3), dtype)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros((8, 8, 3), np.uint8), {}

    def step(self, action):
        self.t, self.action = self.t + 1, action
        return np.full((8, 8, 3), self.t, np.uint8), 1.0, False, self.t >= 3, {}


def test_envs_without_success_and_non_uint8_images():
    env = TdMpc2Env(NoSuccessImages(), seed=0, make_eval_env=NoSuccessImages)
    assert env.observation_space.shape == (9, 8, 8)
    env.reset()
    assert env.step(np.zeros(2))[3]["success"] == 0.0
    env.step(np.zeros(2)), env.step(np.zeros(2))
    assert env.recorder.last_record.success_final is None and env.recorder.last_record.length == 6
    with env.evaluating(0) as episodes:
        env.reset()
        for _ in range(3):
            env.step(np.zeros(2))
    assert episodes[0].success_final is None and episodes[0].return_ == 3.0
    with pytest.raises(TaskConfigError, match="uint8"):
        TdMpc2Env(NoSuccessImages(dtype=np.float32), seed=0)


def test_actions_reach_the_env_clipped_to_the_box_as_float32():
    env = TdMpc2Env(NoSuccessImages(), seed=0)
    env.reset()
    env.step(np.array([5.0, -0.25]))  # float64, out of range
    got = env.unwrapped.action
    assert got.dtype == np.float32 and got.tolist() == [1.0, -0.25]
