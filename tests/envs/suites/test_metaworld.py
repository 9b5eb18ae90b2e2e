"""Meta-World pixel wrappers (W1-W6) under the suite's contract."""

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

require("metaworld", "metaworld")

IDS = [("SOLD/MW-ButtonPress-v0", {}), ("SOLD/MW-Hammer-v0", {}), ("SOLD/MW-v0", {"task": "drawer-open-v3"})]


@pytest.mark.parametrize("env_id, kwargs", IDS)
def test_check_env_and_spaces(make, env_id, kwargs):
    env = make(env_id, render_mode="rgb_array", render_size=64, **kwargs)
    check_env(env.unwrapped)
    assert env.observation_space == gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32)
    _, info = env.reset(seed=0)
    _, _, _, _, step_info = env.step(env.action_space.sample())
    assert type(info["success"]) is bool and type(step_info["success"]) is bool
    assert step_info["state"].shape == (39,)


def test_registered_settings(make):
    env = make("SOLD/MW-ButtonPress-v0").unwrapped
    assert env.spec.kwargs == {"task": "button-press-v3", "action_repeat": 2, "image_size": 64,
                               "camera": "corner4", "flip": True, "render_quality": "fast"}  # fmt: skip
    assert env.max_episode_steps == 250 and env.metadata["render_fps"] == pytest.approx(40.0)


def test_seeding_pins_the_task_variation(make):
    a, b = make("SOLD/MW-Hammer-v0"), make("SOLD/MW-Hammer-v0")
    actions = np.random.default_rng(0).uniform(-1, 1, size=(8, 4))
    runs = []
    for env in (a, b):
        obs, info = env.reset(seed=11)
        frames, variations = [obs], [info["task_variation"]]
        frames += [env.step(action)[0] for action in actions]
        runs.append((frames, variations))
    for x, y in zip(runs[0][0], runs[1][0], strict=True):
        np.testing.assert_array_equal(x, y)
    assert runs[0][1] == runs[1][1]
    again, _ = a.reset(seed=11)
    np.testing.assert_array_equal(again, runs[0][0][0])  # Meta-World did not resample on its own
    variations = {a.reset(seed=s)[1]["task_variation"] for s in range(12)}
    assert len(variations) > 3


def test_frames_are_upright_and_flip_is_a_vertical_flip(make):
    upright = make("SOLD/MW-ButtonPress-v0").reset(seed=0)[0]
    raw = make("SOLD/MW-ButtonPress-v0", flip=False).reset(seed=0)[0]
    np.testing.assert_array_equal(upright, raw[::-1])
    # The wooden table fills the lower part of an upright corner4 view; above it the background is dark.
    assert upright[40:].mean() > upright[:16].mean() + 20


def test_fast_and_stock_quality(make, monkeypatch):
    fast = make("SOLD/MW-Hammer-v0").reset(seed=0)[0].astype(float)
    stock = make("SOLD/MW-Hammer-v0", render_quality="stock").reset(seed=0)[0].astype(float)
    # Same scene; 'fast' differs in lighting, anti-aliasing and a black background instead of the sky
    # (about 44/255 mean absolute difference on corner4 at 64x64).
    assert 2 < np.abs(fast - stock).mean() < 60
    lower = slice(40, None)  # the table, robot and objects: the background plays no part here
    assert np.abs(fast[lower] - stock[lower]).mean() < 30
    with pytest.raises(ValueError, match="render_quality"):
        gymnasium.make("SOLD/MW-Hammer-v0", render_quality="pretty")


def test_one_render_per_agent_step_and_truncation(make, monkeypatch):
    env = make("SOLD/MW-ButtonPress-v0")
    env.reset(seed=0)
    calls = count_renders(monkeypatch)
    flags = [env.step(env.action_space.sample())[2:4] for _ in range(250)]
    assert calls[0] == 250
    assert flags[-1] == (False, True) and not any(t or u for t, u in flags[:-1])


@pytest.mark.parametrize(
    "env_id, task", [("SOLD/MW-ButtonPress-v0", "button-press-v3"), ("SOLD/MW-Hammer-v0", "hammer-v3")]
)
def test_metaworld_scripted_policies_succeed_through_the_wrapper(make, env_id, task):
    from metaworld.policies import ENV_POLICY_MAP

    env = make(env_id)
    policy = ENV_POLICY_MAP[task]()
    for seed in range(3):
        _, info = env.reset(seed=seed)
        success, done = False, False
        while not done:
            _, _, terminated, truncated, info = env.step(np.clip(policy.get_action(info["state"]), -1, 1))
            success |= info["success"]
            done = terminated or truncated
        assert success and info["success"], f"seed {seed}: the shipped policy did not succeed"


