"""What the sweep runs: its methods, their tiers, devices and budgets, and the command of one run of each.

Budgets are simulator steps everywhere (``--env-steps``, B4); each method gets them in its own unit: SOLD's
``--steps`` and TD-MPC2's ``steps=`` count agent steps (simulator steps / action repeat), DreamerV3's
``--env-steps`` simulator steps. A budget that is not a whole number of agent steps is refused at plan time.
The device follows the job's GPU: ``--device cuda|cpu`` (sold, sold-wo-oce), ``fabric.accelerator=cuda|cpu``
(dreamerv3-sheeprl); TD-MPC2 needs CUDA and is refused without a GPU.
One scale tier (``--tier paper|small|smoke``) for every trained method, each getting its own configuration of it
from ``TIER_ARGS``; the bounds are untrained and have none.
"""

from __future__ import annotations

import difflib
import inspect
import shlex
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium
from gymnasium.envs.registration import load_env_creator

from results.collect import TIER_OF_PRESET
from sold_envs.protocol import EVAL_EPISODES, EVAL_EVERY_ENV_STEPS, action_repeat_of, eval_index, run_dir_for

METHODS = ("sold", "sold-wo-oce", "dreamerv3-sheeprl", "tdmpc2", "random", "scripted-oracle")
BOUNDS = {"random": "random", "scripted-oracle": "scripted"}  # method -> results.bounds --policy
TRAINED = tuple(method for method in METHODS if method not in BOUNDS)
SOLD_METHODS = ("sold", "sold-wo-oce")  # sold_agent train
RESUMABLE = SOLD_METHODS  # continue an unfinished run from checkpoints/latest.pt (--resume)
EXTENDABLE = SOLD_METHODS  # a resume may raise the budget (a larger --steps; sold-agent updates run.json)
NEEDS_GPU = ("tdmpc2",)  # upstream TD-MPC2 asserts CUDA
TIERS = ("paper", "small", "smoke")  # one scale tier across methods; smoke: CI only, never a result

# The tier -> each trained method's own arguments for it; the method-specific size stays in the method's config.
# paper is each method's paper configuration: SOLD's and w/o OCE's paper preset, DreamerV3's 12M model
# (baselines/dreamerv3/train.py), TD-MPC2's 5M model (baselines/tdmpc2/launch.py refuses --preset paper with
# another size). sold-agent calls its smallest preset debug (run.json records "debug", read as tier smoke through
# TIER_OF_PRESET). TD-MPC2's 1M model needs num_channels=8 with pixels: upstream's conv encoder gives
# num_channels x 4 x 4 features for a 64x64 image, which must equal latent_dim (512 at model_size=5, 128 at 1).
_SOLD_TIERS = {"paper": ("--preset", "paper"), "small": ("--preset", "small"), "smoke": ("--preset", "debug")}
TIER_ARGS: dict[str, dict[str, tuple[str, ...]]] = {
    "sold": _SOLD_TIERS,
    "sold-wo-oce": _SOLD_TIERS,
    "dreamerv3-sheeprl": {
        "paper": ("--preset", "paper"),
        "small": ("--preset", "small"),
        "smoke": ("--preset", "smoke"),
    },
    "tdmpc2": {
        "paper": ("--preset", "paper", "model_size=5"),
        "small": ("--preset", "small", "model_size=1", "num_channels=8"),
        "smoke": ("--preset", "smoke", "model_size=1", "num_channels=8"),
    },
}

# What the sweep itself sets in each method's command (run directory, env, seed, budget, tier, device,
# evaluation protocol): --extra may not set these, so run.json always says what the sweep planned.
_SOLD = ("--env", "--preset", "--steps", "--seed", "--out", "--device", "--resume", "--autoencoder")
_DREAMER = ("--out", "--env", "--seed", "--env-steps", "--preset")
_DREAMER_KEYS = ("exp", "env.id", "seed", "algo.total_steps", "checkpoint.every", "fabric.accelerator")
_TDMPC2 = ("--tdmpc2-dir", "--out", "--preset", "task", "obs", "model_size", "num_channels", "seed", "steps",
           "eval_freq", "eval_episodes")  # fmt: skip
