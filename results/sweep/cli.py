"""The sweep's command line: ``python -m results.sweep --help`` (what it does: the ``results.sweep`` docstring)."""

from __future__ import annotations

import argparse
import os
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import results.sweep
import sold_envs
from results.sweep.commands import (
    METHODS,
    TIER_ARGS,
    TIERS,
    TRAINED,
    SweepOptions,
    final_eval_note,
    parse_extra,
    tier_args,
    tier_of_preset,
)
from results.sweep.executor import (
    REPO_ROOT,
    SLURM_TIMEOUT_MIN,
    ClusterOptions,
    Outcome,
    execute,
    interrupt_on_sigterm,
    job_has_gpu,
    visible_gpus,
)
from results.sweep.job import make_importable
from results.sweep.plan import job_table, plan

# sbatch options that ask for GPUs: the sweep takes those from --gpus-per-job only, which also picks the devices
GPU_SBATCH_KEYS = ("gpus", "gpus-per-node", "gpus-per-task", "gpus-per-socket", "gres")
# the per-method preset options that --tier replaced: refused, so an old command line never changes meaning
OLD_PRESET_FLAGS = ("--preset", "--dreamer-preset")


def summary(outcome: Outcome) -> str:
    """The closing report: counts, then every failed and left-alone job with its log or run directory."""
    lines = [
        f"sweep: {len(outcome.done)} done, {len(outcome.skipped)} skipped (finished), "
        f"{len(outcome.failed)} failed, {len(outcome.left)} left alone"
    ]
    for job, reason in outcome.failed:
        lines.append(f"  failed {job.label}: {reason}")
    for job in outcome.left:
        lines.append(f"  left {job.label} ({job.status}): {job.note} [{job.run_dir}]")
    return "\n".join(lines)


def _csv(text: str) -> list[str]:
    return [part.strip() for part in text.split(",") if part.strip()]


