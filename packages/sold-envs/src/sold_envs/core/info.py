"""The info dict of the SOLD tasks (decision E10, envs.md §6.2)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sold_envs.core import colors, scene
from sold_envs.core.state import SceneState


def pad(values: np.ndarray, n: int) -> np.ndarray:
    """``values`` ((n, ...) for the active objects) padded to MAX_OBJECTS rows with inf, or -1 for ints."""
    values = np.asarray(values)
    fill = -1 if np.issubdtype(values.dtype, np.integer) else np.inf
    out = np.full((scene.MAX_OBJECTS, *values.shape[1:]), fill, dtype=values.dtype)
    out[:n] = values
    return out


def build_info(
    state: SceneState,
    terms: dict[str, float],
    success: bool,
    color_idx: np.ndarray,
    extra: dict[str, Any],
) -> dict[str, Any]:
    """The info of one step.

    Per-object arrays (and per-object entries of ``extra``) always have MAX_OBJECTS rows: this
    episode's objects first, then padding (inf in float arrays, -1 in index arrays), so that vector
    envs can stack the infos of episodes with different object counts (Gymnasium assumes fixed shapes;
    NaN would break its checker). Scalars of ``extra`` are passed through.
    """
    n = len(state.objects)
    info: dict[str, Any] = {
        "success": success,
        "is_success": success,
        "reward_terms": dict(terms),
        "grip_pos": state.grip,
        "object_pos": pad(state.objects, n),
        "target_index": state.target_index,
        "target_pos": state.target.copy(),
        "goal_pos": state.goal,
        "object_color_idx": pad(color_idx, n),
        "object_rgb": pad(colors.PALETTE_RGB[color_idx], n),
        "num_objects": n,
        "num_distractors": n - 1,
        "gripper_qpos": state.gripper_qpos,
    }
    for key, value in extra.items():
        info[key] = pad(value, n) if np.ndim(value) >= 1 else value
    return info
