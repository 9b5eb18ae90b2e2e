"""Ground-truth instance ids for segmentation frames (decision E11, envs.md §6.3).

| id    | element                                                        |
|-------|----------------------------------------------------------------|
| 0     | background (sky; nothing drawn)                                |
| 1     | table                                                          |
| 2     | robot (every robot geom)                                       |
| 3 + i | object i, i = 0..4 (object 0 is the target; inactive never drawn) |
| 8     | goal marker (Push/Pick; in Reach the target is object 0)       |

Scorers of object-centric models usually treat ids 0-2 as background when computing FG-ARI.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sold_envs.core.robot import ROBOT_PREFIX
from sold_envs.core.scene import GOAL_NAME, MAX_OBJECTS, TABLE_NAME, object_name

BACKGROUND, TABLE, ROBOT, FIRST_OBJECT, GOAL = 0, 1, 2, 3, 3 + MAX_OBJECTS
NAMES = {BACKGROUND: "background", TABLE: "table", ROBOT: "robot", GOAL: "goal"}
NAMES.update({FIRST_OBJECT + i: f"object{i}" for i in range(MAX_OBJECTS)})


class SegmentationLabels:
    """Maps MuJoCo (object type, object id) pairs to the documented ids, built once from element names."""

    def __init__(self, model: mujoco.MjModel) -> None:
        by_name = {TABLE_NAME: TABLE, GOAL_NAME: GOAL}
        by_name.update({object_name(i): FIRST_OBJECT + i for i in range(MAX_OBJECTS)})

        def label_of(name: str, body: str) -> int:
            if body.startswith(ROBOT_PREFIX) or name.startswith(ROBOT_PREFIX):
                return ROBOT
            return by_name.get(name, by_name.get(body, -1))

        def body_name(body_id: int) -> str:
            return model.body(body_id).name

        self.geom = np.array(
            [label_of(model.geom(g).name, body_name(model.geom_bodyid[g])) for g in range(model.ngeom)], dtype=np.int32
        )
        self.site = np.array(
            [label_of(model.site(s).name, body_name(model.site_bodyid[s])) for s in range(model.nsite)], dtype=np.int32
        )

    def label(self, types: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """(H, W) documented ids from per-pixel MuJoCo object types and ids (background: type -1)."""
        out = np.zeros(types.shape, dtype=np.int32)
        geoms = types == mujoco.mjtObj.mjOBJ_GEOM
        sites = types == mujoco.mjtObj.mjOBJ_SITE
        out[geoms] = self.geom[ids[geoms]]
        out[sites] = self.site[ids[sites]]
        unknown = (out < 0) | ((types >= 0) & ~geoms & ~sites)
        if unknown.any():
            raise RuntimeError(
                f"{int(unknown.sum())} segmentation pixels show elements without a documented id "
                f"(types {sorted(set(types[unknown].tolist()))}, ids {sorted(set(ids[unknown].tolist()))})"
            )
        return out
