"""Scripted oracle policies for Reach, Push and Pick.

Each policy maps the env's ``info`` (positions of the grip site, objects and goal; envs.md §6.2) to an
action in [-1, 1]^4 and keeps a small phase state, so it works through any wrapper that passes ``info``
on. They are the "oracle" rows of our results: an upper bound that uses state the agents never see.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np

MOVE_GAIN = 1.0 / 0.05  # a full command moves the mocap 5 cm per simulator step
SAFE_Z = 0.57  # grip height at which the closed fingers clear every resting block
BLOCK_HALF = 0.045


def _move(grip: np.ndarray, target: np.ndarray, gain: float = MOVE_GAIN) -> np.ndarray:
    return np.clip(gain * (np.asarray(target) - grip), -1.0, 1.0)


class ScriptedPolicy:
    """Base class: ``reset()`` at each episode start, then ``policy(info) -> action``."""

    def reset(self) -> None:
        pass

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        raise NotImplementedError


class ReachPolicy(ScriptedPolicy):
    """Move the grip site straight to the target sphere."""

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        action = np.zeros(4, dtype=np.float32)
        action[:3] = _move(info["grip_pos"], info["target_pos"])
        return action


class PushPolicy(ScriptedPolicy):
    """Go behind the target block at a safe height, lower, and push it along the line to the goal.

    When the block drifts off the pushing line the policy lifts and goes behind it again.
    """

    FINGERS_HALF = (0.02, 0.042)  # closed fingers' half extent in world x and y around the grip site
    CLEARANCE = 0.012  # gap between fingers and block face while lowering
    DONE = 0.015  # block-to-goal distance at which the policy stops pushing
    PUSH_GAIN = 8.0
    PUSH_SPEED = 0.6  # at most 3 cm per simulator step while pushing
    PUSH_Z_OFFSET = 0.005  # push slightly above the block centre

    def reset(self) -> None:
        self._phase = "align"

    def _contact(self, direction: np.ndarray) -> float:
        """Grip-to-block distance along ``direction`` at which the fingers touch the (unrotated) block.

        Fingers and block are axis-aligned rectangles in xy, so they touch on the boundary of the
        rectangle with half extents fingers + block.
        """
        reach = np.add(self.FINGERS_HALF, BLOCK_HALF)
        with np.errstate(divide="ignore"):
            return float(np.min(reach / np.abs(direction)))

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        grip, block, goal = (np.asarray(info[k], dtype=np.float64) for k in ("grip_pos", "target_pos", "goal_pos"))
        to_goal = goal[:2] - block[:2]
        dist = float(np.linalg.norm(to_goal))
        direction = to_goal / max(dist, 1e-6)
        contact = self._contact(direction)
        behind = block[:2] - direction * (contact + self.CLEARANCE)
        offset = grip[:2] - block[:2]
        lateral = abs(float(offset[0] * direction[1] - offset[1] * direction[0]))
        along = float(offset @ direction)
        push_z = block[2] + self.PUSH_Z_OFFSET
        action = np.zeros(4, dtype=np.float32)
        if dist < self.DONE:
            self._phase = "hold"  # close enough: keep still rather than nudge the block off again
        elif self._phase == "hold" and dist > 2 * self.DONE:
            self._phase = "retreat"
        if self._phase == "hold":
            return action
        if self._phase == "push" and (lateral > 0.025 or along > -0.5 * contact):
            self._phase = "retreat"  # the block slipped off the pushing line
        if self._phase == "push":
            # Aim the fingers at the spot from which the block sits on the goal, staying on the line.
            on_line = block[:2] + direction * along
            target = goal[:2] - direction * contact + (on_line - grip[:2])
            action[:2] = np.clip(self.PUSH_GAIN * (target - grip[:2]), -self.PUSH_SPEED, self.PUSH_SPEED)
            action[2] = _move(grip[2:], [push_z])[0]
        elif self._phase == "retreat":
            action[2] = 1.0
            if grip[2] > SAFE_Z - 0.02:
                self._phase = "align"
        elif self._phase == "align":
            action[:2] = _move(grip[:2], behind)
            action[2] = _move(grip[2:], [SAFE_Z])[0]
            if np.linalg.norm(grip[:2] - behind) < 0.01:
                self._phase = "lower"
        else:  # lower
            action[:2] = _move(grip[:2], behind)
            action[2] = _move(grip[2:], [push_z])[0]
            if abs(grip[2] - push_z) < 0.015:
                self._phase = "push"
        return action


class PickPolicy(ScriptedPolicy):
    """Open, go above the block, descend around it, close, and carry it to the goal."""

    OPEN = 0.05  # finger opening while descending: 5 mm clearance per side, small footprint
    GRASP_Z_OFFSET = 0.0

    def reset(self) -> None:
        self._phase = "approach"
        self._closing_steps = 0

    def _grip(self, qpos: np.ndarray, opening: float) -> float:
        return float(np.clip(opening - np.mean(qpos), -1.0, 1.0))  # ctrl = qpos + a: a servo to `opening`

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        grip, block, goal = (np.asarray(info[k], dtype=np.float64) for k in ("grip_pos", "target_pos", "goal_pos"))
        qpos = np.asarray(info["gripper_qpos"], dtype=np.float64)
        above = np.array([block[0], block[1], SAFE_Z])
        grasp = block + np.array([0.0, 0.0, self.GRASP_Z_OFFSET])
        action = np.zeros(4, dtype=np.float32)
        if self._phase in ("carry", "close") and np.linalg.norm(grip - block) > 0.04:
            self._phase = "approach"  # dropped it
        if self._phase == "approach":
            action[3] = self._grip(qpos, self.OPEN)
            if np.linalg.norm(grip[:2] - block[:2]) < 0.01:
                self._phase = "descend"
            else:
                target = above if grip[2] > SAFE_Z - 0.04 else np.array([grip[0], grip[1], SAFE_Z])
                action[:3] = _move(grip, target)
                return action
        if self._phase == "descend":
            action[3] = self._grip(qpos, self.OPEN)
            action[:3] = _move(grip, grasp)
            if np.linalg.norm(grip - grasp) < 0.008:
                self._phase, self._closing_steps = "close", 0
            elif np.linalg.norm(grip[:2] - block[:2]) > 0.02:
                self._phase = "approach"
            return action
        if self._phase == "close":
            action[:3] = _move(grip, grasp)
            action[3] = -1.0
            self._closing_steps += 1
            if self._closing_steps >= 2:
                self._phase = "carry"
            return action
        action[:3] = _move(grip, goal + (grip - block))  # carry: bring the block centre onto the goal
        action[3] = -1.0
        return action


class RandomPolicy:
    """Uniform random actions from the env's action space (seeded through ``seed``)."""

    def __init__(self, action_space: gymnasium.spaces.Box, seed: int | None = None) -> None:
        self.action_space = action_space
        self.action_space.seed(seed)

    def reset(self) -> None:
        pass

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        return self.action_space.sample()


