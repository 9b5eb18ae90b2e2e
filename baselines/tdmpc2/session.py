"""One launcher run: builds the ``ours-*`` env, writes ``run.json`` and the eval records (baselines.md §3.3, §5).

The launcher installs the hooks in ``patches``; they call into this object, which owns the run
directory. Training episodes reach ``episodes.jsonl`` through the ``EpisodeRecorder`` inside the
adapter; evaluations reach ``evals.jsonl`` here, with per-episode lists, keyed by training simulator
steps; every ``Logger.log`` record upstream makes is mirrored into ``tdmpc2_log.jsonl``.

Evaluations are numbered with ``sold_envs.protocol.eval_index``, as in every method: upstream's periodic
evaluation by the multiple of ``eval_freq`` that made it due, and, when upstream's last evaluation came
before the budget (a budget off its ``eval_freq`` grid: 500,000 agent steps evaluate last at 499,500),
a final evaluation at the budget when training ends (1,000,000 simulator steps: index 334). The agent is
saved into ``<run>/checkpoints/`` at every evaluation and at the end, whatever ``save_agent`` and
``enable_wandb`` say (upstream saves at most ``final.pt``, at the end, into the clone's ``logs/``, and its
logger sets ``cfg.save_agent`` to false when wandb is off).
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import sold_envs
from baselines.tdmpc2.adapter import TaskConfigError, TdMpc2Env, cfg_field, make_env, parse_task
from sold_envs.protocol import (
    SUCCESS_DEFINITION,
    EvalProtocol,
    EvalRecord,
    RunInfo,
    RunWriter,
    config_sha256,
    cpu_description,
    eval_index,
    git_sha,
    now,
    relative_path,
    run_dir_for,
)

METHOD = "tdmpc2"
UPSTREAM_LOG_FILE = "tdmpc2_log.jsonl"  # upstream's own metrics (losses, its eval means), ours to keep
CHECKPOINTS = "checkpoints"  # <run>/checkpoints/env_steps_<N>.pt at each evaluation, final.pt at the end
FINAL_CHECKPOINT = "final.pt"
# The scale tiers every method records as run.json's preset; the model size stays in the config.
TIERS = ("paper", "small", "smoke")
PAPER_MODEL_SIZE = 5  # the paper's TD-MPC2: 5M parameters (B2), the only size its pixel encoder fits


class TierError(TaskConfigError):
    """An unknown tier name, or a tier that does not fit the model size (not a ValueError, as TaskConfigError)."""


def resolve_tier(preset: str | None, model_size: Any) -> str:
    """The tier run.json records: ``preset`` checked, or ``paper`` for ``model_size=5`` when none is named.

    ``model_size`` is upstream's (an int, its string from the command line, or ``None`` when unset).
    """
    size = None if model_size is None else str(model_size).strip()
    if preset is not None and preset not in TIERS:
        raise TierError(f"unknown tier {preset!r}: --preset must be one of {', '.join(TIERS)}")
    if preset == "paper" and size is not None and size != str(PAPER_MODEL_SIZE):
        raise TierError(
            f"--preset paper is the paper's configuration, model_size={PAPER_MODEL_SIZE}; got model_size={size} "
            "(name a smaller run --preset small or --preset smoke)"
        )
    if preset is not None:
        return preset
    if size == str(PAPER_MODEL_SIZE):
        return "paper"
    raise TierError(
        f"cannot tell the tier: pass model_size={PAPER_MODEL_SIZE} (the paper's 5M, tier paper) or name the tier "
        f"with --preset ({', '.join(TIERS)}); got model_size={size}"
    )


def device_name() -> str:
    """The CUDA device upstream trains on, or the CPU (only the fake-upstream tests get that far on one)."""
    torch = sys.modules.get("torch")  # train.py has imported it by the time the env is made
    if torch is not None and torch.cuda.is_available():
        return str(torch.cuda.get_device_name(torch.cuda.current_device()))
    return cpu_description()


def config_dict(cfg: Any) -> dict[str, Any]:
    """The resolved config as plain JSON data (upstream's cfg is a dataclass after ``parse_cfg``)."""
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        data: Any = dataclasses.asdict(cfg)
    elif hasattr(cfg, "_metadata") and hasattr(cfg, "_content"):  # an OmegaConf config
        from omegaconf import OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True)
    elif isinstance(cfg, Mapping):
        data = dict(cfg)
    else:
        data = dict(vars(cfg))
    return json.loads(json.dumps(data, default=str))


