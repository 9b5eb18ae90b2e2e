"""Off-screen rendering with MuJoCo's low-level API: RGB frames and instance segmentation.

Each ``Renderer`` owns its GL context and makes it current on every call, so renderers of different
models can be interleaved in one thread (envs.md §8.6). Compared with ``mujoco.Renderer`` it skips the
150 % font atlas (about 0.1 s per context on a software renderer), writes into a preallocated buffer,
and sizes the off-screen framebuffer to the image, which keeps the per-frame cost of MSAA small.
"""

from __future__ import annotations

import atexit
import ctypes
import os
import weakref

import mujoco
import numpy as np

from sold_envs import _gl

_LIVE: weakref.WeakSet[Renderer] = weakref.WeakSet()
_ATEXIT_REGISTERED = False


class ForkedRenderingError(RuntimeError):
    """Rendering was asked for in a process forked after its parent had created an OpenGL context."""


def live_renderers() -> int:
    """Number of renderers whose GL resources have not been freed (used by leak tests)."""
    return sum(1 for r in _LIVE if not r.closed)


def _close_all() -> None:
    for renderer in list(_LIVE):
        renderer.close()


def _orphan_inherited() -> None:
    """In a forked child: give up the renderers copied from the parent without touching their GL state."""
    for renderer in list(_LIVE):
        renderer._orphan()


os.register_at_fork(after_in_child=_orphan_inherited)


class Renderer:
    """Renders one model from one camera into (H, W, 3) uint8 frames, or (H, W) segment ids.

    Args:
        model: the model to draw. Its off-screen buffer size, MSAA samples and shadow map size are read
            by MuJoCo when the GL resources are created; they are set for that moment and restored.
        height, width: image size in pixels.
        camera: a camera name or id of ``model``.
        msaa_samples: multisampling samples (0 turns it off); ``None`` keeps the model's setting.
            Segmentation always renders without it.
        shadow_size: shadow map size (0 turns shadows off); ``None`` keeps the model's setting.
        scene_flags: MuJoCo render flags (``mjtRndFlag``) to set, e.g. reflections or the skybox off.
        segmentation: render segment ids instead of colours.
        show_group: also draw this geom group, which MuJoCo hides by default (groups 3-5).
        flip: flip frames vertically (Meta-World's corner cameras are upside down in image order).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        height: int,
        width: int,
        camera: str | int,
        msaa_samples: int | None = 4,
        shadow_size: int | None = None,
        scene_flags: dict[int, bool] | None = None,
        segmentation: bool = False,
        show_group: int | None = None,
        flip: bool = False,
    ) -> None:
        global _ATEXIT_REGISTERED
        self.closed, self.orphaned = True, False
        if _gl.FORKED_AFTER_GL:
            raise ForkedRenderingError(_gl.fork_failure_help())
        cam_id = camera if isinstance(camera, int) else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if not 0 <= cam_id < model.ncam:
            raise ValueError(f"unknown camera {camera!r}")
        self.height, self.width = int(height), int(width)
        self.segmentation, self.flip = segmentation, flip
        vis = model.vis
        saved = (vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples, vis.quality.shadowsize)
        vis.global_.offwidth, vis.global_.offheight = self.width, self.height
        if segmentation:
            vis.quality.offsamples = 0  # blended ids at edges would decode to wrong objects
        elif msaa_samples is not None:
            vis.quality.offsamples = int(msaa_samples)
        if shadow_size is not None:
            vis.quality.shadowsize = int(shadow_size)
        try:
            self._gl = mujoco.GLContext(self.width, self.height)
            self._gl.make_current()
            self._con = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50.value)
        except Exception as error:  # mujoco.FatalError, or the GL backend's own error types
            raise RuntimeError(_gl.gl_failure_help()) from error
        finally:
            vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples, vis.quality.shadowsize = saved
        _gl.GL_CONTEXT_CREATED = True
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)
        self.closed = False
        _LIVE.add(self)
        if not _ATEXIT_REGISTERED:
            # Registered after MuJoCo's own EGL atexit hook, so it runs first (atexit is LIFO) and
            # envs that were never closed do not print EGL errors at interpreter exit.
            atexit.register(_close_all)
            _ATEXIT_REGISTERED = True
        self._model = model
        self._scene = mujoco.MjvScene(model, maxgeom=max(200, 2 * (model.ngeom + model.nsite)))
        self._option = mujoco.MjvOption()
        if show_group is not None:
            self._option.geomgroup[show_group] = 1
        self._perturb = mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._camera.fixedcamid = cam_id
        for flag, value in (scene_flags or {}).items():
            self._scene.flags[flag] = value
        if segmentation:
            self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
            self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._buffer = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def _draw(self, data: mujoco.MjData) -> np.ndarray:
        if self.orphaned:
            raise ForkedRenderingError(_gl.fork_failure_help())
        if self.closed:
            raise RuntimeError("render called after close()")
        mujoco.mjv_updateScene(
            self._model, data, self._option, self._perturb, self._camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        self._gl.make_current()
        mujoco.mjr_render(self._rect, self._scene, self._con)
        mujoco.mjr_readPixels(self._buffer, None, self._rect, self._con)
        return self._buffer

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """A new (H, W, 3) uint8 frame in image order (OpenGL rows are bottom-up), flipped if asked."""
        pixels = self._draw(data)
        return pixels.copy() if self.flip else pixels[::-1].copy()

    def render_objects(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel (object type, object id) as two (H, W) int32 arrays; background is (-1, -1)."""
        if not self.segmentation:
            raise RuntimeError("this renderer was not created with segmentation=True")
        pixels = self._draw(data)
        pixels = (pixels if self.flip else pixels[::-1]).astype(np.int32)
        segid = pixels[..., 0] + (pixels[..., 1] << 8) + (pixels[..., 2] << 16)  # 0 = nothing drawn
        n = self._scene.ngeom
        types = np.full(n + 1, -1, dtype=np.int32)
        ids = np.full(n + 1, -1, dtype=np.int32)
        for geom in self._scene.geoms[:n]:
            if geom.segid >= 0:
                types[geom.segid + 1] = geom.objtype
                ids[geom.segid + 1] = geom.objid
        if segid.max() > n:
            raise RuntimeError("segmentation frame holds ids that are not in the scene")
        return types[segid], ids[segid]

    def close(self) -> None:
        """Free the GL resources; safe to call twice, and on an object whose construction failed."""
        if getattr(self, "closed", True):
            return
        self.closed = True
        try:
            self._gl.make_current()
            self._con.free()
            self._gl.free()
        except Exception:
            pass
        self._con = None
        self._gl = None

    def _orphan(self) -> None:
        """Drop this renderer in a forked child. Its GL context and MjrContext belong to the parent's driver
        state: freeing them there can block forever, so they are leaked on purpose (one extra reference each,
        never released, so not even interpreter shutdown runs their destructors)."""
        if getattr(self, "closed", True):
            return
        for resource in (self._gl, self._con):
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(resource))
        self._gl = self._con = None
        self.closed, self.orphaned = True, True

    def __deepcopy__(self, memo: dict) -> Renderer:
        # A GL context cannot be copied; refusing here keeps deepcopy from leaving a half-built Renderer.
        # The envs leave their renderers out of copies and build new ones on demand.
        raise TypeError("a Renderer owns a GL context and cannot be copied; make a new one")

    def __reduce_ex__(self, protocol: object) -> object:
        raise TypeError("a Renderer owns a GL context and cannot be pickled; make a new one")

    def __del__(self) -> None:
        self.close()
