"""TD-MPC2's environment protocol around a sold-envs Gymnasium env (baselines.md §1, §3.1, §3.3).

Upstream's trainer wants an old-gym-style env: ``reset()`` without arguments returning the observation
only, ``step(action)`` returning ``(obs, reward, done, info)`` with ``info['success']`` and
``info['terminated']``, a ``max_episode_steps`` attribute and, for ``obs=rgb``, 3 stacked CHW uint8
frames. ``TdMpc2Env`` provides exactly that; the protocol's ``EpisodeRecorder`` sits inside it, around
the raw env, so training episodes are counted in simulator steps by ``sold_envs.protocol`` (B4).

Upstream evaluates on its training env. Here, inside ``TdMpc2Env.evaluating(index)``, the same calls go to
a second instance of the env, reset with the protocol's evaluation seeds (``eval_episode_seed(index, i)``,
the same episodes for every method): evaluation episodes are neither written nor counted as training
episodes, and they leave the training env's state and random stream alone.
"""

from __future__ import annotations

import contextlib
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import gymnasium
import numpy as np

import sold_envs  # noqa: F401  (registers the SOLD ids)
from sold_envs.protocol import EpisodeRecorder, RunWriter, eval_episode_seed

TASK_PREFIX = "ours-"  # cfg.task = "ours-<gymnasium id>" selects this adapter (§3.3)
NUM_FRAMES = 3  # upstream's pixel wrapper stacks 3 frames, newest last (§3.1)
ADAPTER_ACTION_REPEAT = 1  # our envs repeat actions themselves (E6, W2); the adapter must not (B2)


class TaskConfigError(RuntimeError):
    """An ``ours-*`` task asked for something the adapter cannot give.

    Deliberately not a ``ValueError``: upstream's factory chain swallows those as "not my task".
    """


@dataclass(frozen=True)
class EvalEpisode:
    """One evaluation episode as the adapter saw it (returns summed over agent steps)."""

    return_: float
    length: int  # agent steps
    success_final: bool | None  # None for envs without a success signal (DMC)
    success_any: bool | None


def cfg_field(cfg: Any, name: str, default: Any = None) -> Any:
    """``cfg.<name>`` for upstream's config dataclass, an OmegaConf config, a dict or a namespace."""
    if isinstance(cfg, dict):
        return cfg.get(name, default)
    return getattr(cfg, name, default)


def parse_task(task: str) -> str | None:
    """The Gymnasium id behind an ``ours-*`` task, or ``None`` for any other task.

    Hydra takes a ``/`` in an unquoted override value, so ``task=ours-SOLD/ReachSpecific-v0`` is the
    documented form. The path-safe spelling ``ours-SOLD-ReachSpecific-v0`` (the first ``-`` standing for
    the namespace ``/``) is mapped back when only the slashed id is registered.
    """
    if not task.startswith(TASK_PREFIX):
        return None
    env_id = task[len(TASK_PREFIX) :]
    if env_id in gymnasium.registry or "/" in env_id:
        return env_id
    namespace, dash, rest = env_id.partition("-")
    slashed = f"{namespace}/{rest}"
    if dash and slashed in gymnasium.registry:
        return slashed
    return env_id  # unknown: gymnasium.make names the problem


