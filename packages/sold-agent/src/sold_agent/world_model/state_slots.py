"""State slots: one slot per scene entity, read from a SOLD task's info dict (the privileged ``sold-state`` agent).

Slot features (``FEATURES`` = 14), in this order::

    type one-hot (4): gripper, object, goal, padding
    position (3):     (p − WORKSPACE_CENTRE) / POSITION_SCALE, metres → about ±2.5 over the table; an object's
                      position is clamped to OBJECT_LOW..OBJECT_HIGH (R11: a block off the table stops there)
    velocity (3):     displacement since the previous frame / VELOCITY_SCALE (0 on the first frame)
    colour (3):       RGB in [0, 1] (objects; 0 for the gripper and the goal)
    opening (1):      finger opening / OPENING_SCALE (gripper only)

Slots are ordered gripper, objects 0..MAX−1 (absent ones are padding: type 'padding', every other feature 0,
so they carry no position, no infinities and nothing that changes over time), then the goal where the task
has a goal of its own (Push, Pick; Reach's goal is the target itself and is left out, or it would name the
target). The target's index is never a feature: the agent must find it by colour, as from pixels.
"""

from __future__ import annotations

import numpy as np

FEATURES = 14
TYPE_GRIPPER, TYPE_OBJECT, TYPE_GOAL, TYPE_PAD = range(4)
WORKSPACE_CENTRE = np.array([1.3, 0.75, 0.55])  # table centre (sold_envs.core.scene) raised to the reach height
POSITION_SCALE = 0.1  # metres per unit
VELOCITY_SCALE = 0.03  # metres per agent step of a full action command (envs.md §4.1)
OPENING_SCALE = 0.05  # metres
# R11: the scene has no floor (envs.md §3.2), so a block pushed off the table falls for the rest of the episode,
# to 54-65 m below it (about -600 units; 21 of 100 random Push-Specific episodes drop one). An object's position
# is clamped to this box (units, around WORKSPACE_CENTRE): z bottoms out 5 cm below the table top (0.40 m), as
# a block leaving the camera's view would vanish from the pixels; x and y keep 0.6 m either side. Reach's
# spheres are sites sampled inside the box that never move, so Reach's slots are unchanged.
OBJECT_LOW = np.array([-6.0, -6.0, -2.0])
OBJECT_HIGH = np.array([6.0, 6.0, 6.0])


def num_state_slots(max_objects: int, has_goal: bool) -> int:
    """Gripper + max_objects object slots (+ goal)."""
    return 1 + max_objects + int(has_goal)


class StateSlots:
    """Turns a SOLD task's scene entities into (N, FEATURES) float32 slots; N = ``num_slots``."""

    def __init__(self, max_objects: int, has_goal: bool) -> None:
        self.max_objects, self.has_goal = max_objects, has_goal
        self.num_slots = num_state_slots(max_objects, has_goal)
        # R11's box in metres, read when the builder is made
        self.low = WORKSPACE_CENTRE + POSITION_SCALE * OBJECT_LOW
        self.high = WORKSPACE_CENTRE + POSITION_SCALE * OBJECT_HIGH

    def __call__(self, entities: dict[str, np.ndarray], previous: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """entities: 'grip' (3,), 'objects' (n, 3), 'rgb' (n, 3), 'goal' (3,), 'opening' () for n ≤ max_objects
        active objects; previous: the positions (N, 3) this returned for the episode's previous frame, None on
        its first. -> slots (N, FEATURES), positions (N, 3) to pass on to the next frame."""
        objects = np.asarray(entities["objects"], np.float64).reshape(-1, 3)
        n = len(objects)
        if n > self.max_objects:
            raise ValueError(f"{n} objects do not fit {self.max_objects} object slots")
        slots = np.zeros((self.num_slots, FEATURES), np.float32)
        positions = np.zeros((self.num_slots, 3))
        slots[0, TYPE_GRIPPER] = 1.0
        positions[0] = entities["grip"]
        slots[0, 13] = float(entities["opening"]) / OPENING_SCALE
        slots[1 : 1 + n, TYPE_OBJECT] = 1.0
        slots[1 + n : 1 + self.max_objects, TYPE_PAD] = 1.0
        positions[1 : 1 + n] = np.clip(objects, self.low, self.high)  # R11; velocities follow the clamped positions
        slots[1 : 1 + n, 10:13] = entities["rgb"]
        if self.has_goal:
            slots[-1, TYPE_GOAL] = 1.0
            positions[-1] = entities["goal"]
        active = slots[:, TYPE_PAD] == 0.0
        before = positions if previous is None else previous
        slots[active, 4:7] = (positions[active] - WORKSPACE_CENTRE) / POSITION_SCALE
        slots[active, 7:10] = (positions[active] - before[active]) / VELOCITY_SCALE
        return slots, positions
