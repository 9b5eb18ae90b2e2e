"""The SOLD scene, built once per object kind with MjSpec and settled (decisions E8, E9).

One model holds the table, the Fetch robot, the cameras and ``MAX_OBJECTS`` objects (visual spheres for
Reach, free blocks for Push/Pick) plus, for blocks, the goal marker. Each env instance gets its own copy
of the compiled model (colours and activation are written into it) and restores the settled start state
on every reset; nothing is recompiled. Geometry: envs.md §3, §4.3.
"""

from __future__ import annotations

import copy
import functools
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from sold_envs.core import robot

ObjectKind = Literal["sphere", "block"]

MAX_OBJECTS = 5
TABLE_POS = (1.3, 0.75, 0.2)
TABLE_HALF_SIZE = (0.25, 0.35, 0.2)
TABLE_TOP_Z = TABLE_POS[2] + TABLE_HALF_SIZE[2]  # 0.40
SPHERE_RADIUS = 0.04  # Reach targets and distractors, and the Push/Pick goal marker
BLOCK_HALF_SIZE = 0.045  # 9 cm cubes
BLOCK_MASS = 2.0
N_SUBSTEPS = 20  # one simulator step = 20 MuJoCo steps of 2 ms
SIM_DT = N_SUBSTEPS * robot.TIMESTEP  # 0.04 s
GRIPPER_EXTRA_HEIGHT = 0.2
SETTLE_OFFSET = np.array([-0.498, 0.005, -0.431 + GRIPPER_EXTRA_HEIGHT])  # mocap start, from the grip site
GRIPPER_DOWN_QUAT = np.array([1.0, 0.0, 1.0, 0.0]) / np.sqrt(2.0)  # fingers pointing down (wxyz)
SETTLE_BLOCK_XY = (1.45, 1.0)  # where block 0 rests during the settle to measure the resting height
# Far below the scene, out of every camera's view; parked blocks float there (gravity compensated).
PARK_POS = np.array([[10.0 + i, 10.0, -10.0] for i in range(MAX_OBJECTS)])

GOAL_NAME = "goal"
TABLE_NAME = "table0"
CAMERAS = ("frontview", "topview")


def object_name(i: int) -> str:
    return f"object{i}"