class TdMpc2Env(gymnasium.Wrapper):
    """An env in TD-MPC2's protocol: ``reset() -> obs``, ``step(a) -> (obs, reward, done, info)``.

    Observations are ``(3 * C, H, W)`` uint8, the last ``NUM_FRAMES`` frames in CHW order with the newest
    last; ``reset`` repeats the first frame. The env is seeded with ``seed`` on the first training reset
    only; later resets continue its ``np_random``. ``writer`` (or ``None``) receives the training
    episodes. ``make_eval_env`` builds the evaluation env (once, on the first ``evaluating()``).
    """

    def __init__(
        self,
        env: gymnasium.Env,
        seed: int,
        writer: RunWriter | None = None,
        make_eval_env: Callable[[], gymnasium.Env] | None = None,
    ) -> None:
        space = env.observation_space
        if not (isinstance(space, gymnasium.spaces.Box) and space.dtype == np.uint8 and len(space.shape) == 3):
            raise TaskConfigError(f"TD-MPC2's pixel encoder needs uint8 HWC images, the env gives {space}")
        if not isinstance(env.action_space, gymnasium.spaces.Box) or len(env.action_space.shape) != 1:
            raise TaskConfigError(f"TD-MPC2 needs a 1-d Box action space, the env gives {env.action_space}")
        self.recorder = EpisodeRecorder(env, writer)
        super().__init__(self.recorder)
        height, width, channels = space.shape
        self.observation_space = gymnasium.spaces.Box(0, 255, (NUM_FRAMES * channels, height, width), np.uint8)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, env.action_space.shape, np.float32)  # §1: [-1, 1]
        self.action_space.seed(seed)  # upstream's seed-phase actions come from action_space.sample()
        self._max_episode_steps = self._horizon(env)
        self._seed: int | None = int(seed)
        self._frames: deque[np.ndarray] = deque(maxlen=NUM_FRAMES)
        self._training_episode_open = False
        self._make_eval_env = make_eval_env
        self._eval_env: gymnasium.Env | None = None
        self._eval: list[EvalEpisode] | None = None  # the open evaluation's episodes, None while training
        self._eval_index = 0  # the open evaluation's index (its episode seeds)

    @staticmethod
    def _horizon(env: gymnasium.Env) -> int:
        steps = getattr(env.unwrapped, "max_episode_steps", None)  # our envs: agent steps (E6, W2)
        if steps is None and env.spec is not None:
            steps = env.spec.max_episode_steps
        if not steps:
            raise TaskConfigError("TD-MPC2 needs a fixed episode length; the env declares none")
        return int(steps)

    @property
    def max_episode_steps(self) -> int:
        """Episode length in agent steps (upstream sets ``cfg.episode_length`` from it)."""
        return self._max_episode_steps

    @property
    def env_action_repeat(self) -> int:
        """Simulator steps per agent step, inside the env (the adapter adds none)."""
        return self.recorder.action_repeat

    @property
    def train_env_steps(self) -> int:
        """Simulator steps of training so far (evaluation episodes excluded), the results' step key."""
        return self.recorder.env_steps

    @contextlib.contextmanager
    def evaluating(self, index: int, *, final: bool = False) -> Iterator[list[EvalEpisode]]:
        """Within this block ``reset``/``step`` play evaluation episodes; the yielded list collects them.

        Episode ``i`` is reset with ``eval_episode_seed(index, i)``. The caller numbers the evaluation
        (``sold_envs.protocol.eval_index`` of the steps it belongs to), so the same index means the same
        episodes in every method. Evaluations happen between training episodes; ``final`` (training is
        over) allows one after the last, unfinished training episode, which is then abandoned.
        """
        if self._eval is not None:
            raise RuntimeError("already evaluating")
        if self._training_episode_open and not final:
            raise RuntimeError("evaluation would cut a training episode short; upstream evaluates between episodes")
        if index < 0:
            raise ValueError(f"the evaluation index must be >= 0, got {index}")
        if self._eval_env is None:
            if self._make_eval_env is None:
                raise RuntimeError("this TdMpc2Env has no evaluation env (pass make_eval_env)")
            self._eval_env = self._make_eval_env()
            if self._eval_env.observation_space != self.recorder.observation_space:
                raise TaskConfigError("the evaluation env's observations differ from the training env's")
        self._training_episode_open = False  # with ``final``: training is over, its last episode stays unfinished
        episodes: list[EvalEpisode] = []
        self._eval, self._eval_index = episodes, int(index)
        try:
            yield episodes
        finally:
            self._eval = None

    def reset(self) -> np.ndarray:  # type: ignore[override]  # upstream's protocol: no arguments, obs only
        if self._eval is None:
            seed, self._seed = self._seed, None  # seed once, then continue the env's np_random
            obs, _ = self.recorder.reset(seed=seed)
            self._training_episode_open = True
        else:
            assert self._eval_env is not None
            obs, _ = self._eval_env.reset(seed=eval_episode_seed(self._eval_index, len(self._eval)))
        self._return, self._length, self._success_any, self._has_success = 0.0, 0, False, False
        frame = self._frame(obs)
        for _ in range(NUM_FRAMES):
            self._frames.append(frame)
        return self._stack()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, dict[str, Any]]:  # type: ignore[override]
        action = np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)  # a cheap guard (§1)
        obs, reward, terminated, truncated, info = self._active().step(action)
        done = bool(terminated or truncated)
        success = bool(info.get("success", False))
        self._has_success |= "success" in info
        self._success_any |= success
        self._return += float(reward)
        self._length += 1
        self._frames.append(self._frame(obs))
        if done:
            self._end_episode(success)
        # Our envs never terminate (E6, W2): 'terminated' stays False, so upstream's check never fires.
        info = {**info, "success": float(success), "terminated": bool(terminated)}
        return self._stack(), float(reward), done, info

    def render(self) -> Any:
        return self._active().render()

    def close(self) -> None:
        if self._eval_env is not None:
            self._eval_env.close()
        super().close()

    def _active(self) -> gymnasium.Env:
        return self.recorder if self._eval is None else self._eval_env  # type: ignore[return-value]

    def _end_episode(self, success_final: bool) -> None:
        if self._eval is None:
            self._training_episode_open = False
            return
        has = self._has_success
        self._eval.append(
            EvalEpisode(
                return_=self._return,
                length=self._length,
                success_final=success_final if has else None,
                success_any=self._success_any if has else None,
            )
        )

    @staticmethod
    def _frame(obs: Any) -> np.ndarray:
        if not isinstance(obs, np.ndarray) or obs.dtype != np.uint8:  # §8 item 1: uint8 only, never rescaled
            raise TypeError(f"expected a uint8 image, got {type(obs).__name__} {getattr(obs, 'dtype', '')}")
        if obs.ndim != 3:
            raise TypeError(f"expected an HWC image, got shape {obs.shape}")
        return np.ascontiguousarray(obs.transpose(2, 0, 1))  # HWC -> CHW (§8 item 2)

    def _stack(self) -> np.ndarray:
        return np.concatenate(self._frames, axis=0)


def make_env(cfg: Any, writer: RunWriter | None = None, **env_kwargs: Any) -> TdMpc2Env:
    """Upstream-style factory: a ``TdMpc2Env`` for ``cfg.task = 'ours-<id>'``, ``ValueError`` otherwise.

    Like upstream's domain factories it returns the env before ``TensorWrapper``; ``env_kwargs`` go to
    ``gymnasium.make`` (e.g. ``fast_render=True``).
    """
    task = str(cfg_field(cfg, "task", ""))
    env_id = parse_task(task)
    if env_id is None:
        raise ValueError(f"Unknown task: {task!r} is not an {TASK_PREFIX}<gymnasium id> task")
    obs = cfg_field(cfg, "obs", "state")
    if obs != "rgb":
        raise TaskConfigError(f"{task}: our envs give pixels only; pass obs=rgb (got obs={obs})")
    return TdMpc2Env(
        gymnasium.make(env_id, **env_kwargs),
        seed=int(cfg_field(cfg, "seed", 0)),
        writer=writer,
        make_eval_env=lambda: gymnasium.make(env_id, **env_kwargs),
    )
