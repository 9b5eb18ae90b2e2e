"""sold-envs: the SOLD relational-manipulation suite as Gymnasium environments.

``import sold_envs`` registers the ids (``SOLD/ReachSpecific-v0`` ... ``SOLD/PickDistinct-v0``); then
``gymnasium.make("SOLD/PickDistinct-v0")``. ``sold_envs.make`` does the same with an error listing the
valid ids for unknown ones.
"""

from sold_envs._gl import apply_mujoco_gl_default

apply_mujoco_gl_default()  # before anything imports mujoco (decision E13)

from sold_envs.registration import UnknownEnvError, make, register_all, registered_ids  # noqa: E402
from sold_envs.suites.catalog import WRAPPERS, WrapperSpec  # noqa: E402
from sold_envs.tasks.catalog import TASKS, TaskSpec  # noqa: E402

__version__ = "0.1.0"
__all__ = [
    "TASKS",
    "WRAPPERS",
    "TaskSpec",
    "UnknownEnvError",
    "WrapperSpec",
    "__version__",
    "list_tasks",
    "list_wrappers",
    "make",
    "registered_ids",
]

register_all()


def list_tasks() -> list[TaskSpec]:
    """The eight SOLD tasks, in the paper's order."""
    return list(TASKS)


def list_wrappers() -> list[WrapperSpec]:
    """The dm_control and Meta-World pixel ids (extras ``sold-envs[dmc]`` / ``sold-envs[metaworld]``)."""
    return list(WRAPPERS)
