"""The MUJOCO_GL rule (decision E13): choose EGL on headless machines, never override the user."""

from __future__ import annotations

import os
from collections.abc import MutableMapping


def apply_mujoco_gl_default(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Set ``MUJOCO_GL=egl`` when it is unset and no display is present; return the value in effect.

    MuJoCo reads the variable once, at its first import, so this must run before anything imports
    ``mujoco``. A value the user set (even an empty one) is left alone.
    """
    env = os.environ if environ is None else environ
    if "MUJOCO_GL" not in env and not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        env["MUJOCO_GL"] = "egl"
    return env.get("MUJOCO_GL")
