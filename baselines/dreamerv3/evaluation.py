"""Deterministic evaluation of a SheepRL DreamerV3 checkpoint into ``evals.jsonl`` (baselines.md §2.3, §5).

SheepRL's own ``test()`` plays one episode and ignores ``info['success']``; here the checkpoint's player
plays the protocol's episodes (``n_episodes``, seeds ``eval_episode_seed``) with greedy actions, and the
result is one ``EvalRecord`` keyed by simulator steps. Evaluations are numbered with
``sold_envs.protocol.eval_index``, as in every method: SheepRL checkpoints every ``checkpoint.every``
policy steps and once more at the last one, so a 1,000,000-step budget evaluates at 999,000 (index 333)
and at 1,000,000 (index 334).
"""

from __future__ import annotations

import copy
import re
import time
from pathlib import Path
from typing import Any

import torch

CHECKPOINT_NAME = re.compile(r"ckpt_(\d+)_(\d+)\.ckpt$")


def checkpoint_policy_step(path: str | Path) -> int:
    """SheepRL names checkpoints ``ckpt_<policy step>_<rank>.ckpt``; policy steps = agent steps × num_envs."""
    match = CHECKPOINT_NAME.search(str(path))
    if match is None:
        raise ValueError(f"{path} is not a SheepRL checkpoint name (ckpt_<policy step>_<rank>.ckpt)")
    return int(match.group(1))


def planned_checkpoint_steps(
    total_steps: int, every: int, policy_steps_per_iter: int = 1, save_last: bool = True
) -> list[int]:
    """The policy steps at which SheepRL's ``dreamer_v3_5`` loop checkpoints (and our callback evaluates).

    SheepRL 0.8.4: iteration ``i`` (1 .. total_steps // per_iter) ends at policy step ``i x per_iter``; it
    checkpoints when ``checkpoint.every`` policy steps have passed since the last checkpoint, and at the
    last iteration when ``checkpoint.save_last``. ``policy_steps_per_iter`` is num_envs x world size.
    """
    if total_steps < 1 or policy_steps_per_iter < 1:
        raise ValueError(
            f"total_steps and policy_steps_per_iter must be >= 1, got {total_steps}, {policy_steps_per_iter}"
        )
    total_iters = total_steps // policy_steps_per_iter
    steps, last = [], 0
    for iteration in range(1, total_iters + 1):
        step = iteration * policy_steps_per_iter
        if (every > 0 and step - last >= every) or (iteration == total_iters and save_last):
            steps.append(step)
            last = step
    return steps


def checkpoint_eval_index(env_steps: int, checkpoint_every: int, repeat: int) -> int:
    """The evaluation index of a checkpoint at ``env_steps`` simulator steps (its episode seeds).

    ``eval_index`` over the run's evaluation interval, ``checkpoint.every`` policy steps x the env's repeat
    (3,000 simulator steps in the paper and small tiers): the same index as any method's evaluation at the
    same step, also for a final checkpoint off the interval's grid.
    """
    from sold_envs.protocol import eval_index

    return eval_index(env_steps, max(1, int(checkpoint_every)) * repeat)


def load_run_config(checkpoint: str | Path) -> Any:
    """The resolved ``config.yaml`` SheepRL saved next to the checkpoint folder, as a SheepRL dotdict."""
    from omegaconf import OmegaConf
    from sheeprl.utils import fs
    from sheeprl.utils.utils import dotdict

    path = Path(fs.run_config(str(checkpoint)))
    if not path.exists():
        raise FileNotFoundError(f"{checkpoint}: no {path} (is this a SheepRL run's checkpoint?)")
    return dotdict(OmegaConf.to_container(OmegaConf.load(path), resolve=True))


def _eval_env(cfg: Any):
    """The env as SheepRL's player sees it (dict obs, CHW uint8), without our episode recorder."""
    from sheeprl.utils.env import make_env as sheeprl_make_env

    cfg = copy.deepcopy(cfg)
    cfg.env.wrapper.run_dir = None  # evaluation episodes are not training episodes
    cfg.env.capture_video = False
    return sheeprl_make_env(cfg, cfg.seed, 0, None, "eval")()


def play_episodes(player: Any, fabric: Any, cfg: Any, env: Any, seeds: list[int]) -> dict[str, Any]:
    """Greedy episodes from ``env.reset(seed=s)`` for each seed -> returns, final and any-step successes."""
    from sheeprl.algos.dreamer_v3.utils import prepare_obs

    returns, finals, anys, has_success = [], [], [], True
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        player.num_envs = 1
        player.init_states()
        total, success_any, done = 0.0, False, False
        while not done:
            torch_obs = prepare_obs(fabric, obs, cnn_keys=cfg.algo.cnn_keys.encoder)
            actions = player.get_actions(torch_obs, greedy=True)
            action = torch.cat(actions, -1).cpu().numpy().reshape(env.action_space.shape)
            obs, reward, terminated, truncated, info = env.step(action)
            done = bool(terminated or truncated)
            total += float(reward)
            has_success &= "success" in info
            success_any |= bool(info.get("success", False))
        returns.append(total)
        finals.append(bool(info.get("success", False)))
        anys.append(success_any)
    return {
        "returns": returns,
        "successes_final": finals if has_success else None,
        "successes_any": anys if has_success else None,
    }


def evaluate_state(
    fabric: Any, cfg: Any, state: dict[str, Any], policy_step: int, n_episodes: int, checkpoint: str | None
):
    """Build a player from a checkpoint's weights and evaluate it -> an ``EvalRecord``.

    ``env_steps`` = policy steps × the env's own action repeat (SheepRL's ``env.action_repeat`` is 1,
    baselines.md B1). The evaluation index is ``checkpoint_eval_index``, so the seeds match SOLD's
    evaluation at the same point of training. Torch's RNG is forked: evaluating inside a training run
    leaves the training's random stream as it was.
    """
    import gymnasium
    from sheeprl.algos.dreamer_v3_5.agent import build_agent

    from sold_envs.protocol import EvalRecord, action_repeat_of, eval_episode_seed

    env = _eval_env(cfg)
    try:
        if not isinstance(env.action_space, gymnasium.spaces.Box):
            raise TypeError(f"expected continuous actions, got {env.action_space}")
        if int(cfg.env.action_repeat) != 1:
            raise ValueError(
                f"env.action_repeat must be 1 inside SheepRL (our envs repeat), got {cfg.env.action_repeat}"
            )
        repeat = action_repeat_of(env)
        env_steps = policy_step * repeat
        index = checkpoint_eval_index(env_steps, cfg.checkpoint.every, repeat)
        seeds = [eval_episode_seed(index, i) for i in range(n_episodes)]
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seeds[0])
            *_, player = build_agent(
                fabric, tuple(env.action_space.shape), True, cfg, env.observation_space, state["world_model"],
                state["actor"],
            )  # fmt: skip
            with torch.no_grad():
                result = play_episodes(player, fabric, cfg, env, seeds)
    finally:
        env.close()
    return EvalRecord.from_episodes(
        env_steps,
        result["returns"],
        result["successes_final"],
        result["successes_any"],
        wall_time=time.time(),
        checkpoint=checkpoint,
    )
