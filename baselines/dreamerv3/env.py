"""The env factory SheepRL instantiates (``env.wrapper._target_``, baselines.md §2.2).

``make_env`` returns one of our registered envs, checked against the contract of baselines.md §1 and,
for training envs, wrapped in the protocol's ``EpisodeRecorder`` so simulator steps and success are
counted by ``sold_envs.protocol`` (B4), not by SheepRL (whose ``policy_step`` counts agent steps).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium
import numpy as np


class ContractCheck(gymnasium.Wrapper):
    """Asserts the uint8 HWC image contract on every observation and clips actions into the Box."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        space = env.observation_space
        if not (isinstance(space, gymnasium.spaces.Box) and space.dtype == np.uint8 and len(space.shape) == 3):
            raise TypeError(f"expected a uint8 HWC image observation space, got {space}")
        action = env.action_space
        if not (isinstance(action, gymnasium.spaces.Box) and np.all(action.low == -1) and np.all(action.high == 1)):
            raise TypeError(f"expected actions in Box(-1, 1), got {action}")

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return self._check(obs), info

    def step(self, action):
        action = np.clip(np.asarray(action, np.float32), -1.0, 1.0)  # a cheap guard (baselines.md §8.6)
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._check(obs), reward, terminated, truncated, info

    def _check(self, obs: np.ndarray) -> np.ndarray:
        if obs.dtype != np.uint8 or obs.shape != self.observation_space.shape:
            raise TypeError(
                f"observation {obs.dtype} {obs.shape} breaks the uint8 {self.observation_space.shape} contract"
            )
        return obs


def make_env(
    env_id: str,
    seed: int | None = None,
    rank: int = 0,
    run_dir: str | None = None,
    num_envs: int = 1,
    env_kwargs: dict[str, Any] | None = None,
) -> gymnasium.Env:
    """``gymnasium.make(env_id)`` for SheepRL; with ``run_dir`` its training episodes go to ``episodes.jsonl``.

    ``rank`` is SheepRL's process rank + vector-env index: the recorder's ``worker``. ``num_envs`` lockstep
    copies make each copy's ``env_steps`` its own simulator steps × ``num_envs`` (baselines.md §5). SheepRL
    passes ``seed`` but seeds the vector env itself on reset; it is accepted and unused here.
    """
    import sold_envs  # noqa: F401  (registers the ids)
    from sold_envs.protocol import EpisodeRecorder, RunWriter

    del seed
    env = ContractCheck(gymnasium.make(env_id, **(env_kwargs or {})))
    if run_dir is not None:
        env = EpisodeRecorder(env, RunWriter(Path(run_dir)), worker=rank, num_envs=num_envs)
    return env
