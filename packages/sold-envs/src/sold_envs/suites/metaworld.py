"""Meta-World tasks as pixel Gymnasium envs (W1-W6; envs.md §8.3). Needs ``sold-envs[metaworld]``."""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from sold_envs.core import validation
from sold_envs.core.rendering import Renderer
from sold_envs.suites.base import PixelSuiteEnv, missing_extra

EPISODE_SIM_STEPS = 500  # Meta-World's max_path_length; 250 agent steps at action repeat 2
RENDER_QUALITIES = ("fast", "stock")
# W4 'fast': no shadow map, no MSAA, no reflections, no skybox: about 7 ms instead of about 120 ms per
# 64x64 frame on a software renderer; the mean pixel change is about 9/255 (envs.md §8.4).
FAST_FLAGS = {mujoco.mjtRndFlag.mjRND_REFLECTION: False, mujoco.mjtRndFlag.mjRND_SKYBOX: False}


class MetaWorldEnv(PixelSuiteEnv):
    """A Meta-World v3 task rendered to (64, 64, 3) uint8 frames from ``corner4``, flipped upright.

    Episodes last 500 simulator steps (250 agent steps at the default action repeat 2) and end by
    truncation; there is no termination on success. ``info['success']`` is a bool every agent step (the
    last simulator step's); ``info['state']`` is Meta-World's 39-dim state, which its scripted policies
    read. ``reset(seed=s)`` draws the task variation (one of the benchmark's 50) and the inner seed from
    the env's generator, so a seed always gives the same episode; Meta-World never resamples by itself.

    Render quality: ``'fast'`` (default) turns shadows, MSAA, reflections and the skybox off;
    ``'stock'`` renders as Meta-World ships.

    The named ids (``SOLD/MW-ButtonPress-v0``, ``SOLD/MW-Hammer-v0``) fix ``task``; any other task goes
    through ``SOLD/MW-v0``.

    Args:
        task: a Meta-World v3 task name, e.g. ``'button-press-v3'``.
        action_repeat, image_size, render_mode, render_size: as for every suite env (``render_size``: an
            int or (height, width)).
        camera: a camera name (default ``'corner4'``); ``flip`` (a bool) flips frames vertically (default
            True: Meta-World's corner cameras are upside down in image order).
        render_quality: ``'fast'`` or ``'stock'``.
        variations_seed: seed of the 50 task variations (``metaworld.MT1(task, seed)``).
    """

    def __init__(
        self,
        task: str | None = None,
        action_repeat: int = 2,
        image_size: int = 64,
        camera: str = "corner4",
        flip: bool = True,
        render_quality: str = "fast",
        render_mode: str | None = None,
        render_size: int | tuple[int, int] = 256,
        variations_seed: int = 0,
    ) -> None:
        try:
            import metaworld
        except ImportError as error:
            raise missing_extra("metaworld", "metaworld") from error
        if task not in metaworld.MT1.ENV_NAMES:
            raise ValueError(
                f"unknown Meta-World task {task!r}: SOLD/MW-v0 takes one, e.g. gymnasium.make('SOLD/MW-v0', "
                f"task='drawer-open-v3'); the tasks: {', '.join(metaworld.MT1.ENV_NAMES[:5])}, ... "
                "(metaworld.MT1.ENV_NAMES)"
            )
        validation.check_choice("render_quality", render_quality, RENDER_QUALITIES)
        flip = validation.flag("flip", flip)
        benchmark = metaworld.MT1(task, seed=variations_seed)
        self._tasks = benchmark.train_tasks
        self._env = benchmark.train_classes[task]()
        self._env.max_path_length = EPISODE_SIM_STEPS
        self.model, self.data = self._env.model, self._env.data
        cameras = [self.model.camera(i).name for i in range(self.model.ncam)]
        validation.check_choice("camera", camera, cameras)
        self.task, self.camera, self.flip, self.render_quality = task, camera, flip, render_quality
        self.variation: int | None = None
        super().__init__(
            action_dim=4,
            horizon=EPISODE_SIM_STEPS,
            control_dt=float(self._env.dt),
            action_repeat=action_repeat,
            image_size=image_size,
            render_mode=render_mode,
            render_size=render_size,
        )

    def _new_renderer(self, height: int, width: int) -> Renderer:
        if self.render_quality == "fast":
            return Renderer(
                self.model,
                height,
                width,
                self.camera,
                msaa_samples=0,
                shadow_size=0,
                scene_flags=FAST_FLAGS,
                flip=self.flip,
            )
        return Renderer(self.model, height, width, self.camera, msaa_samples=None, flip=self.flip)

    def _inner_reset(self) -> dict[str, Any]:
        self.variation = int(self.np_random.integers(len(self._tasks)))
        self._env.set_task(self._tasks[self.variation])
        self._env.seed(int(self.np_random.integers(2**31)))
        self._state, _ = self._env.reset()
        _, self._info = self._env.evaluate_state(self._state, np.zeros(4))
        return self._step_info()

    def _inner_step(self, action: np.ndarray) -> tuple[float, bool]:
        self._state, reward, _, _, self._info = self._env.step(action)
        return float(reward), False

    def _step_info(self) -> dict[str, Any]:
        info = dict(self._info)
        info["success"] = bool(info["success"])  # W5: a bool every step (Meta-World gives 0.0 / 1.0)
        info["state"], info["task_variation"] = self._state, self.variation
        return info
