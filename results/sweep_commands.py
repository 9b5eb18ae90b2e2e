"""What the sweep runs: its methods, their presets and the command that trains (or measures) one run of each."""

from __future__ import annotations

import inspect
import sys
from dataclasses import dataclass
from pathlib import Path

import gymnasium
from gymnasium.envs.registration import load_env_creator

from sold_envs.protocol import EVAL_EPISODES, EVAL_EVERY_ENV_STEPS, action_repeat_of, run_dir_for

METHODS = ("sold", "sold-wo-oce", "dreamerv3-sheeprl", "tdmpc2", "random", "scripted-oracle")
BOUNDS = {"random": "random", "scripted-oracle": "scripted"}  # method -> results.bounds --policy
TRAINED = tuple(method for method in METHODS if method not in BOUNDS)
SOLD_METHODS = ("sold", "sold-wo-oce")  # sold_agent train; resumable from checkpoints/latest.pt
SOLD_PRESETS = ("paper", "small", "debug")
DREAMER_PRESETS = ("12m", "smoke")


@dataclass(frozen=True)
class SweepOptions:
    """The per-method settings that shape the commands."""

    env_steps: int | None = None  # simulator steps (agent steps × action repeat)
    preset: str = "paper"  # sold and sold-wo-oce
    dreamer_preset: str = "12m"
    episodes: int = 100  # random and scripted-oracle
    tdmpc2_dir: Path | None = None
    extra: tuple[str, ...] = ()  # appended to every command

    def preset_for(self, method: str) -> str | None:
        """The preset a run of ``method`` is trained with, or None for methods without presets."""
        if method in SOLD_METHODS:
            return self.preset
        return self.dreamer_preset if method == "dreamerv3-sheeprl" else None


def tdmpc2_task(env_id: str) -> str:
    """The ``task=`` value of our TD-MPC2 adapter for a Gymnasium id (the one place that spells it)."""
    return f"ours-{env_id}"


def action_repeat_for(env_id: str) -> int:
    """Simulator steps per agent step of a registered id, read without building (or rendering) the env."""
    spec = gymnasium.spec(env_id)
    if "action_repeat" in spec.kwargs:
        return int(spec.kwargs["action_repeat"])
    creator = load_env_creator(spec.entry_point) if isinstance(spec.entry_point, str) else spec.entry_point
    try:
        parameter = inspect.signature(creator).parameters.get("action_repeat")
    except (TypeError, ValueError):
        parameter = None
    if parameter is not None and isinstance(parameter.default, int):
        return parameter.default
    env = gymnasium.make(env_id)
    try:
        return action_repeat_of(env)
    finally:
        env.close()


def agent_steps(env_id: str, env_steps: int) -> int:
    """``env_steps`` in agent steps; refuses budgets that are not a whole number of agent steps."""
    repeat = action_repeat_for(env_id)
    if env_steps % repeat:
        raise ValueError(f"--env-steps {env_steps} is not a multiple of {env_id}'s action repeat {repeat}")
    return env_steps // repeat


def method_command(
    method: str, env_id: str, seed: int, root: Path, opts: SweepOptions, resume: bool = False
) -> list[str]:
    """The command that trains (or measures) one run into ``run_dir_for(root, method, env_id, seed)``."""
    run_dir = str(run_dir_for(root, method, env_id, seed))
    if method in BOUNDS:
        module = "results.bounds"
        args = ["--policy", BOUNDS[method], "--env", env_id, "--episodes", str(opts.episodes), "--seed", str(seed),
                "--out", str(root), "--no-progress"]  # fmt: skip
    elif opts.env_steps is None:
        raise ValueError(f"{method} needs --env-steps")
    elif method in SOLD_METHODS:
        module = "sold_agent"
        args = ["train", "--env", env_id, "--preset", opts.preset, "--steps", str(agent_steps(env_id, opts.env_steps)),
                "--seed", str(seed), "--out", run_dir]  # fmt: skip
        if method == "sold-wo-oce":
            args += ["--autoencoder", "cnn"]
        if resume:
            args.append("--resume")
    elif method == "dreamerv3-sheeprl":
        module = "baselines.dreamerv3.train"
        args = ["--out", run_dir, "--env", env_id, "--seed", str(seed), "--env-steps", str(opts.env_steps),
                "--preset", opts.dreamer_preset]  # fmt: skip
    elif method == "tdmpc2":
        if opts.tdmpc2_dir is None:
            raise ValueError("tdmpc2 needs --tdmpc2-dir (a clone of the official repository)")
        module = "baselines.tdmpc2.launch"
        # Upstream counts steps and eval_freq in agent steps and evaluates every 50,000 of them, 10 episodes each;
        # the protocol evaluates every EVAL_EVERY_ENV_STEPS simulator steps, EVAL_EPISODES episodes each.
        args = ["--tdmpc2-dir", str(opts.tdmpc2_dir), "--out", run_dir, f"task={tdmpc2_task(env_id)}", "obs=rgb",
                "model_size=5", f"seed={seed}", f"steps={agent_steps(env_id, opts.env_steps)}",
                f"eval_freq={EVAL_EVERY_ENV_STEPS // action_repeat_for(env_id)}", f"eval_episodes={EVAL_EPISODES}",
                "enable_wandb=false"]  # fmt: skip
    else:
        raise ValueError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    return [sys.executable, "-m", module, *args, *opts.extra]
