"""EpisodeRecorder: a Gymnasium wrapper that logs training episodes in the results schema."""

from __future__ import annotations

import time
from typing import Any

import gymnasium

from sold_envs.protocol.schema import EpisodeRecord
from sold_envs.protocol.writer import RunWriter


def action_repeat_of(env: gymnasium.Env) -> int:
    """Simulator steps per agent step: the env's ``action_repeat`` (1 for envs that have none)."""
    return int(getattr(env.unwrapped, "action_repeat", 1))


def _elapsed_sim_steps(env: gymnasium.Env) -> int | None:
    """The simulator steps of the current episode, where the env counts them (every SOLD env does)."""
    value = getattr(env.unwrapped, "elapsed_sim_steps", None)
    return None if value is None else int(value)


class EpisodeRecorder(gymnasium.Wrapper):
    """Counts simulator steps and writes one ``EpisodeRecord`` per finished episode.

    Each step counts the simulator steps it actually took: the change of the env's ``elapsed_sim_steps``
    (every SOLD env has it), so an episode that ends inside an action repeat (a dm_control termination)
    counts only the steps simulated; envs without the counter count ``action_repeat`` per step.
    ``env_steps`` is this env's own simulator steps x ``num_envs``: with ``num_envs`` copies stepping in
    lockstep (a vector env), that is the run's total. ``success_final`` is ``info['success']`` at the last
    agent step, ``success_any`` at any agent step; both are ``None`` for envs without a success signal.
    ``start_env_steps`` continues the count of a resumed run.
    """

    def __init__(
        self,
        env: gymnasium.Env,
        writer: RunWriter | None,
        worker: int = 0,
        num_envs: int = 1,
        start_env_steps: int = 0,
        start_episode: int = 0,
    ) -> None:
        super().__init__(env)
        if num_envs < 1 or worker < 0:
            raise ValueError("num_envs must be >= 1 and worker >= 0")
        self.writer = writer
        self.worker, self.num_envs = worker, num_envs
        self.action_repeat = action_repeat_of(env)
        self._own_steps = start_env_steps // num_envs
        self.episodes = start_episode
        self.last_record: EpisodeRecord | None = None
        self._in_episode = False

    @property
    def env_steps(self) -> int:
        return self._own_steps * self.num_envs

    def reset(self, **kwargs: Any):
        self._return, self._length, self._success_any = 0.0, 0, None
        self._success_final = None
        self._in_episode = True
        return self.env.reset(**kwargs)

    def step(self, action):
        before = _elapsed_sim_steps(self.env)
        obs, reward, terminated, truncated, info = self.env.step(action)
        after = _elapsed_sim_steps(self.env)
        taken = after - before if before is not None and after is not None and after >= before else None
        taken = self.action_repeat if taken is None else taken
        self._own_steps += taken
        self._length += taken
        self._return += float(reward)
        if "success" in info:
            self._success_final = bool(info["success"])
            self._success_any = bool(self._success_any) or self._success_final
        if (terminated or truncated) and self._in_episode:
            self._in_episode = False
            self.last_record = EpisodeRecord(
                env_steps=self.env_steps,
                episode=self.episodes,
                return_=self._return,
                length=self._length,
                success_final=self._success_final,
                success_any=self._success_any,
                wall_time=time.time(),
                worker=self.worker,
            )
            self.episodes += 1
            if self.writer is not None:
                self.writer.episode(self.last_record)
        return obs, reward, terminated, truncated, info
