"""One launcher run: builds the ``ours-*`` env, writes ``run.json`` and the eval records (baselines.md §3.3, §5).

The launcher installs the hooks in ``patches``; they call into this object, which owns the run
directory. Training episodes reach ``episodes.jsonl`` through the ``EpisodeRecorder`` inside the
adapter; evaluations reach ``evals.jsonl`` here, with per-episode lists, keyed by training simulator
steps; every ``Logger.log`` record upstream makes is mirrored into ``tdmpc2_log.jsonl``.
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
    git_sha,
    now,
    run_dir_for,
)

METHOD = "tdmpc2"
UPSTREAM_LOG_FILE = "tdmpc2_log.jsonl"  # upstream's own metrics (losses, its eval means), ours to keep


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
    preset: str | None = None
    seed_steps: int | None = None  # None: upstream's max(1000, 5 * episode length)
    writer: RunWriter | None = None
    env: TdMpc2Env | None = None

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
        """Upstream's ``OnlineTrainer.eval`` with the adapter in eval mode; one EvalRecord per call."""
        if self.env is None or self.writer is None:
            return original(trainer)
        with self.env.evaluating() as episodes:
            metrics = original(trainer)
        if episodes:
            finals = [e.success_final for e in episodes]
            anys = [e.success_any for e in episodes]
            self.writer.eval(
                EvalRecord.from_episodes(
                    env_steps=self.env.train_env_steps,  # training simulator steps so far (B4)
                    returns=[e.return_ for e in episodes],
                    successes_final=None if None in finals else finals,
                    successes_any=None if None in anys else anys,
                    wall_time=time.time(),
                )
            )
        return metrics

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
        config["launcher"] = {"overrides": self.overrides, "env_kwargs": self.env_kwargs, "seed_steps": self.seed_steps}
        return RunInfo(
            method=METHOD,
            method_version=self.commit,
            env_id=env_id,
            seed=int(cfg.seed),
            action_repeat=repeat,
            episode_length=self.env.max_episode_steps,
            observation_shape=list(self.env.recorder.observation_space.shape),  # the env's frame, as for SOLD
            budget_env_steps=int(cfg.steps) * repeat,
            config=config,
            config_sha256=config_sha256(config),
            sold_envs_version=sold_envs.__version__,
            preset=self.preset or f"model_size={cfg_field(cfg, 'model_size')}",
            eval_protocol=EvalProtocol(
                every_env_steps=int(cfg.eval_freq) * repeat,
                n_episodes=int(cfg.eval_episodes),
                success_def=SUCCESS_DEFINITION,
            ),
            git_sha=git_sha(__file__),  # our repo's commit (+dirty)
            host=platform.node(),
            device=device_name(),
            start_time=now(),
        )
