"""World-to-pixel projection (sold_envs.core.camera) checked against the rendered segmentation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sold_envs.core import segmentation as seg
from sold_envs.core.camera import project_points, segment_centroid


def _unoccluded(labels: np.ndarray, segment_id: int) -> bool:
    """The segment is present, away from the image border, and only table or sky touches it."""
    mask = labels == segment_id
    if not mask.any() or mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any():
        return False
    grown = mask.copy()
    grown[1:] |= mask[:-1]
    grown[:-1] |= mask[1:]
    grown[:, 1:] |= mask[:, :-1]
    grown[:, :-1] |= mask[:, 1:]
    return bool(np.isin(labels[grown & ~mask], [seg.TABLE, seg.BACKGROUND]).all())


@pytest.mark.parametrize("size", [64, 128])
def test_a_visible_sphere_centre_projects_onto_its_segment_centroid(make_env, size):
    """Spheres project to discs centred (to well under a pixel) on their centre's projection."""
    env = make_env("SOLD/ReachDistinct-v0", fast_render=True)
    errors = []
    for seed in range(12):
        _, info = env.reset(seed=seed)
        for _ in range(3):
            labels = env.render_segmentation(size=size)
            n = info["num_objects"]
            pixels = env.project(info["object_pos"][:n], size=size)
            for i in range(n):
                if _unoccluded(labels, seg.FIRST_OBJECT + i):
                    errors.append(np.linalg.norm(segment_centroid(labels, seg.FIRST_OBJECT + i) - pixels[i]))
            _, _, _, _, info = env.step(env.action_space.sample())
    assert len(errors) >= 30
    assert max(errors) <= 0.5 * size / 64  # measured: 0.27 px at 64×64
    assert np.median(errors) < 0.2 * size / 64


def test_the_grip_site_projects_onto_the_robot(make_env):
    """The grip site sits between the fingers: its pixel is at most a few pixels from a robot pixel."""
    env = make_env("SOLD/ReachSpecific-v0", fast_render=True)
    distances = []
    for seed in range(5):
        _, info = env.reset(seed=seed)
        for _ in range(5):
            labels = env.render_segmentation()
            x, y = env.project(info["grip_pos"])
            rows, cols = np.nonzero(labels == seg.ROBOT)
            distances.append(np.min(np.hypot(cols + 0.5 - x, rows + 0.5 - y)))
            _, _, _, _, info = env.step(env.action_space.sample())
    assert np.median(distances) < 1.0 and max(distances) < 5.0


def test_the_camera_axis_projects_to_the_image_centre_and_points_behind_to_nan(make_env):
    env = make_env("SOLD/ReachSpecific-v0")
    env.reset(seed=0)
    cam = env.model.camera("frontview").id
    position, rotation = env.data.cam_xpos[cam], env.data.cam_xmat[cam].reshape(3, 3)
    ahead = position - 0.7 * rotation[:, 2]  # the camera looks along its -z axis
    np.testing.assert_allclose(env.project(ahead), [32.0, 32.0], atol=1e-9)
    # one unit up in the camera frame at depth d moves the point up by focal / d pixels (hand-computed focal)
    focal = 32.0 / math.tan(math.radians(30.0))  # fovy 60°, 64 px
    up = ahead + 0.1 * rotation[:, 1]
    np.testing.assert_allclose(env.project(up), [32.0, 32.0 - focal * 0.1 / 0.7], atol=1e-9)
    behind = position + 0.5 * rotation[:, 2]
    assert np.isnan(env.project(behind)).all()
    batch = env.project(np.stack([ahead, up])[None])  # leading axes are kept
    assert batch.shape == (1, 2, 2)


def test_bad_camera_or_point_shape_is_refused(make_env):
    env = make_env("SOLD/ReachSpecific-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="camera"):
        env.project(np.zeros(3), camera="nope")
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        project_points(env.model, env.data, "frontview", np.zeros(2), 64)
    assert np.isnan(segment_centroid(np.zeros((4, 4), int), 7)).all()
