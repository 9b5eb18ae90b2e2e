"""The Fetch robot, loaded from the installed gymnasium-robotics package and patched (decision E9).

Nothing is vendored: the MJCF and meshes are read from gymnasium-robotics' ``envs/assets`` folder at run
time (MIT licence, Farama Foundation), located without importing the package (its import registers a
hundred envs and prints a notice). The patches give the fingers of the SOLD suite's Fetch (envs.md §7.1)
and hide the mocap marker geoms.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np

ROBOT_PREFIX = "robot0:"
GRIP_SITE = "robot0:grip"
GRIPPER_BODY = "robot0:gripper_link"
MOCAP_BODY = "robot0:mocap"
FINGER_JOINTS = ("robot0:r_gripper_finger_joint", "robot0:l_gripper_finger_joint")
BASE_SLIDES = {"robot0:slide0": 0.405, "robot0:slide1": 0.48, "robot0:slide2": 0.0}  # envs.md §3

TIMESTEP = 0.002  # MuJoCo step of the Fetch envs (seconds)
HIDDEN_GROUP = 5  # a geom/site group that the renderers never draw (groups 3-5 are off by default)
FINGER_RANGE = (0.0, 0.0625)  # the SOLD fork opens each finger to 6.25 cm (gymnasium-robotics: 5 cm)
FINGER_HALF_SIZE = (0.05775, 0.021, 0.02025)
FINGER_OFFSET_Y = 0.005  # right finger geom at +y, left at -y, in the finger body frame
FINGER_RGBA = (0.1, 0.1, 0.1, 1.0)

# Top level of the scene: our own compiler/option settings, the two finger actuators of the Fetch
# env (position servos, kp 30000, ctrl in [0, 0.2]; envs.md §4.2), and the robot from the package.
_TOP_LEVEL = """<mujoco model="sold-fetch">
  <compiler angle="radian" meshdir="{meshdir}" texturedir="{texturedir}"/>
  <option timestep="{timestep}"><flag warmstart="enable"/></option>
  <include file="{shared}"/>
  <worldbody><include file="{robot}"/></worldbody>
  <actuator>
    <position name="robot0:l_gripper_finger_joint" joint="robot0:l_gripper_finger_joint"
              kp="30000" ctrllimited="true" ctrlrange="0 0.2"/>
    <position name="robot0:r_gripper_finger_joint" joint="robot0:r_gripper_finger_joint"
              kp="30000" ctrllimited="true" ctrlrange="0 0.2"/>
  </actuator>
</mujoco>
"""


class FetchAssetsNotFound(RuntimeError):
    """gymnasium-robotics, which provides the Fetch MJCF and meshes, is missing or incomplete."""


def fetch_assets_dir() -> Path:
    """The ``envs/assets`` folder of the installed gymnasium-robotics, checked for the files we use."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise FetchAssetsNotFound(
            "sold_envs loads the Fetch robot from gymnasium-robotics, which is not installed: "
            "pip install 'gymnasium-robotics>=1.4'"
        )
    root = Path(next(iter(spec.submodule_search_locations))) / "envs" / "assets"
    needed = [root / "fetch" / "shared.xml", root / "fetch" / "robot.xml", root / "stls" / "fetch"]
    missing = [str(p) for p in needed if not p.exists()]
    if missing:
        raise FetchAssetsNotFound(f"gymnasium-robotics is installed but lacks {missing}")
    return root


def fetch_spec() -> mujoco.MjSpec:
    """An MjSpec of the patched Fetch robot with its finger actuators; the scene is added by the caller."""
    root = fetch_assets_dir()
    xml = _TOP_LEVEL.format(
        timestep=TIMESTEP,
        meshdir=root / "stls" / "fetch",
        texturedir=root / "textures",
        shared=root / "fetch" / "shared.xml",
        robot=root / "fetch" / "robot.xml",
    )
    spec = mujoco.MjSpec.from_string(xml)
    _patch_fingers(spec)
    _hide_mocap_markers(spec)
    _zero_weld_relpose(spec)
    return spec


def _patch_fingers(spec: mujoco.MjSpec) -> None:
    for side, sign in (("r", 1.0), ("l", -1.0)):
        joint = spec.joint(f"robot0:{side}_gripper_finger_joint")
        joint.range = FINGER_RANGE
        geom = spec.geom(f"robot0:{side}_gripper_finger_link")
        geom.size = FINGER_HALF_SIZE
        geom.pos = (0.0, sign * FINGER_OFFSET_Y, 0.0)
        geom.rgba = FINGER_RGBA


def _hide_mocap_markers(spec: mujoco.MjSpec) -> None:
    for geom in spec.body(MOCAP_BODY).geoms:
        geom.rgba = (0.0, 0.0, 0.0, 0.0)
        geom.group = HIDDEN_GROUP
    spec.site(GRIP_SITE).group = HIDDEN_GROUP


def _zero_weld_relpose(spec: mujoco.MjSpec) -> None:
    # Weld data: anchor (3), relative pose position (3) and quaternion (4), torque scale. A non-zero
    # quaternion makes MuJoCo use the given pose instead of the one at qpos0 (Fetch zeroes it at run time).
    (weld,) = [e for e in spec.equalities if e.type == mujoco.mjtEq.mjEQ_WELD]
    data = np.array(weld.data)
    data[3:10] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    weld.data = data