def _scalar(value: Any) -> Any:
    """A JSON value for one upstream metric (tensors and numpy scalars become numbers)."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return str(value)


@dataclasses.dataclass
class Session:
    commit: str  # the clone's commit: run.json's method_version
    out: Path | None  # run directory; None: run_dir_for(launch_cwd / 'runs', ...)
    launch_cwd: Path
    overrides: list[str]
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    preset: str | None = None  # the tier (TIERS); None: resolve_tier(None, cfg.model_size)
    seed_steps: int | None = None  # None: upstream's max(1000, 5 * episode length)
    keep_checkpoints: int = 2  # evaluation checkpoints kept (the newest); 0 keeps all; final.pt always stays
    writer: RunWriter | None = None
    env: TdMpc2Env | None = None
    trainer: Any = None  # upstream's OnlineTrainer, once its train() runs (patches.patch_trainer)
    every_env_steps: int = 0  # eval_freq x the env's repeat; set with the env
    budget_env_steps: int = 0  # steps x the env's repeat; set with the env
    last_eval_env_steps: int | None = None
    _final: bool = dataclasses.field(default=False, init=False)  # the final evaluation is running
    _checkpoints: list[Path] = dataclasses.field(default_factory=list, init=False)

    # ----- hooks (patches.py installs them) -----------------------------------------------------------
    def make_env(self, cfg: Any, original: Callable[[Any], Any], tensor_wrapper: type) -> Any:
        """Upstream's ``envs.make_env`` for ``ours-*`` tasks; every other task goes to ``original``."""
        env_id = parse_task(str(cfg_field(cfg, "task", "")))
        if env_id is None or cfg_field(cfg, "multitask", False):
            return original(cfg)
        if self.env is not None:
            raise RuntimeError("the launcher makes one ours-* env per run")
        self.env = make_env(cfg, **self.env_kwargs)  # validates the task before a run directory exists
        if self.seed_steps is not None and self.seed_steps < self.env.max_episode_steps:
            # §3.2 fact 6: the first update needs one finished episode in the buffer
            raise TaskConfigError(f"--seed-steps must be >= the episode length ({self.env.max_episode_steps})")
        self.preset = resolve_tier(self.preset, cfg_field(cfg, "model_size"))
        repeat = self.env.env_action_repeat
        self.every_env_steps = int(cfg_field(cfg, "eval_freq")) * repeat
        self.budget_env_steps = int(cfg_field(cfg, "steps")) * repeat
        if self.every_env_steps < 1:
            raise TaskConfigError(f"eval_freq must be >= 1, got {cfg_field(cfg, 'eval_freq')}")
        self.writer = self.env.recorder.writer = RunWriter(self._run_dir(env_id, int(cfg.seed)))
        env = tensor_wrapper(self.env)
        # The fields upstream's make_env writes (envs/__init__.py), with the same values (§3.1).
        cfg.obs_shape = {cfg_field(cfg, "obs", "state"): env.observation_space.shape}
        cfg.action_dim = env.action_space.shape[0]
        cfg.episode_length = env.max_episode_steps
        cfg.seed_steps = max(1000, 5 * cfg.episode_length) if self.seed_steps is None else self.seed_steps
        self.writer.write_run_info(self.run_info(cfg, env_id))
        return env

    def evaluate(self, trainer: Any, original: Callable[[Any], Any]) -> Any:
        """Upstream's ``OnlineTrainer.eval`` with the adapter in eval mode; one EvalRecord per call.

        Upstream evaluates at the first episode end at or after each multiple of ``eval_freq``: the
        evaluation is numbered by that multiple (``eval_index``), keyed by the training steps so far. The
        final evaluation (``finish_training``) is keyed and numbered by the budget.
        """
        if self.env is None or self.writer is None:
            return original(trainer)
        every = self.every_env_steps
        if self._final:
            env_steps = self.budget_env_steps
            index = eval_index(env_steps, every)
        else:
            env_steps = self.env.train_env_steps  # training simulator steps so far (B4)
            index = eval_index(env_steps // every * every, every)
        with self.env.evaluating(index, final=self._final) as episodes:
            metrics = original(trainer)
        if episodes:
            agent = getattr(trainer, "agent", None)
            checkpoint = None if agent is None else self._save_agent(agent, f"env_steps_{env_steps}.pt")
            finals = [e.success_final for e in episodes]
            anys = [e.success_any for e in episodes]
            self.writer.eval(
                EvalRecord.from_episodes(
                    env_steps=env_steps,
                    returns=[e.return_ for e in episodes],
                    successes_final=None if None in finals else finals,
                    successes_any=None if None in anys else anys,
                    wall_time=time.time(),
                    checkpoint=checkpoint,
                )
            )
            self.last_eval_env_steps = env_steps
        return metrics

    def finish_training(self, logger: Any, agent: Any) -> None:
        """Before upstream's ``Logger.finish``: the final evaluation at the budget if none was, the agent saved.

        Upstream's loop ends after ``steps + 1`` agent steps; when its last evaluation came earlier than the
        budget, the trained agent is evaluated once more (through the trainer's ``eval``, so upstream's logs
        get it too), keyed by the budget. ``final.pt`` is the agent after the last update.
        """
        if self.env is None or self.writer is None:
            return
        last = self.last_eval_env_steps
        if self.trainer is not None and (last is None or last < self.budget_env_steps):
            self._final = True
            try:
                metrics = dict(self.trainer.eval())
            finally:
                self._final = False
            common = getattr(self.trainer, "common_metrics", None)
            if callable(common):
                metrics.update(common())
            logger.log(metrics, "eval")
        if agent is not None:
            self._save_agent(agent, FINAL_CHECKPOINT)

    def mirror_log(self, metrics: Mapping[str, Any], category: str) -> None:
        """Append one upstream ``Logger.log`` record, keyed by our simulator steps, to ``tdmpc2_log.jsonl``."""
        if self.env is None or self.writer is None:
            return
        line = {"category": category, "env_steps": self.env.train_env_steps}
        line.update({str(k): _scalar(v) for k, v in metrics.items()})
        with open(self.writer.path / UPSTREAM_LOG_FILE, "a") as f:
            f.write(json.dumps(line, separators=(",", ":")) + "\n")

    def finish(self) -> None:
        if self.writer is not None:
            self.writer.finish()

    def _save_agent(self, agent: Any, name: str) -> str:
        """``agent.save`` (upstream's: the model's state dict) into ``<run>/checkpoints/<name>``; its relative path.

        Evaluation checkpoints beyond the newest ``keep_checkpoints`` are deleted (0 keeps all).
        """
        assert self.writer is not None
        path = self.writer.path / CHECKPOINTS / name
        path.parent.mkdir(parents=True, exist_ok=True)
        agent.save(str(path))
        if name != FINAL_CHECKPOINT:
            if path in self._checkpoints:
                self._checkpoints.remove(path)
            self._checkpoints.append(path)
            while self.keep_checkpoints > 0 and len(self._checkpoints) > self.keep_checkpoints:
                self._checkpoints.pop(0).unlink(missing_ok=True)
        return relative_path(path, self.writer.path)

    # ----- run.json ---------------------------------------------------------------------------------
    def _run_dir(self, env_id: str, seed: int) -> Path:
        path = self.out or self.launch_cwd / run_dir_for("runs", METHOD, env_id, seed)
        if (path / "run.json").exists():
            raise FileExistsError(f"{path} already holds a run; pass another --out or remove it")
        return path

    def run_info(self, cfg: Any, env_id: str) -> RunInfo:
        assert self.env is not None
        repeat = self.env.env_action_repeat
        config = config_dict(cfg)
        config["launcher"] = {
            "overrides": self.overrides,
            "env_kwargs": self.env_kwargs,
            "seed_steps": self.seed_steps,
            "keep_checkpoints": self.keep_checkpoints,
        }
        return RunInfo(
            method=METHOD,
            method_version=self.commit,
            env_id=env_id,
            seed=int(cfg.seed),
            action_repeat=repeat,
            episode_length=self.env.max_episode_steps,
            observation_shape=list(self.env.recorder.observation_space.shape),  # the env's frame, as for SOLD
            budget_env_steps=self.budget_env_steps,
            config=config,
            config_sha256=config_sha256(config),
            sold_envs_version=sold_envs.__version__,
            preset=resolve_tier(self.preset, cfg_field(cfg, "model_size")),
            eval_protocol=EvalProtocol(
                every_env_steps=self.every_env_steps,
                n_episodes=int(cfg.eval_episodes),
                success_def=SUCCESS_DEFINITION,
            ),
            git_sha=git_sha(__file__),  # our repo's commit (+dirty)
            host=platform.node(),
            device=device_name(),
            start_time=now(),
        )