_BOUNDS = ("--policy", "--env", "--episodes", "--seed", "--out")
OWNED: dict[str, tuple[str, ...]] = {
    "sold": _SOLD,
    "sold-wo-oce": _SOLD,
    "dreamerv3-sheeprl": _DREAMER + _DREAMER_KEYS,
    "tdmpc2": _TDMPC2,
    "random": _BOUNDS,
    "scripted-oracle": _BOUNDS,
}


@dataclass(frozen=True)
class SweepOptions:
    """The per-method settings that shape the commands."""

    env_steps: int | None = None  # simulator steps (agent steps × action repeat)
    tier: str = "paper"  # TIERS: the scale tier of every trained method (TIER_ARGS)
    episodes: int = 100  # random and scripted-oracle
    tdmpc2_dir: Path | None = None
    gpu: bool = False  # whether every job has a GPU: picks each method's device
    extra: Mapping[str, tuple[str, ...]] = field(default_factory=dict)  # method -> arguments appended to its command

    def tier_for(self, method: str) -> str | None:
        """The scale tier a run of ``method`` is trained at, or None for the untrained bounds."""
        return self.tier if method in TIER_ARGS else None


def tier_args(method: str, tier: str) -> tuple[str, ...]:
    """The arguments that give ``method`` its configuration of ``tier`` (``TIER_ARGS``)."""
    if tier not in TIERS:
        raise ValueError(f"unknown tier {tier!r}; known: {', '.join(TIERS)}")
    return TIER_ARGS[method][tier]


def tier_of_preset(preset: str) -> str:
    """The scale tier a recorded ``run.json`` preset stands for (sold-agent's "debug" is smoke; legacy sizes)."""
    return TIER_OF_PRESET.get(preset, preset)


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
        raise ValueError(
            f"--env-steps {env_steps} is not a multiple of {env_id}'s action repeat {repeat}: budgets are simulator "
            f"steps, and SOLD's --steps and TD-MPC2's steps= count agent steps (simulator steps / {repeat}); "
            f"pick a multiple of {repeat}, e.g. {env_steps - env_steps % repeat}"
        )
    return env_steps // repeat


def device_for(method: str, gpu: bool) -> str:
    """The device a job of ``method`` trains on: 'cuda', 'cpu', or '-' for the bounds (no model)."""
    if method in BOUNDS:
        return "-"
    if method in NEEDS_GPU and not gpu:
        raise ValueError(
            f"{method} needs a GPU (upstream TD-MPC2 asserts CUDA) but the sweep's jobs have none: pass "
            "--gpus-per-job 1 (on slurm, or locally on a machine with a GPU), or leave tdmpc2 out of --methods"
        )
    return "cuda" if gpu else "cpu"


def device_args(method: str, gpu: bool) -> list[str]:
    """The arguments that put a job of ``method`` on its device (``device_for``)."""
    device = device_for(method, gpu)
    if method in SOLD_METHODS:
        return ["--device", device]
    if method == "dreamerv3-sheeprl":
        return [f"fabric.accelerator={device}"]  # SheepRL's default is cpu
    return []  # tdmpc2 runs on CUDA (checked above); the bounds need no device


def check_plan(methods: Sequence[str], env_ids: Sequence[str], opts: SweepOptions) -> None:
    """Refuse, before any job is planned, a method without the GPU it needs or a budget that is not whole agent
    steps of every env (``ValueError`` with what to change)."""
    for method in methods:
        device_for(method, opts.gpu)
    if opts.env_steps is None or not any(method in TRAINED for method in methods):
        return
    for env_id in env_ids:
        agent_steps(env_id, opts.env_steps)
        repeat = action_repeat_for(env_id)
        if "tdmpc2" in methods and EVAL_EVERY_ENV_STEPS % repeat:
            raise ValueError(
                f"{env_id}'s action repeat {repeat} does not divide the protocol's evaluation interval "
                f"{EVAL_EVERY_ENV_STEPS} simulator steps: TD-MPC2's eval_freq (agent steps) cannot match it"
            )


def final_eval_note(env_steps: int) -> str:
    """The evaluation grid every method follows at a budget of ``env_steps`` simulator steps."""
    index = eval_index(env_steps)
    grid = "on" if env_steps % EVAL_EVERY_ENV_STEPS == 0 else "off"
    return (
        f"budget {env_steps} simulator steps ({grid} the {EVAL_EVERY_ENV_STEPS}-step evaluation grid): "
        f"final evaluation index {index} in every method (sold_envs.protocol.eval_index)"
    )


