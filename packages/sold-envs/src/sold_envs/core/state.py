"""A read-only view of the scene that rewards, success, info and scripted policies are computed from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SceneState:
    """Positions in world coordinates (metres) after the last simulator step.

    Attributes:
        grip: (3,) the grip site between the fingers (p_e in the paper).
        objects: (N, 3) centres of the active objects; row ``target_index`` is the target.
        goal: (3,) the goal marker (Push/Pick); for Reach the target sphere itself.
        gripper_qpos: (2,) finger opening (right, left) in metres, 0 = closed.
        target_index: row of the target in ``objects``.
    """

    grip: np.ndarray
    objects: np.ndarray
    goal: np.ndarray
    gripper_qpos: np.ndarray
    target_index: int = 0

    @property
    def target(self) -> np.ndarray:
        return self.objects[self.target_index]
