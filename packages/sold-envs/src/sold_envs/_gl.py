"""The MUJOCO_GL rule (decision E13): choose EGL on headless machines, never override the user."""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping

# Whether mujoco was already imported when sold_envs applied the rule (then the rule came too late).
MUJOCO_IMPORTED_FIRST = False


def apply_mujoco_gl_default(environ: MutableMapping[str, str] | None = None) -> str | None:
    """Set ``MUJOCO_GL=egl`` when it is unset and no display is present; return the value in effect.

    MuJoCo reads the variable once, at its first import, so this must run before anything imports
    ``mujoco``. A value the user set (even an empty one) is left alone.
    """
    global MUJOCO_IMPORTED_FIRST
    env = os.environ if environ is None else environ
    if environ is None:
        MUJOCO_IMPORTED_FIRST = "mujoco" in sys.modules
        if MUJOCO_IMPORTED_FIRST:
            return env.get("MUJOCO_GL")  # too late: mujoco has chosen its backend already
    if "MUJOCO_GL" not in env and not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        env["MUJOCO_GL"] = "egl"
    return env.get("MUJOCO_GL")


def gl_failure_help() -> str:
    """What to tell a user whose GL context could not be created."""
    backend = os.environ.get("MUJOCO_GL")
    text = f"MuJoCo could not create an OpenGL context (MUJOCO_GL={backend!r})."
    if MUJOCO_IMPORTED_FIRST and backend is None:
        text += (
            " mujoco was imported before sold_envs, so sold_envs could not choose EGL for this headless"
            " machine: import sold_envs first, or set MUJOCO_GL=egl before starting Python."
        )
    else:
        text += " Without a display use MUJOCO_GL=egl (or osmesa), set before mujoco is imported."
    return text
