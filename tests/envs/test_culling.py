"""Skipping table-occluded static meshes changes no pixel (sold_envs.core.occlusion)."""

from __future__ import annotations

import numpy as np
import pytest

from sold_envs.core import occlusion
from sold_envs.core.occlusion import CULLED_GROUP
from sold_envs.core.rendering import Renderer


def test_only_world_cameras_cull(make_env):
    env = make_env("SOLD/PushSpecific-v0")
    table = env.model.geom("table0").id
    front = occlusion.occluded_static_geoms(env.model, env.data, env.model.camera("frontview").id, table)
    names = {env.model.geom(g).name for g in front}
    assert "robot0:laser_link" in names
    assert all(env.model.body(env.model.geom_bodyid[g]).name.startswith("robot0:") for g in front)
    moving = env.model.camera("gripper_camera_rgb").id
    assert occlusion.occluded_static_geoms(env.model, env.data, moving, table).size == 0


@pytest.mark.parametrize("env_id", ["SOLD/ReachSpecific-v0", "SOLD/PickDistinct-v0"])
@pytest.mark.parametrize("size", [64, 128])
def test_culled_frames_equal_full_frames(make_env, env_id, size):
    env = make_env(env_id, image_size=size)
    culled = env.model.geom_group == CULLED_GROUP
    assert culled.any()
    full = Renderer(env.model, size, size, "frontview", msaa_samples=4, show_group=CULLED_GROUP)
    try:
        rng = np.random.default_rng(0)
        for seed in range(4):
            obs, _ = env.reset(seed=seed)
            frames = [(obs, full.render(env.data))]
            for _ in range(12):
                obs, *_ = env.step(rng.uniform(-1, 1, 4))
                frames.append((obs, full.render(env.data)))
            for ours, reference in frames:
                np.testing.assert_array_equal(ours, reference)
        # Sanity: the culled meshes are in the camera's view, so with every other geom hidden the
        # comparison renderer draws them and the observation renderer does not.
        env.model.geom_group[~culled] = 5
        env.model.site_group[:] = 5
        assert not np.array_equal(env._observe(), full.render(env.data))
    finally:
        full.close()
