"""Reach: move the gripper to the target sphere (paper appendix "Environments", envs.md §3.1)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sold_envs.core import sampling, scene
from sold_envs.core.state import SceneState
from sold_envs.tasks import rewards
from sold_envs.tasks.env import ManipulationEnv


class ReachEnv(ManipulationEnv):
    """Reach the target among 1-5 floating spheres; 25 agent steps; gripper closed and blocked.

    Reward per simulator step ``exp(-20 ||p_e - p_t||)`` (terms: ``reach``); success when the grip site
    is within 5 cm of the target centre at the last step. Constructor arguments: ``ManipulationEnv``.
    """

    family = "reach"
    object_kind = "sphere"
    horizon = 50
    gripper_blocked = True

    def _sample_layout(self, n: int) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        t = self._template
        positions = sampling.sample_spheres(self.np_random, n, t.grip0, scene.TABLE_TOP_Z + scene.SPHERE_RADIUS)
        return positions, positions[0].copy(), {}

    def _terms(self, state: SceneState) -> dict[str, float]:
        return rewards.reach_terms(state.grip, state.target)

    def _success(self, state: SceneState) -> bool:
        return rewards.is_success(state.grip, state.target)