def _owned(method: str, token: str) -> str | None:
    """The sweep-owned option or key that ``token`` sets for ``method``, or None."""
    if token.startswith("--"):
        name = token.split("=", 1)[0].replace("_", "-")
    elif "=" in token:
        name = token.split("=", 1)[0].lstrip("+~")
    else:
        return None
    return name if name in OWNED[method] else None


def parse_extra(items: Sequence[str], methods: Sequence[str]) -> dict[str, tuple[str, ...]]:
    """``--extra METHOD=ARGS`` options (repeatable) -> {method: arguments}; ARGS is split as a shell would.

    Refuses unknown methods, methods the sweep does not run, and arguments the sweep sets itself.
    """
    extra: dict[str, list[str]] = {}
    for item in items:
        method, sep, text = item.partition("=")
        method = method.strip()
        if not sep or not method:
            raise ValueError(f"--extra expects METHOD=ARGS, got {item!r}")
        if method not in METHODS:
            close = difflib.get_close_matches(method, METHODS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ValueError(f"--extra names an unknown method {method!r}{hint} (known: {', '.join(METHODS)})")
        if method not in methods:
            raise ValueError(f"--extra names {method}, which is not in --methods ({', '.join(methods)})")
        tokens = shlex.split(text)
        if not tokens:
            raise ValueError(f"--extra {method}= gives no arguments")
        owned = [name for name in (_owned(method, token) for token in tokens) if name]
        if owned:
            raise ValueError(
                f"--extra {method}: the sweep sets {', '.join(owned)} itself (run directory, env, seed, budget, "
                "tier, device, evaluation); use the sweep's own options (--tier for the tier)"
            )
        extra.setdefault(method, []).extend(tokens)
    return {method: tuple(tokens) for method, tokens in extra.items()}


def method_command(
    method: str, env_id: str, seed: int, root: Path, opts: SweepOptions, resume: bool = False
) -> list[str]:
    """The command that trains (or measures) one run into ``run_dir_for(root, method, env_id, seed)``."""
    run_dir = str(run_dir_for(root, method, env_id, seed))
    if method in BOUNDS:
        module = "results.bounds"
        args = ["--policy", BOUNDS[method], "--env", env_id, "--episodes", str(opts.episodes), "--seed", str(seed),
                "--out", str(root), "--no-progress"]  # fmt: skip
    elif method not in METHODS:
        raise ValueError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    elif opts.env_steps is None:
        raise ValueError(f"{method} needs --env-steps")
    elif method in SOLD_METHODS:
        module = "sold_agent"
        args = ["train", "--env", env_id, *tier_args(method, opts.tier), "--steps",
                str(agent_steps(env_id, opts.env_steps)), "--seed", str(seed), "--out", run_dir]  # fmt: skip
        if method == "sold-wo-oce":
            args += ["--autoencoder", "cnn"]
        if resume:
            args.append("--resume")
    elif method == "dreamerv3-sheeprl":
        module = "baselines.dreamerv3.train"
        agent_steps(env_id, opts.env_steps)  # the same check as the others; the launcher takes simulator steps
        args = ["--out", run_dir, "--env", env_id, "--seed", str(seed), "--env-steps", str(opts.env_steps),
                *tier_args(method, opts.tier)]  # fmt: skip
    else:  # tdmpc2
        if opts.tdmpc2_dir is None:
            raise ValueError("tdmpc2 needs --tdmpc2-dir (a clone of the official repository)")
        module = "baselines.tdmpc2.launch"
        # Upstream counts steps and eval_freq in agent steps and evaluates every 50,000 of them, 10 episodes each;
        # the protocol evaluates every EVAL_EVERY_ENV_STEPS simulator steps, EVAL_EPISODES episodes each.
        args = ["--tdmpc2-dir", str(opts.tdmpc2_dir), "--out", run_dir, *tier_args(method, opts.tier),
                f"task={tdmpc2_task(env_id)}", "obs=rgb", f"seed={seed}",
                f"steps={agent_steps(env_id, opts.env_steps)}",
                f"eval_freq={EVAL_EVERY_ENV_STEPS // action_repeat_for(env_id)}", f"eval_episodes={EVAL_EPISODES}",
                "enable_wandb=false"]  # fmt: skip
    return [sys.executable, "-m", module, *args, *device_args(method, opts.gpu), *opts.extra.get(method, ())]
