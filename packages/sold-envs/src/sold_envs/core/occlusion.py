"""Find static robot geoms that the table hides from a fixed camera, so renderers can skip them.

The Fetch base carries two dense meshes (the e-stop and the laser, about 15k of the robot's 34k
triangles) that sit behind the table as seen from ``frontview``; drawing them costs about 40 % of a 64x64
frame on a software renderer and changes no pixel. The test is exact, not sampled: the set of points
whose line of sight from the camera crosses a convex box is convex, so a mesh whose every vertex lies
behind the (slightly shrunk) table box is hidden entirely, at any arm pose.
"""

from __future__ import annotations

import mujoco
import numpy as np

from sold_envs.core.robot import BASE_SLIDES

CULLED_GROUP = 4  # static geoms hidden from the observation camera (moved to this geom group)

MARGIN = 0.005  # the occluder is shrunk by 5 mm per side, so tiny base drift cannot reveal a culled mesh


def _static_bodies(model: mujoco.MjModel) -> np.ndarray:
    """Bodies whose pose depends on no joint other than the (immobile) base slides."""
    slides = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in BASE_SLIDES}
    static = np.zeros(model.nbody, dtype=bool)
    static[0] = True
    for body in range(1, model.nbody):  # parents come before children in MuJoCo's body order
        joints = range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body])
        own_ok = all(j in slides for j in joints) and not model.body_mocapid[body] >= 0
        static[body] = own_ok and static[model.body_parentid[body]]
    return static


def _behind_box(eye: np.ndarray, points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) whether the segment eye -> point crosses the box [lo, hi] before reaching the point."""
    direction = points - eye  # (N, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - eye) / direction
        t2 = (hi - eye) / direction
    t_near = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
    t_far = np.where(np.isnan(t1), np.inf, np.maximum(t1, t2))
    # Axes where the segment runs parallel to a slab: inside the slab is fine, outside means a miss.
    parallel = direction == 0
    inside = (eye >= lo) & (eye <= hi)
    t_near = np.where(parallel, np.where(inside, -np.inf, np.inf), t_near)
    t_far = np.where(parallel, np.where(inside, np.inf, -np.inf), t_far)
    enter = t_near.max(axis=1)
    leave = t_far.min(axis=1)
    return (enter <= leave) & (enter >= 0.0) & (enter < 1.0)


def occluded_static_geoms(model: mujoco.MjModel, data: mujoco.MjData, camera: int, occluder_geom: int) -> np.ndarray:
    """Ids of static mesh geoms entirely hidden behind the box geom ``occluder_geom`` from ``camera``.

    Only a camera fixed in the world qualifies (a camera on a moving body returns an empty array);
    ``data`` must hold a forward-computed state.
    """
    if model.cam_bodyid[camera] != 0 or model.cam_mode[camera] != mujoco.mjtCamLight.mjCAMLIGHT_FIXED:
        return np.zeros(0, dtype=int)
    if model.geom_type[occluder_geom] != mujoco.mjtGeom.mjGEOM_BOX:
        raise ValueError("the occluder must be a box")
    if not np.allclose(data.geom_xmat[occluder_geom].reshape(3, 3), np.eye(3)):
        raise ValueError("the occluder box must be axis-aligned")
    half = model.geom_size[occluder_geom] - MARGIN
    lo, hi = data.geom_xpos[occluder_geom] - half, data.geom_xpos[occluder_geom] + half
    eye = data.cam_xpos[camera]
    static = _static_bodies(model)
    hidden = []
    for geom in np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_MESH):
        if not static[model.geom_bodyid[geom]]:
            continue
        mesh = model.geom_dataid[geom]
        start = model.mesh_vertadr[mesh]
        local = model.mesh_vert[start : start + model.mesh_vertnum[mesh]]  # (V, 3) in the geom frame
        world = data.geom_xpos[geom] + local @ data.geom_xmat[geom].reshape(3, 3).T
        if _behind_box(eye, world, lo, hi).all():
            hidden.append(int(geom))
    return np.array(hidden, dtype=int)
