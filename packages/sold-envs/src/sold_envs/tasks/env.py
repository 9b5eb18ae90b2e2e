"""ManipulationEnv: the Gymnasium env shared by the eight SOLD tasks (envs.md §4-§7). It composes the
building blocks of ``sold_envs.core`` (which know nothing of the tasks) with the target rules and rewards.

A task family (Reach, Push, Pick) subclasses it and provides the layout sampler, the reward terms and
the success test; a target rule (``sold_envs.tasks.targets``) provides the colours. The base class owns
the model copy, the seeded generator, the action repeat, truncation by simulator steps, rendering and
the info schema.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium
import mujoco
import numpy as np

from sold_envs.core import colors, robot, scene, validation
from sold_envs.core.camera import project_points
from sold_envs.core.info import build_info
from sold_envs.core.occlusion import CULLED_GROUP, occluded_static_geoms
from sold_envs.core.rendering import Renderer
from sold_envs.core.segmentation import SegmentationLabels
from sold_envs.core.state import SceneState
from sold_envs.tasks import rewards
from sold_envs.tasks.targets import TARGET_RULES, Specific, TargetRule

POSITION_STEP = 0.05  # metres of mocap motion per simulator step for a full action (envs.md §4.1)


class ManipulationEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """A Fetch robot, a table and up to five coloured objects, observed as 64x64 RGB frames.

    Args:
        target: the target rule, one of ``specific``, ``specific_relative``, ``distinct``,
            ``distinct_groups`` (set by the registered id).
        num_distractors: int or inclusive (min, max); default from the target rule (decision E2).
        action_repeat: simulator steps per agent step (default 2); must divide the horizon.
        reward_type: ``'dense'`` (the paper's) or ``'sparse'`` (0 on success, else -1).
        image_size: observation height and width in pixels (at least 16).
        camera: observation camera, ``'frontview'`` (default) or another camera of the model.
        fast_render: turn MSAA off for observations (about 2x faster on a CPU, changes edge pixels).
        pixels: ``False`` renders no observation: every observation is an empty ``(0,)`` uint8 array (the
            observation space says so) and everything else (the scene, rewards, ``info``, ``render()``,
            segmentation) is unchanged; for agents that read the scene from ``info``. Rendering is most of a
            step on a CPU (Reach: 8.4 ms with, 1.3 ms without; benchmarks/state_steps.py).
        render_mode: ``None`` or ``'rgb_array'`` for ``render()``; ``'human'`` is refused (off-screen
            rendering only).
        render_size: ``render()`` frame size, an int or (height, width).
        distinct_distractor_colors: Specific tasks only; ``False`` draws distractor colours with
            replacement, as the reference code (decision E3).
        exact_air_probability: Pick only; ``True`` lifts exactly half of the goals (decision E5).

    The flags (``fast_render``, ``pixels``, ``distinct_distractor_colors``, ``exact_air_probability``) take
    bools only.
    A registered id fixes its family and ``target`` (see ``sold_envs.registration.EnvFactory``); the class
    itself builds any target rule. ``copy.deepcopy(env)`` gives an independent env (renderers are rebuilt
    on demand). ``elapsed_sim_steps`` counts the simulator steps of the current episode.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 12.5}
    family: ClassVar[str]
    object_kind: ClassVar[scene.ObjectKind]
    horizon: ClassVar[int]  # simulator steps per episode (envs.md §4.4)
    gripper_blocked: ClassVar[bool]

    def __init__(
        self,
        target: str = "specific",
        num_distractors: int | tuple[int, int] | None = None,
        action_repeat: int = 2,
        reward_type: str = "dense",
        image_size: int = 64,
        camera: str = "frontview",
        fast_render: bool = False,
        pixels: bool = True,
        render_mode: str | None = None,
        render_size: int | tuple[int, int] = 256,
        distinct_distractor_colors: bool = True,
        exact_air_probability: bool = False,
    ) -> None:
        super().__init__()
        validation.check_choice("target", target, list(TARGET_RULES))
        validation.check_choice("reward_type", reward_type, ["dense", "sparse"])
        validation.render_mode(render_mode, self.metadata["render_modes"])
        self.action_repeat = validation.action_repeat(action_repeat, self.horizon)
        image_size = validation.image_size("image_size", image_size)
        fast_render = validation.flag("fast_render", fast_render)
        self.pixels = validation.flag("pixels", pixels)
        distinct_distractor_colors = validation.flag("distinct_distractor_colors", distinct_distractor_colors)
        exact_air_probability = validation.flag("exact_air_probability", exact_air_probability)
        rule_class = TARGET_RULES[target]
        if rule_class is Specific:
            self.rule: TargetRule = Specific(distinct=distinct_distractor_colors)
        elif not distinct_distractor_colors:
            raise ValueError("distinct_distractor_colors applies to the Specific tasks only")
        else:
            self.rule = rule_class()
        if exact_air_probability and not self.has_air_goals:
            raise ValueError("exact_air_probability applies to the Pick tasks only")
        self.exact_air_probability = exact_air_probability
        self.task_name = f"{self.family}-{target}"
        self.distractor_range = validation.distractor_range(
            self.rule.default_distractors if num_distractors is None else num_distractors,
            self.rule.allowed_distractors,
            self.task_name,
        )
        self.max_episode_steps = self.horizon // self.action_repeat  # agent steps, for adapters
        self.reward_type = reward_type
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / (scene.SIM_DT * self.action_repeat)}

        self._template = scene.scene_template(self.object_kind)
        self.model = self._template.new_model()
        self.data = mujoco.MjData(self.model)
        self.ids = self._template.ids
        cameras = [self.model.camera(i).name for i in range(self.model.ncam)]
        validation.check_choice("camera", camera, cameras)
        self.camera = camera
        self._restore_start_state()
        mujoco.mj_forward(self.model, self.data)
        table = self.model.geom(scene.TABLE_NAME).id
        self.model.geom_group[occluded_static_geoms(self.model, self.data, self.model.camera(camera).id, table)] = (
            CULLED_GROUP
        )
        self.labels = SegmentationLabels(self.model)
        self._renderers: dict[tuple[str, int, int, bool], Renderer] = {}
        self._closed = False
        self._obs_key = (camera, image_size, image_size, fast_render)
        self._render_size = validation.render_size(render_size)

        shape = (image_size, image_size, 3) if self.pixels else (0,)
        self.observation_space = gymnasium.spaces.Box(0, 255, shape, np.uint8)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (4,), np.float32)
        self._contype0 = self.model.geom_contype.copy()
        self._conaffinity0 = self.model.geom_conaffinity.copy()
        self._sim_step: int | None = None  # None until the first reset
        self._num_objects = 0
        self._colors = np.zeros(0, dtype=int)
        self._goal = np.zeros(3)
        self._layout_info: dict[str, Any] = {}

    # ----- hooks for the task families -------------------------------------------------------------
    has_air_goals: ClassVar[bool] = False

    def _sample_layout(self, n: int) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        """Return (n, 3) object positions, the (3,) goal and extra info entries for a new episode."""
        raise NotImplementedError

    def _terms(self, state: SceneState) -> dict[str, float]:
        raise NotImplementedError

    def _success(self, state: SceneState) -> bool:
        raise NotImplementedError

    # ----- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        low, high = self.distractor_range
        if "num_distractors" in options:
            low, high = validation.distractor_range(
                options.pop("num_distractors"), self.rule.allowed_distractors, self.task_name
            )
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; valid: ['num_distractors']")
        self.new_episode(low, high)
        state = self.state()
        return self._observe(), self._info(self._reward_terms(state), state)

    def new_episode(self, low: int, high: int) -> None:
        """Everything ``reset`` does except rendering: restore the start state and draw a new scene.

        Draw order (envs.md §7.4): distractor count in [low, high], colours, positions, goal.
        """
        self._restore_start_state()
        k = int(self.np_random.integers(low, high + 1))
        self._colors = self.rule.assign(self.np_random, k)
        positions, self._goal, self._layout_info = self._sample_layout(k + 1)
        self._num_objects = k + 1
        self._place_objects(positions)
        mujoco.mj_forward(self.model, self.data)
        self._sim_step = 0

    def step(self, action):
        validation.check_can_step(self._sim_step, self.horizon, self.max_episode_steps)
        action = validation.check_action(action, self.action_space.shape)
        totals: dict[str, float] = {}
        for _ in range(self.action_repeat):
            self._simulate(action)
            state = self.state()
            for name, value in self._reward_terms(state).items():
                totals[name] = totals.get(name, 0.0) + value
        # The reward is computed from the summed terms so that reward == sum(info["reward_terms"]).
        reward = float(sum(totals.values()))
        truncated = self._sim_step >= self.horizon
        return self._observe(), reward, False, truncated, self._info(totals, state)

    @property
    def elapsed_sim_steps(self) -> int:
        """Simulator steps taken in the current episode (0 before the first reset)."""
        return self._sim_step or 0

    def render(self) -> np.ndarray | None:
        """A (H, W, 3) uint8 frame at ``render_size`` (``render_mode='rgb_array'``); without a render mode,
        a warning and ``None``, as Gymnasium's own envs do."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called without a render mode: make the env with render_mode='rgb_array' "
                "(e.g. gymnasium.make(..., render_mode='rgb_array')); returning None"
            )
            return None
        height, width = self._render_size
        return self._renderer(self.camera, height, width, fast=False).render(self.data)

    def render_segmentation(self, camera: str | None = None, size: int | None = None) -> np.ndarray:
        """(H, W) int array of segment ids (``SegmentationLabels`` documents them) for the current state."""
        camera = self.camera if camera is None else camera
        size = self._obs_key[1] if size is None else int(size)  # the observation size, with pixels or not
        types, ids = self._renderer(camera, size, size, fast=True, segmentation=True).render_objects(self.data)
        return self.labels.label(types, ids)

    def project(self, points: np.ndarray, camera: str | None = None, size: int | None = None) -> np.ndarray:
        """World points (..., 3), e.g. ``info["grip_pos"]``, -> (..., 2) pixel coordinates (x, y) in the image
        of ``camera`` (default: the observation camera) at ``size`` (default: the observation size), in the
        convention of ``sold_envs.core.camera``: pixel ``[r, c]`` has its centre at (c + 0.5, r + 0.5)."""
        camera = self.camera if camera is None else camera
        validation.check_choice("camera", camera, [self.model.camera(i).name for i in range(self.model.ncam)])
        size = self._obs_key[1] if size is None else int(size)  # the observation size, with pixels or not
        return project_points(self.model, self.data, camera, points, size)

    def close(self) -> None:
        self._closed = True
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __getstate__(self) -> dict[str, Any]:
        # Renderers hold GL contexts, which cannot be copied: a copy (copy.deepcopy, pickle) makes its own.
        return {**self.__dict__, "_renderers": {}}

    # ----- simulation ------------------------------------------------------------------------------
    def state(self) -> SceneState:
        """The current positions (a snapshot: later steps do not change it)."""
        n = self._num_objects
        if self.object_kind == "sphere":
            objects = self.model.site_pos[self.ids.object_sites[:n]].copy()
        else:
            objects = self.data.xpos[self.ids.object_bodies[:n]].copy()
        return SceneState(
            grip=self.data.site_xpos[self.ids.grip_site].copy(),
            objects=objects,
            goal=self._goal.copy() if self.object_kind == "block" else objects[0].copy(),
            gripper_qpos=self.data.qpos[self.ids.finger_qpos].copy(),
        )

    def _simulate(self, action: np.ndarray) -> None:
        """One simulator step (envs.md §4.2): mocap target, finger servos, 20 substeps, kinematics."""
        ids, data = self.ids, self.data
        data.mocap_pos[ids.mocap] = data.xpos[ids.gripper_body] + POSITION_STEP * action[:3]
        data.mocap_quat[ids.mocap] = scene.GRIPPER_DOWN_QUAT
        grip_command = 0.0 if self.gripper_blocked else action[3]
        data.ctrl[ids.finger_actuators] = data.qpos[ids.finger_qpos] + grip_command  # clamped by MuJoCo
        mujoco.mj_step(self.model, data, nstep=scene.N_SUBSTEPS)
        if self.gripper_blocked:
            data.qpos[ids.finger_qpos] = 0.0
            data.qvel[ids.finger_dof] = 0.0
        mujoco.mj_forward(self.model, data)  # positions after mj_step are one substep stale
        self._sim_step += 1

    def _reward_terms(self, state: SceneState) -> dict[str, float]:
        if self.reward_type == "sparse":
            return rewards.sparse_terms(self._success(state))
        return self._terms(state)

    def _restore_start_state(self) -> None:
        t, data = self._template, self.data
        mujoco.mj_resetData(self.model, data)
        data.qpos[:], data.qvel[:], data.act[:] = t.qpos0, t.qvel0, t.act0
        data.mocap_pos[:], data.mocap_quat[:] = t.mocap_pos0, t.mocap_quat0
        data.time = 0.0

    def _place_objects(self, positions: np.ndarray) -> None:
        m, d, ids, n = self.model, self.data, self.ids, len(positions)
        rgb = colors.PALETTE_RGB[self._colors]
        for i in range(scene.MAX_OBJECTS):
            active = i < n
            pos = positions[i] if active else scene.PARK_POS[i]
            group = 0 if active else robot.HIDDEN_GROUP
            if self.object_kind == "sphere":
                site = ids.object_sites[i]
                m.site_pos[site] = pos
                m.site_group[site] = group
                m.site_rgba[site] = (*rgb[i], 1.0) if active else (0.0, 0.0, 0.0, 0.0)
            else:
                geom, body = ids.object_geoms[i], ids.object_bodies[i]
                d.qpos[ids.object_qpos[i] : ids.object_qpos[i] + 7] = (*pos, 1.0, 0.0, 0.0, 0.0)
                d.qvel[ids.object_dof[i] : ids.object_dof[i] + 6] = 0.0
                m.geom_group[geom] = group
                m.geom_rgba[geom] = (*rgb[i], 1.0) if active else (0.0, 0.0, 0.0, 0.0)
                m.geom_contype[geom] = self._contype0[geom] if active else 0
                m.geom_conaffinity[geom] = self._conaffinity0[geom] if active else 0
                m.body_gravcomp[body] = 0.0 if active else 1.0  # parked blocks float, out of view
        if ids.goal_site >= 0:
            m.site_pos[ids.goal_site] = self._goal

    # ----- observation and info --------------------------------------------------------------------
    def _renderer(self, camera: str, height: int, width: int, fast: bool, segmentation: bool = False) -> Renderer:
        key = (camera, height, width, fast) if not segmentation else (camera, height, width, "segmentation")
        validation.check_open(self._closed)
        renderer = self._renderers.get(key)
        if renderer is None:
            renderer = Renderer(
                self.model,
                height,
                width,
                camera,
                msaa_samples=0 if fast else 4,
                segmentation=segmentation,
                show_group=CULLED_GROUP if camera != self.camera else None,
            )
            self._renderers[key] = renderer
        return renderer

    def _observe(self) -> np.ndarray:
        if not self.pixels:
            return np.zeros((0,), np.uint8)
        camera, height, width, fast = self._obs_key
        return self._renderer(camera, height, width, fast).render(self.data)

    def _info(self, terms: dict[str, float], state: SceneState) -> dict[str, Any]:
        return build_info(
            state,
            terms,
            self._success(state),
            self._colors,
            extra={**self._layout_info, **self.rule.extra_info(self._colors)},
        )
