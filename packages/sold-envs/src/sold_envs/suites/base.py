"""PixelSuiteEnv: the contract shared by the dm_control and Meta-World wrappers (W2-W6).

uint8 HWC frames rendered once per agent step by the wrapper's own renderer, ``Box(-1, 1)`` float32
actions, action repeat with summed rewards, fixed-length episodes that end by truncation (counted in
simulator steps), ``reset(seed)`` reproducible.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np

from sold_envs.core import validation
from sold_envs.core.rendering import Renderer


def missing_extra(package: str, extra: str) -> gymnasium.error.DependencyNotInstalled:
    return gymnasium.error.DependencyNotInstalled(
        f"this environment needs {package}, which is not installed: pip install 'sold-envs[{extra}]'"
    )


class PixelSuiteEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """Base class; subclasses set ``model``/``data`` and implement the ``_inner_*`` hooks."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}
    model: mujoco.MjModel
    data: mujoco.MjData

    def __init__(
        self,
        action_dim: int,
        horizon: int,
        control_dt: float,
        action_repeat: int,
        image_size: int,
        render_mode: str | None,
        render_size: int,
    ) -> None:
        super().__init__()
        validation.check_choice("render_mode", render_mode, [None, "rgb_array"])
        self.action_repeat = validation.action_repeat(action_repeat, horizon)
        image_size = validation.image_size("image_size", image_size)
        render_size = validation.image_size("render_size", render_size)
        self.horizon = int(horizon)  # simulator steps
        self.max_episode_steps = self.horizon // self.action_repeat
        self.render_mode = render_mode
        self.image_size, self.render_size = image_size, render_size
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / (control_dt * self.action_repeat)}
        self.observation_space = gymnasium.spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (action_dim,), np.float32)
        self._renderers: dict[int, Renderer] = {}
        self._closed = False
        self._sim_step: int | None = None

    # ----- hooks -----------------------------------------------------------------------------------
    def _inner_reset(self) -> dict[str, Any]:
        """Reset the wrapped env from ``self.np_random``; return the info of the first state."""
        raise NotImplementedError

    def _inner_step(self, action: np.ndarray) -> tuple[float, bool]:
        """One simulator step; return (reward, terminated)."""
        raise NotImplementedError

    def _step_info(self) -> dict[str, Any]:
        """The info of the last simulator step (built once per agent step)."""
        raise NotImplementedError

    def _new_renderer(self, size: int) -> Renderer:
        raise NotImplementedError

    # ----- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; this env takes none")
        info = self._inner_reset()
        self._sim_step = 0
        return self._frame(self.image_size), info

    def step(self, action):
        validation.check_can_step(self._sim_step, self.horizon, self.max_episode_steps)
        action = validation.check_action(action, self.action_space.shape)
        total, terminated = 0.0, False
        for _ in range(self.action_repeat):
            reward, terminated = self._inner_step(action)
            total += reward
            self._sim_step += 1
            if terminated:
                self._sim_step = self.horizon  # no step after a termination either
                break
        truncated = not terminated and self._sim_step >= self.horizon
        return self._frame(self.image_size), total, terminated, truncated, self._step_info()

    def render(self) -> np.ndarray | None:
        return self._frame(self.render_size) if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        self._closed = True
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def _frame(self, size: int) -> np.ndarray:
        validation.check_open(self._closed)
        if size not in self._renderers:
            self._renderers[size] = self._new_renderer(size)
        return self._renderers[size].render(self.data)