@dataclass(frozen=True)
class SceneIds:
    """Indices into a compiled scene model, resolved by name (identical for every copy of the model)."""

    grip_site: int
    gripper_body: int
    mocap: int
    finger_qpos: np.ndarray  # (2,) qpos addresses of the finger slides
    finger_dof: np.ndarray  # (2,)
    finger_actuators: np.ndarray  # (2,)
    object_sites: np.ndarray  # (MAX_OBJECTS,) spheres; -1 for blocks
    object_bodies: np.ndarray  # (MAX_OBJECTS,) blocks; -1 for spheres
    object_geoms: np.ndarray  # (MAX_OBJECTS,) blocks; -1 for spheres
    object_qpos: np.ndarray  # (MAX_OBJECTS,) first qpos address of each block's free joint
    object_dof: np.ndarray  # (MAX_OBJECTS,) first dof address of each block's free joint
    goal_site: int  # -1 for Reach

    @staticmethod
    def resolve(model: mujoco.MjModel, kind: ObjectKind) -> SceneIds:
        def oid(obj: mujoco.mjtObj, name: str) -> int:
            index = mujoco.mj_name2id(model, obj, name)
            if index < 0:
                raise KeyError(f"the scene model has no {obj.name} named {name!r}")
            return index

        joints = [oid(mujoco.mjtObj.mjOBJ_JOINT, name) for name in robot.FINGER_JOINTS]
        none = np.full(MAX_OBJECTS, -1)
        names = [object_name(i) for i in range(MAX_OBJECTS)]
        if kind == "sphere":
            sites = np.array([oid(mujoco.mjtObj.mjOBJ_SITE, n) for n in names])
            bodies = geoms = qpos = dof = none
            goal = -1
        else:
            sites = none
            bodies = np.array([oid(mujoco.mjtObj.mjOBJ_BODY, n) for n in names])
            geoms = np.array([oid(mujoco.mjtObj.mjOBJ_GEOM, n) for n in names])
            free = model.body_jntadr[bodies]
            qpos, dof = model.jnt_qposadr[free], model.jnt_dofadr[free]
            goal = oid(mujoco.mjtObj.mjOBJ_SITE, GOAL_NAME)
        gripper_body = oid(mujoco.mjtObj.mjOBJ_BODY, robot.GRIPPER_BODY)
        return SceneIds(
            grip_site=oid(mujoco.mjtObj.mjOBJ_SITE, robot.GRIP_SITE),
            gripper_body=gripper_body,
            mocap=int(model.body_mocapid[oid(mujoco.mjtObj.mjOBJ_BODY, robot.MOCAP_BODY)]),
            finger_qpos=model.jnt_qposadr[joints],
            finger_dof=model.jnt_dofadr[joints],
            finger_actuators=np.array([oid(mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in robot.FINGER_JOINTS]),
            object_sites=sites,
            object_bodies=bodies,
            object_geoms=geoms,
            object_qpos=qpos,
            object_dof=dof,
            goal_site=goal,
        )


@dataclass(frozen=True)
class SceneTemplate:
    """A compiled, settled scene: copy ``model`` per env and restore the ``*0`` state on reset."""

    kind: ObjectKind
    model: mujoco.MjModel
    ids: SceneIds
    qpos0: np.ndarray
    qvel0: np.ndarray
    act0: np.ndarray
    mocap_pos0: np.ndarray
    mocap_quat0: np.ndarray
    grip0: np.ndarray  # (3,) grip-site position after the settle: the centre of all sampling boxes
    rest_height: float  # z of a block centre resting on the table (spheres: the table contact height)

    def new_model(self) -> mujoco.MjModel:
        return copy.copy(self.model)


@functools.cache
def scene_template(kind: ObjectKind) -> SceneTemplate:
    """Build, compile and settle the scene for ``kind`` once per process (about 0.15 s)."""
    if kind not in ("sphere", "block"):
        raise ValueError(f"object kind must be 'sphere' or 'block', got {kind!r}")
    spec = robot.fetch_spec()
    _add_table_cameras_light(spec)
    if kind == "sphere":
        _add_spheres(spec)
    else:
        _add_blocks(spec)
    model = spec.compile()
    ids = SceneIds.resolve(model, kind)
    return _settle(model, ids, kind)


def _add_table_cameras_light(spec: mujoco.MjSpec) -> None:
    world = spec.worldbody
    table = world.add_body(name=TABLE_NAME, pos=TABLE_POS)
    table.add_geom(name=TABLE_NAME, type=mujoco.mjtGeom.mjGEOM_BOX, size=TABLE_HALF_SIZE, material="table_mat")
    front = world.add_camera(name="frontview", pos=(1.9, 0.75, 0.8), fovy=60.0)
    front.alt.type = mujoco.mjtOrientation.mjORIENTATION_EULER
    front.alt.euler = (0.0, 1.0, 1.571)
    world.add_camera(name="topview", pos=(1.3, 0.75, 1.25), fovy=60.0)
    world.add_light(
        name="light0",
        directional=True,
        castshadow=False,
        pos=(0.0, 0.0, 4.0),
        dir=(0.0, 0.0, -1.0),
        ambient=(0.2, 0.2, 0.2),
        diffuse=(0.8, 0.8, 0.8),
        specular=(0.3, 0.3, 0.3),
    )


def _add_spheres(spec: mujoco.MjSpec) -> None:
    # Reach objects are sites: visual only, no physics (envs.md §3).
    for i in range(MAX_OBJECTS):
        spec.worldbody.add_site(
            name=object_name(i),
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=(SPHERE_RADIUS, SPHERE_RADIUS, SPHERE_RADIUS),
            pos=PARK_POS[i],
            rgba=(1.0, 1.0, 1.0, 1.0),
        )


def _add_blocks(spec: mujoco.MjSpec) -> None:
    # A colourless material carries the look (no specular highlight); the colour is the geom rgba.
    spec.add_material(name="sold:block", specular=0.0, shininess=0.5, reflectance=0.0, rgba=(1, 1, 1, 1))
    for i in range(MAX_OBJECTS):
        # gravcomp > 0 at compile time lets parked blocks be held still at run time (envs.md §7.2).
        body = spec.worldbody.add_body(name=object_name(i), pos=PARK_POS[i], gravcomp=1.0)
        body.add_freejoint(name=f"{object_name(i)}:joint").damping = 0.01
        body.add_geom(
            name=object_name(i),
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=(BLOCK_HALF_SIZE,) * 3,
            mass=BLOCK_MASS,
            condim=3,
            material="sold:block",
            rgba=(1.0, 1.0, 1.0, 1.0),
        )
    spec.worldbody.add_site(
        name=GOAL_NAME,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=(SPHERE_RADIUS,) * 3,
        pos=PARK_POS[0],
        rgba=(1.0, 0.0, 0.0, 1.0),
    )


def _settle(model: mujoco.MjModel, ids: SceneIds, kind: ObjectKind) -> SceneTemplate:
    """Run the Fetch start-up motion once (envs.md §4.3) and record the start state."""
    data = mujoco.MjData(model)
    for name, value in robot.BASE_SLIDES.items():
        data.joint(name).qpos[0] = value
    if kind == "block":
        # Block 0 rests on the table, away from the arm, to measure the resting height; the others stay
        # parked and gravity compensated.
        model.body_gravcomp[ids.object_bodies[0]] = 0.0
        data.qpos[ids.object_qpos[0] : ids.object_qpos[0] + 3] = (*SETTLE_BLOCK_XY, TABLE_TOP_Z + BLOCK_HALF_SIZE)
    mujoco.mj_forward(model, data)
    data.mocap_pos[ids.mocap] = data.site_xpos[ids.grip_site] + SETTLE_OFFSET
    data.mocap_quat[ids.mocap] = GRIPPER_DOWN_QUAT
    for _ in range(10):
        mujoco.mj_step(model, data, nstep=N_SUBSTEPS)
    mujoco.mj_forward(model, data)
    grip0 = data.site_xpos[ids.grip_site].copy()
    if kind == "block":
        rest_height = float(data.xpos[ids.object_bodies[0]][2])
        model.body_gravcomp[ids.object_bodies[0]] = 1.0
        qa = ids.object_qpos[0]
        data.qpos[qa : qa + 7] = (*PARK_POS[0], 1.0, 0.0, 0.0, 0.0)
        da = ids.object_dof[0]
        data.qvel[da : da + 6] = 0.0
    else:
        rest_height = TABLE_TOP_Z + SPHERE_RADIUS
    state = {name: getattr(data, name).copy() for name in ("qpos", "qvel", "act", "mocap_pos", "mocap_quat")}
    for array in (*state.values(), grip0):
        array.setflags(write=False)
    return SceneTemplate(
        kind=kind,
        model=model,
        ids=ids,
        qpos0=state["qpos"],
        qvel0=state["qvel"],
        act0=state["act"],
        mocap_pos0=state["mocap_pos"],
        mocap_quat0=state["mocap_quat"],
        grip0=grip0,
        rest_height=rest_height,
    )
