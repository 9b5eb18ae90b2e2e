"""``sold-agent evaluate``: deterministic episodes of a trained agent, in the shared results schema."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tyro

from sold_agent import envs
from sold_agent.agent import SOLDAgent
from sold_agent.config import preset_from_config, resolve_device
from sold_agent.train.checkpoint import CheckpointError, load_checkpoint


@dataclass
class EvaluateRun:
    """Play deterministic episodes with a trained agent; writes evals.jsonl (and a video) under --out."""

    checkpoint: tyro.conf.Positional[Path]
    """a run directory (its checkpoints/latest.pt) or a checkpoint file"""
    episodes: int = 5
    video: bool = False
    seed: int = 123
    device: str = "auto"
    out: Path | None = None
    """default: <run>/evaluate"""


def load_agent(path: Path, device: str = "cpu") -> tuple[SOLDAgent, dict[str, Any]]:
    """The agent stored in a train checkpoint (or a run directory's latest one) and the checkpoint's config."""
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoints" / "latest.pt"
    state = load_checkpoint(path, map_location=device)
    if state.get("kind") != "train":
        raise CheckpointError(f"{path} is a {state.get('kind')!r} checkpoint, not a `sold-agent train` one")
    config = state["config"]
    chosen = preset_from_config(config)  # the sizes the run was trained with, whatever the preset is today
    action_dim = state["agent"]["model"]["dynamics.action.weight"].shape[1]  # Linear(A -> dim)
    agent = SOLDAgent(chosen, action_dim, device)
    agent.load_training_state(state["agent"])
    return agent, {**config, "checkpoint": str(path), "step": state["counters"][0]}


def evaluate(run: EvaluateRun) -> dict[str, Any]:
    from sold_agent.train.loop import evaluate_policy, video_frames
    from sold_envs.media import write_video
    from sold_envs.protocol import EvalRecord, RunWriter, relative_path

    if run.episodes < 1:
        raise ValueError("--episodes must be >= 1")
    device = resolve_device(run.device)
    agent, config = load_agent(run.checkpoint, device)
    env = envs.make_env(config["env"])
    agent.attach_env(env)
    try:
        result = evaluate_policy(agent, env, run.episodes, run.seed, run.video)
        repeat = int(env.unwrapped.action_repeat)
    finally:
        env.close()
    run_dir = Path(config["checkpoint"]).parent.parent
    out = Path(run.out) if run.out else run_dir / "evaluate"
    record = EvalRecord.from_episodes(
        config["step"] * repeat,
        result["returns"],
        result["success_final"],
        result["success_any"],
        time.time(),
        relative_path(config["checkpoint"], run_dir),  # e.g. checkpoints/latest.pt: the run folder stays movable
    )
    RunWriter(out).eval(record)
    if run.video:
        write_video(out / f"eval_{record.env_steps}.mp4", video_frames(result["frames"]), fps=10)
    return {
        "out": str(out),
        "return_mean": record.return_mean,
        "success_rate": record.success_rate,
        "returns": record.returns,
    }
