"""dm_control pixel wrappers (W1-W3, W6) under the suite's contract."""

from __future__ import annotations

import re
import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from suite_helpers import count_renders, interleaved_equals_alone, require, run_info

from sold_envs.core.validation import LockedKwargError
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


def test_quadruped_uses_camera_2_and_runs_under_the_pinned_numpy(make):
    env = make("SOLD/DMC-v0", domain="quadruped", task="walk")
    assert env.unwrapped.camera == 2
    obs, _ = env.reset(seed=0)  # dm-control 1.0.28 calls np.in1d here, which NumPy 2.4 removed
    obs2, reward, *_ = env.step(env.action_space.sample())
    assert obs.std() > 5 and not np.array_equal(obs, obs2) and np.isfinite(reward)
    # The shim is narrow: only dm_control's quadruped module sees in1d; NumPy itself is unchanged.
    from dm_control.suite import quadruped

    np.testing.assert_array_equal(quadruped.np.in1d([[1, 2], [3, 4]], [2, 4]), [False, True, False, True])
    assert hasattr(np, "in1d") == (np.lib.NumpyVersion(np.__version__) < "2.4.0")


def _one_task_per_domain() -> list[tuple[str, str]]:
    from dm_control import suite

    first: dict[str, str] = {}
    for domain, task in suite.ALL_TASKS:
        first.setdefault(domain, task)
    return sorted(first.items())


@pytest.mark.parametrize("domain, task", _one_task_per_domain())
def test_every_domain_resets_and_steps(make, domain, task):
    """Every domain SOLD/DMC-v0 accepts (one task each), through gymnasium.make with the default settings."""
    env = make("SOLD/DMC-v0", domain=domain, task=task)
    obs, info = env.reset(seed=0)
    assert obs.shape == (64, 64, 3) and obs.std() > 5 and np.isfinite(info["state"]).all()
    env.action_space.seed(0)
    for _ in range(2):
        obs, reward, _, truncated, info = env.step(env.action_space.sample())
        assert obs.shape == (64, 64, 3) and np.isfinite(reward) and not truncated
    assert env.unwrapped.elapsed_sim_steps == 4


@pytest.mark.parametrize(
    "env_id, kwargs, generic",
    [
        ("SOLD/DMC-CartpoleBalance-v0", {"domain": "finger", "task": "spin"}, "domain='finger', task='spin'"),
        ("SOLD/DMC-CartpoleBalance-v0", {"task": "swingup"}, "domain='cartpole', task='swingup'"),
        ("SOLD/DMC-FingerSpin-v0", {"domain": "walker"}, "domain='walker', task='spin'"),
    ],
)
def test_named_ids_lock_domain_and_task(env_id, kwargs, generic):
    with pytest.raises(LockedKwargError, match=re.escape(f"gymnasium.make('SOLD/DMC-v0', {generic})")):
        gymnasium.make(env_id, **kwargs)


def test_named_ids_accept_their_own_domain_and_task(make):
    env = make("SOLD/DMC-CartpoleBalance-v0", domain="cartpole", task="balance")
    assert (env.unwrapped.domain, env.unwrapped.task) == ("cartpole", "balance")


def test_render_size_height_width_and_render_conventions(make):
    env = make("SOLD/DMC-CartpoleBalance-v0", render_mode="rgb_array", render_size=(48, 80))
    env.reset(seed=0)
    assert env.render().shape == (48, 80, 3)
    plain = make("SOLD/DMC-CartpoleBalance-v0")
    plain.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render mode"):
        assert plain.render() is None
    with pytest.raises(ValueError, match="'human' is not supported"):
        gymnasium.make("SOLD/DMC-FingerSpin-v0", render_mode="human")


@pytest.mark.parametrize("action", [np.array([True, False]), np.array([0.5 + 1j, 0]), ["0.5", "0"]])
def test_non_real_actions_are_refused(make, action):
    env = make("SOLD/DMC-FingerSpin-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="real numeric"):
        env.step(action)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sold_envs", *args], capture_output=True, text=True, timeout=600, check=False
    )


def test_cli_play_shows_success_as_na():
    result = _cli("play", "SOLD/DMC-CartpoleBalance-v0", "--episodes", "1", "--seed", "2")
    assert result.returncode == 0, result.stderr[-2000:]
    out = result.stdout
    assert "policy: random" in out  # dm_control has no scripted policy
    assert "seed 2: return" in out and "success n/a, 500 agent steps" in out and "success rate n/a" in out


def test_cli_errors_for_dmc_ids():
    result = _cli("play", "SOLD/DMC-CartpoleBalance-v0", "--policy", "scripted")
    assert result.returncode == 2 and "--policy random" in result.stderr
    result = _cli("play", "SOLD/DMC-v0")
    assert result.returncode == 2 and "--env-kwargs" in result.stderr and "Traceback" not in result.stderr


def test_cli_gallery_of_dmc_ids(tmp_path):
    import imageio.v3 as iio

    path = tmp_path / "dmc.png"
    result = _cli("gallery", "--out", str(path), "--size", "64", "--ids", "SOLD/DMC-CartpoleBalance-v0",
                  "SOLD/DMC-v0", "--env-kwargs", '{"domain": "cartpole", "task": "swingup"}')  # fmt: skip
    assert result.returncode == 2 and "SOLD/DMC-CartpoleBalance-v0" in result.stderr  # kwargs apply to every id
    result = _cli("gallery", "--out", str(path), "--size", "64", "--ids", "SOLD/DMC-CartpoleBalance-v0",
                  "SOLD/DMC-FingerSpin-v0")  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
    assert iio.imread(path).shape[1] == 2 * 64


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
