"""Push and Pick: bring the target block to the goal marker (paper appendix "Environments")."""

from __future__ import annotations

from typing import Any

import numpy as np

from sold_envs.core import sampling
from sold_envs.core.state import SceneState
from sold_envs.tasks import rewards
from sold_envs.tasks.env import ManipulationEnv


class PushEnv(ManipulationEnv):
    """Push the target block to a goal on the table among 1-5 blocks; 50 agent steps; gripper blocked.

    Reward per simulator step ``0.9 exp(-20 ||p_c - p_t||) + 0.1 exp(-10 ||p_e - p_c||)`` (terms:
    ``goal``, ``grip``); success when the block centre is within 5 cm of the goal at the last step.
    Constructor arguments: ``ManipulationEnv``.
    """

    family = "push"
    object_kind = "block"
    horizon = 100
    gripper_blocked = True

    def _sample_layout(self, n: int) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
        t, rng = self._template, self.np_random
        blocks = sampling.sample_blocks(rng, n, t.grip0, t.rest_height)
        goal = sampling.sample_goal(
            rng,
            t.grip0,
            t.rest_height,
            blocks,
            air=self.has_air_goals,
            exact_air_probability=self.exact_air_probability,
        )
        extra = {"goal_in_air": bool(goal[2] > t.rest_height)} if self.has_air_goals else {}
        return blocks, goal, extra

    def _terms(self, state: SceneState) -> dict[str, float]:
        return rewards.manipulate_terms(state.grip, state.target, state.goal)

    def _success(self, state: SceneState) -> bool:
        return rewards.is_success(state.target, state.goal)


class PickEnv(PushEnv):
    """Pick: as Push, but goals can be up to 30 cm above the table and the gripper opens and closes."""

    family = "pick"
    gripper_blocked = False
    has_air_goals = True
