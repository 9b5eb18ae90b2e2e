"""The agent's only bridge to sold_envs: making envs and reading what the agent needs from them."""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

import sold_envs  # noqa: F401  (registers the SOLD/... ids)
from sold_envs.registration import check_id


def make_env(env_id: str, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make(env_id)``; an unknown id raises with the list of valid ones. The envs repeat actions
    and truncate themselves (E6, W2): the agent adds no wrappers."""
    check_id(env_id)
    return gymnasium.make(env_id, **kwargs)


def is_task(env_id: str) -> bool:
    """Whether ``env_id`` is one of the eight SOLD tasks (the ids whose envs take ``pixels=False``)."""
    from sold_envs.registration import EnvFactory
    from sold_envs.tasks.env import ManipulationEnv

    check_id(env_id)
    factory = gymnasium.spec(env_id).entry_point
    return isinstance(factory, EnvFactory) and issubclass(factory.env_class, ManipulationEnv)


def has_segmentation(env: gymnasium.Env) -> bool:
    """Whether the env renders ground-truth instance ids (the eight SOLD tasks do, the wrappers do not)."""
    return callable(getattr(env.unwrapped, "render_segmentation", None))


def segmentation(env: gymnasium.Env) -> np.ndarray:
    """(H, W) uint8 instance ids of the current state, at the observation size (ids: sold_envs.core.segmentation)."""
    return env.unwrapped.render_segmentation().astype(np.uint8)


def episode_steps(env: gymnasium.Env) -> int | None:
    """Agent steps per episode, where the env says (``max_episode_steps``)."""
    steps = getattr(env.unwrapped, "max_episode_steps", None)
    return None if steps is None else int(steps)


def background_ids() -> tuple[int, ...]:
    """Segment ids scored as background by FG-ARI: background, table and robot (sold_envs.core.segmentation)."""
    from sold_envs.core.segmentation import BACKGROUND, ROBOT, TABLE

    return (BACKGROUND, TABLE, ROBOT)


def entity_ids() -> tuple[int, int, int]:
    """(robot id, object 0's id, goal marker id) of the segmentation (sold_envs.core.segmentation); objects
    i = 0..4 are object 0's id + i."""
    from sold_envs.core.segmentation import FIRST_OBJECT, GOAL, ROBOT

    return ROBOT, FIRST_OBJECT, GOAL


def scene_ids() -> tuple[int, ...]:
    """Segment ids of the static scene only (background, table): FG-ARI with the robot counted as a segment."""
    from sold_envs.core.segmentation import BACKGROUND, TABLE

    return (BACKGROUND, TABLE)


def has_scene_state(env: gymnasium.Env) -> bool:
    """Whether the env is one of the eight SOLD tasks, whose info names every scene entity (state slots)."""
    from sold_envs.tasks.env import ManipulationEnv

    return isinstance(env.unwrapped, ManipulationEnv)


def scene_layout(env: gymnasium.Env) -> tuple[int, bool]:
    """(most objects an episode can hold, whether the task has a goal apart from its target): Push and Pick
    have one; Reach's goal is the target sphere itself."""
    from sold_envs.core.scene import MAX_OBJECTS
    from sold_envs.tasks.reach import ReachEnv

    if not has_scene_state(env):
        raise ValueError(
            f"{env.spec.id if env.spec else env}: state slots need one of the eight SOLD tasks "
            "(their info names every scene entity); dm_control and Meta-World ids have no such info"
        )
    return MAX_OBJECTS, not isinstance(env.unwrapped, ReachEnv)


def scene_entities(info: dict[str, Any]) -> dict[str, np.ndarray]:
    """The entities of a SOLD task's info (envs.md §6.2): gripper position and opening, the active objects'
    positions and colours (padding rows dropped), the goal."""
    n = int(info["num_objects"])
    return {
        "grip": np.asarray(info["grip_pos"], np.float64),
        "opening": float(np.sum(info["gripper_qpos"])),
        "objects": np.asarray(info["object_pos"][:n], np.float64),
        "rgb": np.asarray(info["object_rgb"][:n], np.float64),
        "goal": np.asarray(info["goal_pos"], np.float64),
    }


ENTITIES = 1 + 5  # grip site, then objects 0..4 (sold_envs.core.scene.MAX_OBJECTS; object 0 is the target)


def entity_positions(env: gymnasium.Env, info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Where the scene entities are in a SOLD task's current frame: the grip site, then objects 0..4.

    -> world positions (ENTITIES, 3) in metres and their pixels (ENTITIES, 2) (x = column, y = row, pixel
    [r, c] centred at (c + 0.5, r + 0.5)) in the observation camera at the observation size; rows of absent
    objects are NaN.
    """
    from sold_envs.core.scene import MAX_OBJECTS

    if not has_scene_state(env):
        raise ValueError(f"{env.spec.id if env.spec else env}: entity positions need one of the eight SOLD tasks")
    n = int(info["num_objects"])
    world = np.full((1 + MAX_OBJECTS, 3), np.nan)
    world[0] = info["grip_pos"]
    world[1 : 1 + n] = info["object_pos"][:n]
    pixels = np.full((1 + MAX_OBJECTS, 2), np.nan)
    pixels[: 1 + n] = env.unwrapped.project(world[: 1 + n])
    return world, pixels


def scripted_policy(env: gymnasium.Env) -> Any:
    """The env's scripted oracle (``sold_envs.policies``): ``reset()``, then ``policy(info) -> action``."""
    from sold_envs.policies import scripted_policy as oracle

    return oracle(env)


class DecoyOracle:
    """R20: the env's scripted oracle sent to a decoy, another object than the target.

    ``reset(info, rng)`` draws the decoy uniformly from the scene's other objects (one ``rng.integers``) and
    says whether there is one; the oracle then plays as if the decoy were the target: Reach goes to the decoy
    sphere, Push and Pick take the decoy block to the goal. The oracles read the target only through
    ``info['target_pos']``, so that is the entry replaced."""

    def __init__(self, env: gymnasium.Env) -> None:
        self.oracle = scripted_policy(env)
        self.index: int | None = None

    def reset(self, info: dict[str, Any], rng: np.random.Generator) -> bool:
        others = [i for i in range(int(info["num_objects"])) if i != int(info["target_index"])]
        self.oracle.reset()
        self.index = others[int(rng.integers(len(others)))] if others else None
        return self.index is not None

    def __call__(self, info: dict[str, Any]) -> np.ndarray:
        if self.index is None:
            raise RuntimeError("DecoyOracle: reset() found no decoy in this scene")
        shown = {**info, "target_pos": np.asarray(info["object_pos"])[self.index]}
        return np.asarray(self.oracle(shown), np.float32)
