"""The dm_control / Meta-World wrappers' shared base (``PixelSuiteEnv``) on a tiny MuJoCo model, without the
extras: render conventions, episodes that end inside an action repeat, and the recorder's step count."""

from __future__ import annotations

import copy
from typing import Any

import gymnasium
import mujoco
import numpy as np
import pytest

from sold_envs.core.rendering import Renderer
from sold_envs.protocol import EpisodeRecorder
from sold_envs.suites.base import PixelSuiteEnv

XML = """<mujoco><worldbody><light pos="0 0 2"/><camera name="cam" pos="0 -1 0.5" xyaxes="1 0 0 0 0.4 1"/>
<geom type="plane" size="1 1 0.1" rgba="0.8 0.8 0.8 1"/>
<body pos="0 0 0.2"><joint name="slide" type="slide" axis="1 0 0"/><geom type="box" size="0.05 0.05 0.05"/></body>
</worldbody><actuator><motor joint="slide" ctrlrange="-1 1"/></actuator></mujoco>"""


class TinyEnv(PixelSuiteEnv):
    """A slider that terminates after ``terminate_at`` simulator steps (like a dm_control task at discount 0)."""

    def __init__(self, terminate_at: int | None = None, action_repeat: int = 2, **kwargs: Any) -> None:
        self.model = mujoco.MjModel.from_xml_string(XML)
        self.data = mujoco.MjData(self.model)
        self.terminate_at = terminate_at
        super().__init__(
            action_dim=1, horizon=10, control_dt=0.02, action_repeat=action_repeat, image_size=32, **kwargs
        )

    def _new_renderer(self, height: int, width: int) -> Renderer:
        return Renderer(self.model, height, width, "cam")

    def _inner_reset(self) -> dict[str, Any]:
        mujoco.mj_resetData(self.model, self.data)
        self._steps = 0
        return {}

    def _inner_step(self, action: np.ndarray) -> tuple[float, bool]:
        self.data.ctrl[:] = action
        mujoco.mj_step(self.model, self.data)
        self._steps += 1
        return 1.0, self._steps == self.terminate_at

    def _step_info(self) -> dict[str, Any]:
        return {"state": self.data.qpos.copy()}


@pytest.fixture
def tiny():
    envs = []

    def make(**kwargs: Any) -> TinyEnv:
        envs.append(TinyEnv(**kwargs))
        return envs[-1]

    yield make
    for env in envs:
        env.close()


def test_render_size_is_an_int_or_height_width(tiny):
    assert tiny(render_mode="rgb_array", render_size=24).reset(seed=0) is not None
    env = tiny(render_mode="rgb_array", render_size=(20, 36))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (32, 32, 3) and env.render().shape == (20, 36, 3)
    assert env.render_size == (20, 36)
    for bad in ((20, 36, 3), 8, "big"):
        with pytest.raises(ValueError, match="render_size"):
            TinyEnv(render_mode="rgb_array", render_size=bad)


def test_render_without_a_mode_warns_and_human_is_refused(tiny):
    env = tiny(render_mode=None, render_size=32)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="without a render mode"):
        assert env.render() is None
    with pytest.raises(ValueError, match="'human' is not supported"):
        TinyEnv(render_mode="human", render_size=32)


@pytest.mark.parametrize("terminate_at, taken", [(3, 3), (4, 4), (None, 10)])
def test_elapsed_sim_steps_and_the_recorder_count_the_steps_taken(tiny, terminate_at, taken):
    """An episode that ends inside an action repeat counts only the simulator steps it simulated."""
    env = EpisodeRecorder(gymnasium.wrappers.PassiveEnvChecker(tiny(terminate_at=terminate_at, render_mode=None,
                                                                    render_size=32)), writer=None)  # fmt: skip
    env.reset(seed=0)
    done, steps, total = False, 0, 0.0
    while not done:
        _, reward, terminated, truncated, _ = env.step(np.zeros(1, np.float32))
        done, steps, total = terminated or truncated, steps + 1, total + reward
        assert terminated == (terminate_at is not None and done)
    assert env.unwrapped.elapsed_sim_steps == taken and total == taken  # one reward per simulator step
    assert steps == -(-taken // 2)
    record = env.last_record
    assert record.length == taken and record.env_steps == taken
    env.reset(seed=1)
    assert env.unwrapped.elapsed_sim_steps == 0


def test_deepcopy_of_a_wrapper_env_leaves_the_renderers_behind(tiny):
    env = tiny(render_mode="rgb_array", render_size=24)
    env.reset(seed=0)
    env.render()
    copied = copy.deepcopy(env)
    assert copied._renderers == {} and len(env._renderers) == 2
    np.testing.assert_array_equal(copied.render(), env.render())
    copied.close()
