"""The MUJOCO_GL rule (decision E13): choose EGL on headless machines, never override the user."""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping

# Whether mujoco was already imported when sold_envs applied the rule (then the rule came too late).
MUJOCO_IMPORTED_FIRST = False
# Set by sold_envs' renderers once this process has created an OpenGL context.
GL_CONTEXT_CREATED = False
# True in a process forked from one that had an OpenGL context: such a process cannot render (see below).
FORKED_AFTER_GL = False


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


def _egl_display_initialised() -> bool:
    """Whether MuJoCo's EGL backend opened its display in this process (any library's renderer does that)."""
    egl = sys.modules.get("mujoco.egl")
    return egl is not None and getattr(egl, "EGL_DISPLAY", None) is not None


def _mark_fork_after_gl() -> None:
    global FORKED_AFTER_GL
    FORKED_AFTER_GL = FORKED_AFTER_GL or GL_CONTEXT_CREATED or _egl_display_initialised()


# A forked child inherits the parent's GL driver state but not the driver's threads: with Mesa's llvmpipe
# every GL call there, even creating a new context, waits forever for them (the hang of
# AsyncVectorEnv(context="fork") after the parent rendered). The child is marked here and refuses to render.
os.register_at_fork(after_in_child=_mark_fork_after_gl)


def fork_failure_help() -> str:
    """What to tell a user who renders in a process forked after its parent created a GL context."""
    return (
        "this process was forked (e.g. by gymnasium.vector.AsyncVectorEnv with context='fork', the Linux default) "
        "from a process that had already created an OpenGL context, and a GL driver does not survive fork: "
        "rendering here would hang. Start the workers with context='spawn' (or 'forkserver'): "
        "gymnasium.vector.AsyncVectorEnv(env_fns, context='spawn'), or gymnasium.make_vec(id, num_envs, "
        "vectorization_mode='async', vector_kwargs={'context': 'spawn'}); or create the vector env before the "
        "parent renders anything."
    )
