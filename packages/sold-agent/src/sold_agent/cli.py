"""The ``sold-agent`` command: ``collect`` random episodes, ``pretrain`` SAVi on them, ``train`` the agent
online, ``evaluate`` it, ``probe`` how well a SAVi's slots locate the scene's entities, and
``split-checkpoint`` a checkpoint into parts small enough to commit.

``sold-agent COMMAND --help`` lists every flag; presets are chosen with ``--preset paper|small|debug``
and single fields are overridden by their own flags.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import tyro

from sold_agent.config import PresetName
from sold_agent.probe.run import ProbeRun
from sold_agent.train.evaluate import EvaluateRun
from sold_agent.train.pretrain import PretrainRun
from sold_agent.train.run import TrainRun


@dataclass
class Collect:
    """Random-policy episodes from any registered id into compressed shards (resumable)."""

    env: str
    """a registered id, e.g. SOLD/ReachSpecific-v0, SOLD/DMC-CartpoleBalance-v0, SOLD/MW-Hammer-v0"""
    out: Path
    """dataset folder; rerunning the same command resumes it"""
    episodes: int | None = None
    """training episodes (default: --preset's pre-training count; paper: a million frames, 38,462 episodes)"""
    preset: PresetName | None = None
    """take the number of episodes from this preset when --episodes is not given"""
    workers: int = 1
    segmentation: bool = False
    """also store ground-truth instance ids (the eight SOLD tasks)"""
    val_episodes: int | None = None
    """validation episodes (default 5 % of --episodes, at least 1)"""
    episode_steps: int | None = None
    """agent steps per episode (default 25, agent.md §13.1)"""
    shard_size: int = 50
    seed: int = 0
    env_kwargs: str = "{}"
    """JSON object of constructor kwargs, e.g. '{"fast_render": true}'"""
    policy: str = "random"
    """what plays the training episodes: 'random' (the paper) or 'thirds' (S3: a third each of random,
    scripted-oracle and per-step mixed episodes; the eight SOLD tasks and Meta-World); validation stays random"""
    entities: bool = False
    """also store the grip site's and the objects' world positions and pixels with every frame (SOLD tasks;
    what `sold-agent probe` scores slots against)"""


def _collect(args: Collect) -> None:
    from sold_agent.data.collect import collect

    try:
        kwargs = json.loads(args.env_kwargs)
    except json.JSONDecodeError as error:
        raise SystemExit(f"--env-kwargs is not valid JSON: {error}") from error
    if not isinstance(kwargs, dict):
        raise SystemExit("--env-kwargs must be a JSON object")
    if args.episodes is None:
        if args.preset is None:
            raise ValueError("pass --episodes N, or --preset NAME to collect that preset's pre-training data")
        from sold_agent.config import preset, pretrain_episodes_of

        args.episodes = pretrain_episodes_of(preset(args.preset).loop)
    manifest = collect(
        args.env,
        args.episodes,
        args.out,
        workers=args.workers,
        segmentation=args.segmentation,
        val_episodes=args.val_episodes,
        seed=args.seed,
        shard_size=args.shard_size,
        episode_steps=args.episode_steps,
        env_kwargs=kwargs,
        policy=args.policy,
        entities=args.entities,
    )
    print(
        f"{args.out}: {manifest.episodes['train']} train + {manifest.episodes['val']} val episodes of "
        f"{manifest.episode_steps + 1} frames from {manifest.env_id}"
    )


def _pretrain(args: PretrainRun) -> None:
    from sold_agent.train.pretrain import pretrain

    result = pretrain(args)
    print(json.dumps({"out": str(args.out), **result}))


def _train(args: TrainRun) -> None:
    from sold_agent.train.loop import train

    print(json.dumps({"out": str(args.out) if args.out else None, **train(args)}))


def _evaluate(args: EvaluateRun) -> None:
    from sold_agent.train.evaluate import evaluate

    print(json.dumps(evaluate(args)))


def _probe(args: ProbeRun) -> None:
    from sold_agent.probe.run import run_probe

    print(json.dumps(run_probe(args)))


@dataclass
class SplitCheckpoint:
    """Store a checkpoint as parts of at most --part-mb each (NAME.part-000, ...) plus NAME.parts.json, so that
    it can be committed where large files are refused; every command that reads NAME joins the parts."""

    checkpoint: tyro.conf.Positional[Path]
    """the checkpoint file, e.g. runs/savi/checkpoints/latest.pt"""
    out: Path | None = None
    """where the parts go, as a file name (default: next to the checkpoint, which is kept)"""
    part_mb: float = 4.0
    """largest part, in MiB"""


def _split(args: SplitCheckpoint) -> None:
    from sold_agent.train.checkpoint import split_checkpoint

    if not args.part_mb > 0:
        raise ValueError(f"--part-mb must be > 0, got {args.part_mb}")
    files = split_checkpoint(args.checkpoint, math.ceil(args.part_mb * 2**20), args.out)
    print(json.dumps({"files": [str(f) for f in files], "bytes": [f.stat().st_size for f in files]}))


def main(argv: list[str] | None = None) -> None:
    args = tyro.extras.subcommand_cli_from_dict(
        {
            "collect": Collect,
            "pretrain": PretrainRun,
            "train": TrainRun,
            "evaluate": EvaluateRun,
            "probe": ProbeRun,
            "split-checkpoint": SplitCheckpoint,
        },
        args=sys.argv[1:] if argv is None else argv,
        prog="sold-agent",
    )
    from sold_agent.data.episodes import DatasetError
    from sold_agent.train.checkpoint import CheckpointError
    from sold_envs import UnknownEnvError

    try:
        if isinstance(args, Collect):
            _collect(args)
        elif isinstance(args, PretrainRun):
            _pretrain(args)
        elif isinstance(args, TrainRun):
            _train(args)
        elif isinstance(args, ProbeRun):
            _probe(args)
        elif isinstance(args, SplitCheckpoint):
            _split(args)
        else:
            _evaluate(args)
    except UnknownEnvError as error:  # the id came from --env (or a checkpoint's record of it)
        _refuse(f"--env: {error}")
    except (DatasetError, CheckpointError, FileExistsError, FileNotFoundError, ValueError, RuntimeError) as error:
        _refuse(str(error))


def _refuse(message: str) -> None:
    """An error about what the user passed: one line on stderr, exit status 2 (as argparse's usage errors)."""
    print(f"sold-agent: error: {' '.join(message.split())}", file=sys.stderr)
    raise SystemExit(2)