def test_interleaved_rendering(make):
    interleaved_equals_alone(make, IDS[:2])


def test_recorder_records_success(make, tmp_path):
    from metaworld.policies import ENV_POLICY_MAP

    writer = RunWriter(tmp_path)
    writer.write_run_info(run_info("SOLD/MW-ButtonPress-v0", 250))
    env = EpisodeRecorder(make("SOLD/MW-ButtonPress-v0"), writer)
    policy = ENV_POLICY_MAP["button-press-v3"]()
    _, info = env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.clip(policy.get_action(info["state"]), -1, 1))
        done = terminated or truncated
    (record,) = read_run(tmp_path).episodes
    assert record.env_steps == 500 and record.success_final is True and record.success_any is True


@pytest.mark.parametrize(
    "kwargs, message", [({}, "unknown Meta-World task"), ({"task": "drawer-open-v3", "camera": "nope"}, "camera")]
)
def test_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gymnasium.make("SOLD/MW-v0", **kwargs)


@pytest.mark.parametrize(
    "env_id, kwargs, generic",
    [
        ("SOLD/MW-ButtonPress-v0", {"task": "hammer-v3"}, "gymnasium.make('SOLD/MW-v0', task='hammer-v3')"),
        ("SOLD/MW-Hammer-v0", {"task": "drawer-open-v3"}, "gymnasium.make('SOLD/MW-v0', task='drawer-open-v3')"),
    ],
)
def test_named_ids_lock_the_task(env_id, kwargs, generic):
    with pytest.raises(LockedKwargError, match=re.escape(generic)):
        gymnasium.make(env_id, **kwargs)
    gymnasium.make(env_id, task=gymnasium.spec(env_id).kwargs["task"]).close()  # its own task is fine


def test_flip_takes_only_bools_and_render_size_height_width(make):
    for value in ("yes", 0, None):
        with pytest.raises(ValueError, match="flip must be True or False"):
            gymnasium.make("SOLD/MW-ButtonPress-v0", flip=value)
    env = make("SOLD/MW-ButtonPress-v0", render_mode="rgb_array", render_size=(40, 72))
    env.reset(seed=0)
    assert env.render().shape == (40, 72, 3)
    with pytest.raises(ValueError, match="'human' is not supported"):
        gymnasium.make("SOLD/MW-Hammer-v0", render_mode="human")


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sold_envs", *args], capture_output=True, text=True, timeout=600, check=False
    )


def test_cli_play_with_metaworlds_scripted_policy(tmp_path):
    import imageio.v3 as iio

    path = tmp_path / "button.mp4"
    result = _cli("play", "SOLD/MW-ButtonPress-v0", "--seed", "1", "--out", str(path), "--size", "64")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "policy: scripted" in result.stdout  # Meta-World's shipped policy, on info['state']
    assert "seed 1: return" in result.stdout and "success True, 250 agent steps" in result.stdout
    assert "success rate 1.00" in result.stdout
    assert iio.imread(path).shape == (251, 64, 64, 3)


def test_cli_gallery_of_the_generic_id(tmp_path):
    path = tmp_path / "drawer.png"
    result = _cli("gallery", "--out", str(path), "--size", "64", "--ids", "SOLD/MW-v0",
                  "--env-kwargs", '{"task": "drawer-open-v3"}')  # fmt: skip
    assert result.returncode == 0 and path.exists(), result.stderr[-2000:]
    result = _cli("gallery", "--out", str(path), "--ids", "SOLD/MW-v0")
    assert result.returncode == 2 and "--env-kwargs" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("env_id", ["SOLD/MW-ButtonPress-v0", "SOLD/MW-Hammer-v0"])
def test_paper_ids_are_train_ready(make, env_id):
    """gymnasium.make and a 500-agent-step random rollout (two episodes), as a training loop would run it."""
    env = make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    episodes = 0
    for _ in range(500):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.isfinite(reward) and type(info["success"]) is bool
        if terminated or truncated:
            episodes += 1
            env.reset()
    assert obs.shape == (64, 64, 3) and episodes == 2
