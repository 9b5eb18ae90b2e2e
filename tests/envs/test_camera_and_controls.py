"""What a regression of the scene or the controls would change, pinned to envs.md's numbers.

The camera (§3.2) by the compiled model and by landmarks of the frame it renders (§3.3), the lighting
(no shadows, §3.2), the action response (§4.1, §4.2), and reward and success recomputed from MjData
itself rather than from the env's state snapshot (§5).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from envs_helpers import REACH_IDS, TASK_IDS

# envs.md §3.2: the frontview camera as compiled by MuJoCo.
FRONTVIEW_POS = (1.9, 0.75, 0.8)
FRONTVIEW_QUAT = (0.62048, 0.33904, 0.33897, 0.62061)  # (w, x, y, z)
FRONTVIEW_FOVY = 60.0
SKY_RGB = np.array([0.44, 0.85, 0.56]) * 255  # §3.2: the skybox, rgb1 (rgb2 differs by 0.02)
# §3.3, 64x64 frontview: the table's far edge (x = 1.05) at row ~25, near edge (x = 1.55) at row ~48,
# the gripper at about column 32, row 25.
FAR_EDGE_ROW, NEAR_EDGE_ROW, GRIPPER_COLUMN = 25, 48, 32
# §4.1: a full command moves the grip site 0.030 m on the first simulator step, then 0.031-0.033 m.
FIRST_STEP = 0.030
LATER_STEP = (0.031, 0.033)


def _site(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)


@pytest.mark.parametrize("env_id", ["SOLD/ReachSpecific-v0", "SOLD/PickDistinct-v0"])
def test_frontview_pose_and_fovy_in_the_compiled_model(make_env, env_id):
    env = make_env(env_id)
    camera = env.model.camera("frontview")
    np.testing.assert_allclose(env.model.cam_pos[camera.id], FRONTVIEW_POS, atol=1e-9)
    np.testing.assert_allclose(env.model.cam_quat[camera.id], FRONTVIEW_QUAT, atol=5e-5)
    assert env.model.cam_fovy[camera.id] == FRONTVIEW_FOVY
    assert env.camera == "frontview"
    # Looks along -x, pitched 32.7 degrees below the horizon, image-right is world +y (§3.2).
    env.reset(seed=0)
    xmat = env.data.cam_xmat[camera.id].reshape(3, 3)  # columns: camera x (right), y (up), z (backward)
    np.testing.assert_allclose(xmat[:, 0], (0.0, 1.0, 0.0), atol=1e-3)
    forward = -xmat[:, 2]
    assert forward[0] < 0 and math.degrees(math.asin(-forward[2])) == pytest.approx(32.7, abs=0.1)


def _static_frame(env) -> np.ndarray:
    """An observation of the start pose with the objects hidden: table, robot and sky only."""
    env.reset(seed=0, options={"num_distractors": 0})
    env.model.site_rgba[env.ids.object_sites, 3] = 0.0
    return env.step(np.zeros(4))[0].astype(int)  # a zero command holds the pose


def test_frame_is_upright_by_landmarks(make_env):
    frame = _static_frame(make_env("SOLD/ReachSpecific-v0", action_repeat=1))
    # Sky at the top: the light green skybox fills the top rows outside the robot.
    top = frame[:3].reshape(-1, 3)
    sky = np.abs(top - SKY_RGB).max(axis=1) < 25
    assert sky.mean() > 0.6
    # The white table top between its far and near edges; below it the grey front face, no white.
    white = (frame.min(axis=2) > 200) & (np.ptp(frame, axis=2) < 20)
    rows = white.mean(axis=1)
    far = int(np.argmax(rows[10:] > 0.25)) + 10  # first table row below the robot's shoulder
    near = int(np.nonzero(rows > 0.9)[0].max()) + 1  # first row below the table top
    assert abs(far - FAR_EDGE_ROW) <= 1, f"far edge at row {far}"
    assert abs(near - NEAR_EDGE_ROW) <= 1, f"near edge at row {near}"
    assert rows[near + 1 :].max() == 0.0 and rows[:near].mean() < rows[far:near].mean()
    face = frame[near + 2 :].reshape(-1, 3)
    assert np.ptp(face.mean(axis=0)) < 10 and 100 < face.mean() < 200  # grey
    # The gripper's dark fingers near the centre column, in the upper half, around the far edge.
    dark_rows, dark_cols = np.nonzero(frame.max(axis=2) < 60)
    assert len(dark_cols) > 20
    assert abs(dark_cols.mean() - GRIPPER_COLUMN) < 5
    assert 12 < dark_rows.mean() < FAR_EDGE_ROW + 5


@pytest.mark.parametrize("env_id", ["SOLD/ReachSpecific-v0", "SOLD/PushSpecific-v0"])
def test_no_shadows(make_env, env_id):
    """§3.2: one directional light without shadows (plus the headlight, which never casts any)."""
    env = make_env(env_id, render_mode="rgb_array", render_size=64)
    assert env.model.nlight == 1 and not env.model.light_castshadow.any()
    assert env.model.light_directional.all()
    env.reset(seed=2)
    for _ in range(3):
        env.step(np.array([0.0, 0.0, -1.0, 0.0]))  # the gripper low over the table, where a shadow would fall
    frame = env.render()
    env.model.light_castshadow[:] = 0  # a frame without any shadow is the same frame
    np.testing.assert_array_equal(env.render(), frame)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_action_response_of_a_full_command(make_env, axis, sign):
    """§4.1: 0.05 m of mocap motion per simulator step gives 0.030 m, then 0.031-0.033 m of grip motion."""
    env = make_env("SOLD/ReachSpecific-v0", action_repeat=1, fast_render=True)
    env.reset(seed=0)
    grip = _site(env.model, "robot0:grip")
    action = np.zeros(4)
    action[axis] = sign
    moves = []
    for _ in range(3):
        before = env.data.site_xpos[grip].copy()
        env.step(action)
        delta = env.data.site_xpos[grip] - before
        moves.append(sign * delta[axis])
        others = np.delete(delta, axis)
        assert np.abs(others).max() < 0.004  # the motion is along the commanded axis
    assert moves[0] == pytest.approx(FIRST_STEP, abs=0.002)
    assert all(LATER_STEP[0] - 0.002 <= m <= LATER_STEP[1] + 0.002 for m in moves[1:]), moves


def test_pick_fingers_open_within_three_steps(make_env):
    """§4.2: a full open command reaches the fork's joint limit (0.0625 m per finger) in about 2 steps."""
    env = make_env("SOLD/PickSpecific-v0", action_repeat=1, fast_render=True)
    env.reset(seed=0)
    openings = [env.step(np.array([0.0, 0.0, 0.0, 1.0]))[4]["gripper_qpos"].min() for _ in range(3)]
    assert openings[0] > 0.0 and openings[-1] == pytest.approx(0.0625, abs=2e-3)
    closings = [env.step(np.array([0.0, 0.0, 0.0, -1.0]))[4]["gripper_qpos"].max() for _ in range(3)]
    assert closings[-1] < 0.005


