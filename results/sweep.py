"""Sweep launcher: methods × tasks × seeds as submitit jobs, one run directory in the results schema per job.

``python -m results.sweep --methods sold,random --tasks all --seeds 0,1,2 --env-steps N --out ROOT [-- extra args]``
runs every (method, env, seed) whose run directory ``run_dir_for(ROOT, method, env, seed)`` is not finished yet,
through submitit's local executor (at most ``--parallel`` at once on this machine) or SLURM (``--cluster slurm``).
Each job runs the method's own command in a subprocess; its output goes to ``ROOT/_sweep/<job>/command.log``.

Run states: *finished* (``read_run`` validates it and ``run.json`` has ``end_time``) is skipped; *unfinished* (the
directory exists with files but no ``end_time``) is resumed where the method can (sold, sold-wo-oce: ``--resume``
from ``checkpoints/latest.pt``; the bounds simply replay) and otherwise left alone unless ``--restart-unfinished``,
which first moves it to ``ROOT/_sweep/<job>/unfinished-<time>/`` (its ``run.json`` renamed ``run.json.unfinished``);
*new* runs are started. A finished run whose budget, preset or episode count differs from the sweep's is a
*conflict*: never touched, reported.

A lock file ``ROOT/_sweep/<job>/job.json`` marks a job while it runs, so a second sweep over the same root does not
start it again. The sweep process submits and waits: locally at most ``--parallel`` jobs at once (submitit's local
executor itself starts every submitted job at once), on SLURM all at once unless ``--parallel`` is given.

Exit status: 1 if a job failed, else 2 if runs were left alone (unfinished, running elsewhere, in conflict), else 0.

This module is the command line; the parts live beside it: ``sweep_commands`` (the methods and their commands),
``sweep_status`` (run states, locks, the ``_sweep`` folder), ``sweep_plan`` (the job table), ``sweep_job`` (what
runs inside a submitit job) and ``sweep_executor`` (submitting the jobs and waiting for them).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import sold_envs
from results.sweep_commands import DREAMER_PRESETS, METHODS, SOLD_PRESETS, TRAINED, SweepOptions
from results.sweep_executor import (
    REPO_ROOT,
    SLURM_TIMEOUT_MIN,
    ClusterOptions,
    Outcome,
    execute,
    interrupt_on_sigterm,
)
from results.sweep_job import make_importable
from results.sweep_plan import job_table, plan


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
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if "--" in argv:
        cut = argv.index("--")
        argv, extra = argv[:cut], argv[cut + 1 :]
    parser = argparse.ArgumentParser(
        prog="python -m results.sweep",
        description=__doc__.split("\n\n")[0],
        epilog="Arguments after -- are appended to every job's command.",
    )
    parser.add_argument("--methods", required=True, help=f"comma-separated: {', '.join(METHODS)}")
    parser.add_argument("--tasks", default="all", help="'all' (the eight SOLD tasks) or comma-separated ids")
    parser.add_argument("--seeds", default="0,1,2", help="comma-separated")
    parser.add_argument("--env-steps", type=int, help="training budget in simulator steps (trained methods)")
    parser.add_argument("--out", type=Path, required=True, help="results root")
    parser.add_argument("--preset", default=SweepOptions.preset, choices=SOLD_PRESETS, help="sold and sold-wo-oce")
    parser.add_argument(
        "--dreamer-preset", default=SweepOptions.dreamer_preset, choices=DREAMER_PRESETS, help="dreamerv3-sheeprl"
    )
    parser.add_argument(
        "--episodes", type=int, default=SweepOptions.episodes, help="episodes of random and scripted-oracle"
    )
    parser.add_argument("--tdmpc2-dir", type=Path, help="clone of the official TD-MPC2 repository")
    parser.add_argument("--parallel", type=int, help="jobs at once; 0: no limit (default 1 locally, no limit on slurm)")
    parser.add_argument("--cluster", default="local", choices=("local", "slurm"))
    parser.add_argument("--partition", help="slurm partition")
    parser.add_argument("--gpus-per-job", type=int, help="slurm GPUs per job")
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
    parser.add_argument("--dry-run", action="store_true", help="print the job table; submit nothing")
    parser.add_argument("--poll-s", type=float, default=None, help="seconds between job checks (1 local, 30 slurm)")
    args = parser.parse_args(argv)
    args.extra = extra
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
    pairs = []
    for item in args.slurm_extra:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--slurm-extra expects KEY=VALUE, got {item!r}")
        pairs.append((key, value))
    args.slurm_extra = tuple(pairs)
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """The command line (``python -m results.sweep --help``); returns the exit status."""
    args = parse_args(argv)
    opts = SweepOptions(
        env_steps=args.env_steps,
        preset=args.preset,
        dreamer_preset=args.dreamer_preset,
        episodes=args.episodes,
        tdmpc2_dir=args.tdmpc2_dir.resolve() if args.tdmpc2_dir else None,
        extra=tuple(args.extra),
    )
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
    root = args.out.resolve()
    slurm_only = {
        "--partition": args.partition,
        "--gpus-per-job": args.gpus_per_job,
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
    try:
        jobs = plan(args.methods, args.env_ids, args.seeds, root, opts, restart_unfinished=args.restart_unfinished)
    except ValueError as error:
        print(f"results.sweep: error: {error}", file=sys.stderr)
        return 2
    if args.dry_run:
        print(job_table(jobs))
        counts = ", ".join(f"{n} {action}" for action, n in Counter(job.action for job in jobs).items())
        print(f"dry run: {len(jobs)} jobs ({counts}); nothing submitted")
        return 0
    # The job processes unpickle results.sweep_job.run_job: make this checkout importable there (local and slurm
    # jobs inherit this environment).
    make_importable(os.environ, str(REPO_ROOT))
    poll = args.poll_s if args.poll_s is not None else (1.0 if cluster.cluster == "local" else 30.0)
    interrupt_on_sigterm()
    outcome = execute(jobs, cluster, poll_s=poll)
    print(summary(outcome))
    return outcome.exit_code


if __name__ == "__main__":
    sys.exit(main())