def expand_tasks(spec: str) -> list[str]:
    """``'all'`` (the eight SOLD tasks) or a comma-separated list of registered ids."""
    if spec == "all":
        return [task.id for task in sold_envs.TASKS]
    env_ids = list(dict.fromkeys(_csv(spec)))
    for env_id in env_ids:
        sold_envs.registration.check_id(env_id)
    if not env_ids:
        raise ValueError("--tasks lists no env")
    return env_ids


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The sweep's options, checked; ``args.extra`` maps a method to the arguments appended to its commands."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="python -m results.sweep",
        description=(results.sweep.__doc__ or "").split("\n\n")[0],
        epilog="--extra METHOD=ARGS appends ARGS (split as a shell would) to that method's commands only, e.g. "
        "--extra dreamerv3-sheeprl='algo.replay_ratio=0.25' --extra sold='--replay-on-disk'.",
    )
    parser.add_argument("--methods", required=True, help=f"comma-separated: {', '.join(METHODS)}")
    parser.add_argument("--tasks", default="all", help="'all' (the eight SOLD tasks) or comma-separated ids")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated")
    parser.add_argument("--env-steps", type=int, help="training budget in simulator steps (trained methods)")
    parser.add_argument("--out", type=Path, required=True, help="results root")
    parser.add_argument(
        "--tier",
        default=SweepOptions.tier,
        choices=TIERS,
        help="scale tier of every trained method, each in its own configuration (results.sweep.commands.TIER_ARGS): "
        "paper is each method's paper configuration (SOLD and w/o OCE preset paper, DreamerV3 12M, TD-MPC2 5M); "
        "small and smoke are smaller (SOLD's smoke: its preset debug; TD-MPC2's: model_size=1); smoke: CI only",
    )
    for old_flag in OLD_PRESET_FLAGS:  # kept only to refuse them by name (parse_args)
        parser.add_argument(old_flag, dest=old_flag.lstrip("-").replace("-", "_"), help=argparse.SUPPRESS)
    parser.add_argument(
        "--episodes", type=int, default=SweepOptions.episodes, help="episodes of random and scripted-oracle"
    )
    parser.add_argument("--tdmpc2-dir", type=Path, help="clone of the official TD-MPC2 repository")
    parser.add_argument("--parallel", type=int, help="jobs at once; 0: no limit (default 1 locally, no limit on slurm)")
    parser.add_argument("--cluster", default="local", choices=("local", "slurm"))
    parser.add_argument("--partition", help="slurm partition")
    parser.add_argument(
        "--gpus-per-job",
        type=int,
        help="GPUs per job (slurm: requested; local: 0 = CPU jobs, >= 1 = GPU jobs sharing this machine's GPUs; "
        "default: none on slurm, locally the GPUs this machine shows); picks each method's device",
    )
    parser.add_argument("--cpus-per-job", type=int, help="slurm CPUs per job")
    parser.add_argument(
        "--time-min", type=int, help=f"job time limit in minutes (default {SLURM_TIMEOUT_MIN} on slurm, none locally)"
    )
    parser.add_argument("--mem-gb", type=float, help="slurm memory per job")
    parser.add_argument(
        "--slurm-extra",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra sbatch option, e.g. account=myproject (repeatable)",
    )
    parser.add_argument(
        "--restart-unfinished",
        action="store_true",
        help="move unfinished runs that cannot be resumed aside and start them over",
    )
    parser.add_argument(
        "--extra",
        action="append",
        default=[],
        metavar="METHOD=ARGS",
        help="arguments for one method's commands (repeatable), e.g. sold='--replay-on-disk'",
    )
    parser.add_argument("--dry-run", action="store_true", help="print the job table; submit nothing")
    parser.add_argument("--poll-s", type=float, default=None, help="seconds between job checks (1 local, 30 slurm)")
    if "--" in argv:
        parser.error(
            "arguments after -- are no longer appended to every job; give each method its own with "
            "--extra METHOD=ARGS (repeatable)"
        )
    args = parser.parse_args(argv)
    for old_flag in OLD_PRESET_FLAGS:
        value = getattr(args, old_flag.lstrip("-").replace("-", "_"))
        if value is not None:
            tier = tier_of_preset(value)
            hint = f" (here --tier {tier})" if tier in TIERS else ""
            parser.error(
                f"{old_flag} is gone: one scale tier now covers every method, --tier {'|'.join(TIERS)}{hint}; "
                "each method maps it to its own configuration (sold's smoke is its preset debug, TD-MPC2's paper "
                "is model_size=5), results.sweep.commands.TIER_ARGS"
            )
    args.methods = list(dict.fromkeys(_csv(args.methods)))
    unknown = [m for m in args.methods if m not in METHODS]
    if unknown or not args.methods:
        parser.error(f"unknown methods {unknown}; known: {', '.join(METHODS)}")
    try:
        args.seeds = [int(s) for s in _csv(args.seeds)]
        args.env_ids = expand_tasks(args.tasks)
    except (ValueError, KeyError) as error:
        parser.error(str(error))
    if not args.seeds:
        parser.error("--seeds lists no seed")
    if any(m in TRAINED for m in args.methods) and (args.env_steps is None or args.env_steps < 1):
        parser.error("--env-steps (> 0) is needed for " + ", ".join(m for m in args.methods if m in TRAINED))
    if "tdmpc2" in args.methods and args.tdmpc2_dir is None:
        parser.error("tdmpc2 needs --tdmpc2-dir")
    if args.parallel is not None and args.parallel < 0:
        parser.error("--parallel must be >= 0 (0: no limit)")
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    if args.gpus_per_job is not None and args.gpus_per_job < 0:
        parser.error("--gpus-per-job must be >= 0")
    try:
        args.extra = parse_extra(args.extra, args.methods)
    except ValueError as error:
        parser.error(str(error))
    pairs = []
    for item in args.slurm_extra:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--slurm-extra expects KEY=VALUE, got {item!r}")
        name = key.strip().lstrip("-").replace("_", "-")
        if name in GPU_SBATCH_KEYS and (name != "gres" or "gpu" in value):
            parser.error(f"--slurm-extra {item}: ask for GPUs with --gpus-per-job, which also picks each job's device")
        pairs.append((key, value))
    args.slurm_extra = tuple(pairs)
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (``python -m results.sweep --help``); returns the exit status."""
    args = parse_args(argv)
    cluster = ClusterOptions(
        cluster=args.cluster,
        parallel=args.parallel,
        partition=args.partition,
        gpus_per_job=args.gpus_per_job,
        cpus_per_job=args.cpus_per_job,
        time_min=args.time_min,
        mem_gb=args.mem_gb,
        slurm_extra=args.slurm_extra,
    )
    gpu, why = job_has_gpu(cluster)
    opts = SweepOptions(
        env_steps=args.env_steps,
        tier=args.tier,
        episodes=args.episodes,
        tdmpc2_dir=args.tdmpc2_dir.resolve() if args.tdmpc2_dir else None,
        gpu=gpu,
        extra=args.extra,
    )
    root = args.out.resolve()
    slurm_only = {
        "--partition": args.partition,
        "--cpus-per-job": args.cpus_per_job,
        "--mem-gb": args.mem_gb,
        "--slurm-extra": args.slurm_extra,
    }
    ignored = [flag for flag, value in slurm_only.items() if value]
    if cluster.cluster == "local" and ignored:
        print(
            f"note: {', '.join(ignored)} apply to --cluster slurm only; local jobs share this machine's "
            "CPUs and GPUs (CUDA_VISIBLE_DEVICES as set for the sweep)"
        )
    if cluster.cluster == "local" and gpu and args.gpus_per_job is not None and visible_gpus() == 0:
        print(f"note: {why} but this machine shows no GPU (nvidia-smi); the jobs will ask for CUDA")
    try:
        jobs = plan(args.methods, args.env_ids, args.seeds, root, opts, restart_unfinished=args.restart_unfinished)
    except ValueError as error:
        print(f"results.sweep: error: {error}", file=sys.stderr)
        return 2
    print(f"jobs {'have a GPU' if gpu else 'run on CPU'} ({why})")
    tiered = [m for m in args.methods if m in TIER_ARGS]
    if tiered:
        print(f"tier {args.tier}: " + "; ".join(f"{m} {' '.join(tier_args(m, args.tier))}" for m in tiered))
    if args.env_steps is not None and any(m in TRAINED for m in args.methods):
        print(final_eval_note(args.env_steps))
    if args.dry_run:
        print(job_table(jobs))
        counts = ", ".join(f"{n} {action}" for action, n in Counter(job.action for job in jobs).items())
        print(f"dry run: {len(jobs)} jobs ({counts}); nothing submitted")
        return 0
    # The job processes unpickle results.sweep.job.run_job: make this checkout importable there (local and slurm
    # jobs inherit this environment).
    make_importable(os.environ, str(REPO_ROOT))
    poll = args.poll_s if args.poll_s is not None else (1.0 if cluster.cluster == "local" else 30.0)
    interrupt_on_sigterm()
    outcome = execute(jobs, cluster, poll_s=poll)
    print(summary(outcome))
    return outcome.exit_code


if __name__ == "__main__":
    sys.exit(main())