def _from_mjdata(env, reach: bool) -> tuple[float, bool]:
    """The paper's reward and success (§5) from positions read out of MjData by name."""
    model, data = env.model, env.data
    grip = data.site_xpos[_site(model, "robot0:grip")]
    if reach:
        target = data.site_xpos[_site(model, "object0")]  # the target sphere (object 0)
        d = np.linalg.norm(grip - target)
        return math.exp(-20.0 * d), bool(d < 0.05)
    block = data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object0")]  # the target block
    goal = data.site_xpos[_site(model, "goal")]
    d_goal = np.linalg.norm(block - goal)
    reward = 0.9 * math.exp(-20.0 * d_goal) + 0.1 * math.exp(-10.0 * np.linalg.norm(grip - block))
    return reward, bool(d_goal < 0.05)


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_reward_and_success_recomputed_from_mjdata(make_env, env_id):
    env = make_env(env_id, action_repeat=1, fast_render=True)
    reach = env_id in REACH_IDS
    _, info = env.reset(seed=21)
    assert _from_mjdata(env, reach)[1] == info["success"]
    rng = np.random.default_rng(3)
    for t in range(20):
        # Toward the target half of the time, so that rewards near 1 (and successes) occur too.
        toward = np.clip(20 * (info["target_pos"] - info["grip_pos"]), -1, 1)
        action = np.append(toward, 0.0) if t % 2 == 0 else rng.uniform(-1, 1, 4)
        _, reward, _, _, info = env.step(action)
        expected, success = _from_mjdata(env, reach)
        assert reward == pytest.approx(expected, abs=1e-12)
        assert info["success"] is success
