"""Ground-truth segmentation: documented ids only, ids match the objects drawn in the RGB frame."""

from __future__ import annotations

import numpy as np
import pytest
from envs_helpers import BLOCK_IDS, REACH_IDS, TASK_IDS, active

from sold_envs.core import segmentation as seg


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_documented_ids_only_and_inactive_objects_never_drawn(make_env, env_id):
    env = make_env(env_id, fast_render=True)
    target_visible = 0
    for seed in range(30):
        _, info = env.reset(seed=seed)
        labels = env.render_segmentation()
        assert labels.shape == (64, 64) and labels.dtype == np.int32
        n = info["num_distractors"] + 1
        allowed = {seg.BACKGROUND, seg.TABLE, seg.ROBOT, *range(seg.FIRST_OBJECT, seg.FIRST_OBJECT + n)}
        if env_id in BLOCK_IDS:
            allowed.add(seg.GOAL)
        present = set(np.unique(labels).tolist())
        assert present <= allowed, f"seed {seed}: unexpected ids {present - allowed}"
        assert {seg.TABLE, seg.ROBOT, seg.BACKGROUND} <= present
        target_visible += seg.FIRST_OBJECT in present
    assert target_visible >= 25  # the target is visible in most initial frames


@pytest.mark.parametrize("env_id", ["SOLD/ReachDistinctGroups-v0", "SOLD/PushSpecific-v0", "SOLD/PickDistinct-v0"])
def test_ids_match_the_objects_in_the_frame(make_env, env_id):
    """Pixels labelled object i have object i's colour in the (MSAA-free) RGB frame of the same state."""
    env = make_env(env_id, fast_render=True)
    for seed in range(10):
        obs, info = env.reset(seed=seed)
        labels = env.render_segmentation()
        for i, rgb in enumerate(active(info, "object_rgb")):
            mask = labels == seg.FIRST_OBJECT + i
            if mask.sum() < 4:
                continue  # hidden behind the robot or another object
            pixels = obs[mask].astype(float) / 255
            # Shading scales a colour: it stays close in direction to the object's rgb (or is dark).
            brightest = pixels[np.argsort(pixels.sum(axis=1))[-max(1, mask.sum() // 3) :]].mean(axis=0)
            distance = np.abs(brightest / max(brightest.max(), 1e-6) - rgb / max(rgb.max(), 1e-6)).max()
            assert distance < 0.25, f"seed {seed}: object {i} pixels look {brightest}, expected {rgb}"


def test_goal_marker_and_reach_target_ids(make_env):
    push = make_env(BLOCK_IDS[0], fast_render=True)
    push.reset(seed=2)
    assert seg.GOAL in push.render_segmentation(size=128)
    reach = make_env(REACH_IDS[0], fast_render=True)
    reach.reset(seed=2)
    assert seg.GOAL not in reach.render_segmentation(camera="topview", size=96)


def test_every_model_element_has_a_documented_id(make_env):
    for env_id in (REACH_IDS[0], BLOCK_IDS[0]):
        env = make_env(env_id)
        labels = env.labels
        visible_geoms = env.model.geom_group < 3
        assert np.all(labels.geom[visible_geoms] >= 0)
        visible_sites = env.model.site_group < 3
        assert np.all(labels.site[visible_sites] >= 0)
        # mocap markers are hidden: never drawn
        mocap = env.model.body("robot0:mocap").id
        assert np.all(env.model.geom_group[env.model.geom_bodyid == mocap] >= 3)
