"""dm_control pixel wrappers (W1-W3, W6) under the suite's contract."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from suite_helpers import count_renders, interleaved_equals_alone, require, run_info

from sold_envs.protocol import EpisodeRecorder, RunWriter
from sold_envs.protocol.schema import read_run

require("dm_control", "dmc")

IDS = [
    ("SOLD/DMC-CartpoleBalance-v0", {}),
    ("SOLD/DMC-FingerSpin-v0", {}),
    ("SOLD/DMC-v0", {"domain": "walker", "task": "walk"}),
]


@pytest.mark.parametrize("env_id, kwargs", IDS)
def test_check_env_and_spaces(make, env_id, kwargs):
    env = make(env_id, render_mode="rgb_array", render_size=64, **kwargs)
    check_env(env.unwrapped)
    assert env.observation_space == gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
    dim = env.unwrapped._low.shape[0]
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (dim,), np.float32)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.uint8 and obs.std() > 5 and "success" not in info


def test_paper_tasks_settings(make):
    cartpole = make("SOLD/DMC-CartpoleBalance-v0").unwrapped
    finger = make("SOLD/DMC-FingerSpin-v0").unwrapped
    assert cartpole.spec.kwargs["camera"] == 0 and cartpole.action_repeat == 2
    assert cartpole.max_episode_steps == 500 and cartpole.horizon == 1000
    assert cartpole.metadata["render_fps"] == pytest.approx(50.0)  # cartpole controls at 100 Hz
    assert finger.metadata["render_fps"] == pytest.approx(25.0)  # finger at 50 Hz


def test_quadruped_uses_camera_2():
    from sold_envs.suites.dmc import DMCEnv

    env = DMCEnv(domain="quadruped", task="walk")  # constructed only: its reset needs numpy < 2.4
    assert env.camera == 2
    env.close()


def test_seeding(make):
    a, b = make("SOLD/DMC-FingerSpin-v0"), make("SOLD/DMC-FingerSpin-v0")
    actions = np.random.default_rng(1).uniform(-1, 1, size=(10, 2))
    runs = []
    for env in (a, b):
        frames = [env.reset(seed=7)[0]]
        frames += [env.step(action)[0] for action in actions]
        runs.append(frames)
    for x, y in zip(*runs, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a.reset(seed=8)[0], runs[0][0])


def test_one_render_per_agent_step_and_truncation(make, monkeypatch):
    env = make("SOLD/DMC-CartpoleBalance-v0")
    env.reset(seed=0)
    calls = count_renders(monkeypatch)
    flags = []
    for _ in range(500):
        _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        flags.append((terminated, truncated))
        assert 0.0 <= reward <= 2.0  # dm_control rewards in [0, 1] per control step, two per agent step
    assert calls[0] == 500
    assert flags[-1] == (False, True) and not any(t or u for t, u in flags[:-1])


def test_actions_rescaled_to_the_task_bounds(make):
    env = make("SOLD/DMC-v0", domain="cartpole", task="balance").unwrapped
    env.reset(seed=0)
    env._inner_step(np.array([1.0]))
    np.testing.assert_allclose(env._env.physics.data.ctrl, env._high)
    env._inner_step(np.array([-1.0]))
    np.testing.assert_allclose(env._env.physics.data.ctrl, env._low)


def test_interleaved_rendering(make):
    interleaved_equals_alone(make, IDS[:2])


def test_recorder_counts_simulator_steps_without_success(make, tmp_path):
    writer = RunWriter(tmp_path)
    writer.write_run_info(run_info("SOLD/DMC-CartpoleBalance-v0", 500))
    env = EpisodeRecorder(make("SOLD/DMC-CartpoleBalance-v0"), writer)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    (record,) = read_run(tmp_path).episodes
    assert record.env_steps == 1000 and record.length == 1000
    assert record.success_final is None and record.success_any is None


@pytest.mark.parametrize(
    "kwargs, message",
    [({}, "unknown dm_control task"), ({"domain": "cartpole", "task": "fly"}, "unknown dm_control task"),
     ({"domain": "cartpole", "task": "balance", "action_repeat": 3}, "divid"),
     ({"domain": "cartpole", "task": "balance", "camera": 9}, "camera")],
)  # fmt: skip
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gymnasium.make("SOLD/DMC-v0", **kwargs)


@pytest.mark.parametrize("env_id", ["SOLD/DMC-CartpoleBalance-v0", "SOLD/DMC-FingerSpin-v0"])
def test_paper_ids_are_train_ready(make, env_id):
    """gymnasium.make and a 500-agent-step random rollout, as a training loop would run it."""
    env = make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    returns, episode_return = [], 0.0
    for _ in range(500):
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        episode_return += reward
        if terminated or truncated:
            returns.append(episode_return)
            episode_return = 0.0
            env.reset()
    assert obs.shape == (64, 64, 3) and len(returns) == 1 and 0 <= returns[0] <= 1000
