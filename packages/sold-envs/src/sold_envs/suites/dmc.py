"""dm_control suite tasks as pixel Gymnasium envs (W1-W3, W6; envs.md §8.2). Needs ``sold-envs[dmc]``."""

from __future__ import annotations

import types
import warnings
from typing import Any

import numpy as np

from sold_envs.core.rendering import Renderer
from sold_envs.suites.base import PixelSuiteEnv, missing_extra

EPISODE_SIM_STEPS = 1000  # W2: 1000 simulator (control) steps, 500 agent steps at action repeat 2


class _NumpyWithIn1d(types.ModuleType):
    """NumPy as seen by dm_control's quadruped module: numpy itself plus ``in1d``, which NumPy 2.4 removed."""

    def __getattr__(self, name: str) -> Any:
        return getattr(np, name)

    @staticmethod
    def in1d(ar1: Any, ar2: Any, assume_unique: bool = False, invert: bool = False) -> np.ndarray:
        # NumPy's documented replacement: isin on the flattened first argument.
        return np.isin(np.ravel(ar1), ar2, assume_unique=assume_unique, invert=invert)


def quadruped_numpy_shim() -> None:
    """Let dm-control 1.0.28's quadruped run under NumPy >= 2.4 (the pinned 2.4.6).

    Its ``Physics._get_sensor_names`` calls ``np.in1d``, removed in NumPy 2.4, so ``reset`` raised
    AttributeError. dm-control 1.0.28 is the newest release that co-installs with Meta-World's MuJoCo 3.3.0
    (envs.md §9.1), so the fix is narrow instead: only the quadruped module's ``np`` name is replaced, by a
    view of NumPy that adds ``in1d``; NumPy itself and every other module are untouched. A no-op where
    NumPy still has ``in1d``.
    """
    from dm_control.suite import quadruped

    if not hasattr(np, "in1d") and not hasattr(quadruped.np, "in1d"):
        quadruped.np = _NumpyWithIn1d("numpy")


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
        image_size: observation size; ``render_size``: ``render()`` size, an int or (height, width)
            (``render_mode='rgb_array'``).
        camera: camera id; default 0, or 2 for quadruped.

    The named ids (``SOLD/DMC-CartpoleBalance-v0``, ``SOLD/DMC-FingerSpin-v0``) fix ``domain`` and
    ``task``; any other task goes through ``SOLD/DMC-v0``. Quadruped runs through a small NumPy shim
    (``quadruped_numpy_shim``): dm-control 1.0.28 calls ``np.in1d``, which NumPy 2.4 removed.
    """

    def __init__(
        self,
        domain: str | None = None,
        task: str | None = None,
        action_repeat: int = 2,
        image_size: int = 64,
        camera: int | None = None,
        render_mode: str | None = None,
        render_size: int | tuple[int, int] = 256,
    ) -> None:
        try:
            from dm_control import suite
        except ImportError as error:
            raise missing_extra("dm_control", "dmc") from error
        if (domain, task) not in suite.ALL_TASKS:
            raise ValueError(
                f"unknown dm_control task domain={domain!r}, task={task!r}: SOLD/DMC-v0 takes both, e.g. "
                f"gymnasium.make('SOLD/DMC-v0', domain='walker', task='walk'); the tasks: "
                f"{', '.join(f'{d}/{t}' for d, t in suite.ALL_TASKS[:6])}, ... (dm_control.suite.ALL_TASKS)"
            )
        if domain == "quadruped":
            quadruped_numpy_shim()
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

    def _new_renderer(self, height: int, width: int) -> Renderer:
        return Renderer(self.model, height, width, self.camera, msaa_samples=None)  # as shipped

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
