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
    """Base class; subclasses set ``model``/``data`` and implement the ``_inner_*`` hooks.

    ``render_size`` follows the tasks' convention: an int or (height, width). ``render()`` without a render
    mode warns and returns None; ``render_mode='human'`` is refused. ``elapsed_sim_steps`` counts the
    simulator steps of the current episode, also when it ends inside an action repeat.
    """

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
        render_size: int | tuple[int, int],
    ) -> None:
        super().__init__()
        validation.render_mode(render_mode, self.metadata["render_modes"])
        self.action_repeat = validation.action_repeat(action_repeat, horizon)
        image_size = validation.image_size("image_size", image_size)
        render_size = validation.render_size(render_size)
        self.horizon = int(horizon)  # simulator steps
        self.max_episode_steps = self.horizon // self.action_repeat
        self.render_mode = render_mode
        self.image_size, self.render_size = image_size, render_size
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / (control_dt * self.action_repeat)}
        self.observation_space = gymnasium.spaces.Box(0, 255, (image_size, image_size, 3), np.uint8)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (action_dim,), np.float32)
        self._renderers: dict[tuple[int, int], Renderer] = {}
        self._closed = False
        self._sim_step: int | None = None  # None until the first reset; the horizon once terminated
        self._elapsed = 0  # simulator steps actually taken in this episode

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

    def _new_renderer(self, height: int, width: int) -> Renderer:
        raise NotImplementedError

    @property
    def elapsed_sim_steps(self) -> int:
        """Simulator steps taken in the current episode (0 before the first reset)."""
        return self._elapsed

    # ----- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; this env takes none")
        info = self._inner_reset()
        self._sim_step = self._elapsed = 0
        return self._frame(self.image_size, self.image_size), info

    def step(self, action):
        validation.check_can_step(self._sim_step, self.horizon, self.max_episode_steps)
        action = validation.check_action(action, self.action_space.shape)
        total, terminated = 0.0, False
        for _ in range(self.action_repeat):
            reward, terminated = self._inner_step(action)
            total += reward
            self._sim_step += 1
            self._elapsed += 1
            if terminated:
                self._sim_step = self.horizon  # no step after a termination either
                break
        truncated = not terminated and self._sim_step >= self.horizon
        return self._frame(self.image_size, self.image_size), total, terminated, truncated, self._step_info()

    def render(self) -> np.ndarray | None:
        """A (H, W, 3) uint8 frame at ``render_size``; without a render mode a warning and None (Gymnasium's
        convention)."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render mode: make the env with render_mode='rgb_array'; returning None"
            )
            return None
        return self._frame(*self.render_size)

    def close(self) -> None:
        self._closed = True
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __getstate__(self) -> dict[str, Any]:
        # Renderers hold GL contexts, which cannot be copied: a copy makes its own.
        return {**self.__dict__, "_renderers": {}}

    def _frame(self, height: int, width: int) -> np.ndarray:
        validation.check_open(self._closed)
        key = (height, width)
        if key not in self._renderers:
            self._renderers[key] = self._new_renderer(height, width)
        return self._renderers[key].render(self.data)