class MetaWorldPolicy(ScriptedPolicy):
    """Meta-World's own scripted policy for the task, run on ``info['state']`` (its 39-dim state)."""

    def __init__(self, task: str) -> None:
        from metaworld.policies import ENV_POLICY_MAP

        if task not in ENV_POLICY_MAP:
            raise ValueError(f"Meta-World ships no scripted policy for {task!r}")
        self._policy = ENV_POLICY_MAP[task]()

    def __call__(self, info: Mapping[str, Any]) -> np.ndarray:
        action = self._policy.get_action(np.asarray(info["state"]))
        return np.clip(action, -1.0, 1.0).astype(np.float32)


_FAMILY_POLICIES = {"reach": ReachPolicy, "push": PushPolicy, "pick": PickPolicy}


def has_scripted_policy(env: gymnasium.Env) -> bool:
    """Whether ``scripted_policy(env)`` has one: the eight tasks and Meta-World do, dm_control does not."""
    inner = env.unwrapped
    return getattr(inner, "family", None) in _FAMILY_POLICIES or _metaworld_task(inner) is not None


def _metaworld_task(inner: gymnasium.Env) -> str | None:
    from sold_envs.suites.metaworld import MetaWorldEnv

    return inner.task if isinstance(inner, MetaWorldEnv) else None


def scripted_policy(env: gymnasium.Env) -> ScriptedPolicy:
    """The oracle policy for ``env``: its task family's (the eight tasks) or Meta-World's shipped one."""
    inner = env.unwrapped
    family = getattr(inner, "family", None)
    if family in _FAMILY_POLICIES:
        return _FAMILY_POLICIES[family]()
    task = _metaworld_task(inner)
    if task is not None:
        return MetaWorldPolicy(task)
    name = inner.spec.id if inner.spec is not None else type(inner).__name__
    raise ValueError(
        f"no scripted policy for {name}: the eight SOLD tasks and Meta-World have one, dm_control has none "
        "(use the random policy)"
    )
