"""dm_control suite tasks as pixel Gymnasium envs (W1-W3, W6; envs.md §8.2). Needs ``sold-envs[dmc]``."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from sold_envs.core.rendering import Renderer
from sold_envs.suites.base import PixelSuiteEnv, missing_extra

EPISODE_SIM_STEPS = 1000  # W2: 1000 simulator (control) steps, 500 agent steps at action repeat 2


class DMCEnv(PixelSuiteEnv):
    """A dm_control suite task rendered to (64, 64, 3) uint8 frames from camera 0 (quadruped: 2).

    Actions are ``Box(-1, 1)`` float32, rescaled to the task's action bounds. Episodes last 1000 control
    steps (500 agent steps at the default action repeat 2) and end by truncation. The one exception: if
    a task reports a terminal state (discount 0) before that, the step returns ``terminated=True`` with
    a warning; the suite's paper tasks never do. Frames are rendered as the suite ships them (shadows,
    4x MSAA) through the wrapper's own renderer. dm_control has no success signal: ``info`` carries the
    flattened state as ``info['state']`` and no ``success`` key.

    Args:
        domain, task: a dm_control suite task, e.g. ``'cartpole', 'balance'``.
        action_repeat: control steps per agent step (default 2).
        image_size: observation size; ``render_size``: ``render()`` size (``render_mode='rgb_array'``).
        camera: camera id; default 0, or 2 for quadruped.
    """

    def __init__(
        self,
        domain: str | None = None,
        task: str | None = None,
        action_repeat: int = 2,
        image_size: int = 64,
        camera: int | None = None,
        render_mode: str | None = None,
        render_size: int = 256,
    ) -> None:
        try:
            from dm_control import suite
        except ImportError as error:
            raise missing_extra("dm_control", "dmc") from error
        if (domain, task) not in suite.ALL_TASKS:
            raise ValueError(
                f"unknown dm_control task domain={domain!r}, task={task!r}; "
                f"e.g. {', '.join(f'{d}/{t}' for d, t in suite.ALL_TASKS[:6])}, ..."
            )
        # Our own truncation counts the episode; the suite's time limit is switched off.
        self._env = suite.load(domain, task, task_kwargs={"random": 0, "time_limit": float("inf")})
        spec = self._env.action_spec()
        self._low, self._high = spec.minimum.astype(np.float64), spec.maximum.astype(np.float64)
        physics = self._env.physics
        self.model, self.data = physics.model.ptr, physics.data.ptr
        self.camera = (2 if domain == "quadruped" else 0) if camera is None else int(camera)
        if not 0 <= self.camera < self.model.ncam:
            raise ValueError(f"camera must be an id in [0, {self.model.ncam}), got {camera!r}")
        self.domain, self.task = domain, task
        super().__init__(
            action_dim=spec.shape[0],
            horizon=EPISODE_SIM_STEPS,
            control_dt=float(self._env.control_timestep()),
            action_repeat=action_repeat,
            image_size=image_size,
            render_mode=render_mode,
            render_size=render_size,
        )

    def _new_renderer(self, size: int) -> Renderer:
        return Renderer(self.model, size, size, self.camera, msaa_samples=None)  # as shipped

    def _inner_reset(self) -> dict[str, Any]:
        # W6: the task's RandomState comes from our generator, so reset(seed=s) gives the same episode.
        self._env.task._random = np.random.RandomState(int(self.np_random.integers(2**31)))
        self._last = self._env.reset()
        return self._step_info()

    def _inner_step(self, action: np.ndarray) -> tuple[float, bool]:
        scaled = self._low + (action + 1.0) * 0.5 * (self._high - self._low)
        self._last = step = self._env.step(scaled)
        terminated = bool(step.last() and step.discount == 0)
        if terminated:
            message = f"dm_control {self.domain}/{self.task} ended early (discount 0): terminated=True"
            warnings.warn(message, stacklevel=3)
        return float(step.reward or 0.0), terminated

    def _step_info(self) -> dict[str, Any]:
        values = self._last.observation.values()
        return {"state": np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in values])}
