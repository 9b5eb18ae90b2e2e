"""World points to image pixels for a fixed MuJoCo camera (pinhole model, as MuJoCo renders it).

Pixel coordinates are continuous and in image order: ``(x, y)`` = (column, row), the top-left corner of the
image is (0, 0) and pixel ``[r, c]`` covers ``[c, c + 1) x [r, r + 1)``, so its centre is ``(c + 0.5, r + 0.5)``.
That makes the centroid of a segment's pixel centres directly comparable with a projected point.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np


def project_points(
    model: mujoco.MjModel, data: mujoco.MjData, camera: str | int, points: np.ndarray, size: int | tuple[int, int]
) -> np.ndarray:
    """Project world points (..., 3) into the image of ``camera`` at ``size`` (side, or (height, width)).

    -> (..., 2) float64 pixel coordinates (x, y) as the module docstring defines them. Points behind the
    camera come back as NaN. Needs ``data`` after ``mj_forward`` (the camera's pose is ``data.cam_x*``).
    """
    cam = camera if isinstance(camera, int) else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if not 0 <= cam < model.ncam:
        raise ValueError(f"unknown camera {camera!r}")
    height, width = (size, size) if isinstance(size, int) else size
    points = np.asarray(points, dtype=np.float64)
    if points.shape[-1] != 3:
        raise ValueError(f"points must have shape (..., 3), got {points.shape}")
    rotation = data.cam_xmat[cam].reshape(3, 3)  # columns: the camera's x (right), y (up), z (backward) axes
    local = (points - data.cam_xpos[cam]) @ rotation  # (..., 3) in the camera frame; it looks along -z
    depth = -local[..., 2]
    focal = 0.5 * height / math.tan(math.radians(model.cam_fovy[cam]) / 2.0)  # pixels; fovy is vertical
    with np.errstate(divide="ignore", invalid="ignore"):
        x = 0.5 * width + focal * local[..., 0] / depth
        y = 0.5 * height - focal * local[..., 1] / depth  # image rows run downwards
    out = np.stack([x, y], axis=-1)
    out[depth <= 0] = np.nan
    return out


def segment_centroid(segmentation: np.ndarray, segment_id: int) -> np.ndarray:
    """The mean pixel centre (x, y) of the pixels of ``segment_id`` in an (H, W) id image; NaN if absent."""
    rows, cols = np.nonzero(np.asarray(segmentation) == segment_id)
    if rows.size == 0:
        return np.full(2, np.nan)
    return np.array([cols.mean() + 0.5, rows.mean() + 0.5])
