"""The sweep's plan: every (method, env, seed) job, its run's status, the action the sweep takes and its command."""

from __future__ import annotations

import itertools
import shlex
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from results.sweep.commands import BOUNDS, SweepOptions, check_plan, device_for, method_command
from results.sweep.status import SWEEP_DIR, conflict, job_name, lock_holder, resume_check, run_status
from sold_envs.protocol import run_dir_for


@dataclass
class Job:
    """One (method, env, seed) of the sweep and what the sweep does with it."""

    method: str
    env_id: str
    seed: int
    run_dir: Path
    log_dir: Path
    status: str  # finished | unfinished | new
    action: str  # skip | conflict | running | run | resume | restart | leave
    command: list[str] = field(default_factory=list)
    note: str = ""
    device: str = "-"  # cuda | cpu | - (the bounds)

    @property
    def name(self) -> str:
        """The job's name (its folder under ``ROOT/_sweep``, its submitit and SLURM name)."""
        return job_name(self.method, self.env_id, self.seed)

    @property
    def label(self) -> str:
        """The job as the sweep's messages name it."""
        return f"{self.method} {self.env_id} seed {self.seed}"


def plan(
    methods: Sequence[str],
    env_ids: Sequence[str],
    seeds: Sequence[int],
    root: Path,
    opts: SweepOptions,
    restart_unfinished: bool = False,
) -> list[Job]:
    """Every job of the sweep with its status, the action the sweep takes and its command.

    Refuses (``ValueError``) a method without the GPU it needs and a budget that is not whole agent steps. An
    unfinished run is resumed only where ``resume_check`` allows it (the recorded budget compared with the planned
    one); otherwise it is left alone, or moved aside and started over with ``restart_unfinished``.
    """
    check_plan(methods, env_ids, opts)
    jobs = []
    for method, env_id, seed in itertools.product(methods, env_ids, seeds):
        run_dir = run_dir_for(root, method, env_id, seed)
        log_dir = root / SWEEP_DIR / job_name(method, env_id, seed)
        status, note, resume = run_status(run_dir), "", False
        holder = lock_holder(log_dir)
        if holder is not None:
            action, note = "running", f"held by {holder}"
        elif status == "finished":
            note = conflict(method, run_dir, opts) or ""
            action = "conflict" if note else "skip"
        elif status == "new":
            action = "run"
        else:
            ok, why = resume_check(method, run_dir, opts)
            if ok:
                action, note, resume = "resume", why, method not in BOUNDS
            elif restart_unfinished:
                action, note = "restart", f"{why}; moved aside first, then started over"
            else:
                action, note = "leave", f"not resumed: {why}; pass --restart-unfinished to start it over"
        command = method_command(method, env_id, seed, root, opts, resume=resume)
        device = device_for(method, opts.gpu)
        jobs.append(Job(method, env_id, seed, run_dir, log_dir, status, action, command, note, device))
    return jobs


def job_table(jobs: Sequence[Job]) -> str:
    """The plan as text: one line per job, its command indented below."""
    lines = [f"{'method':18s} {'env':30s} {'seed':>4s}  {'status':10s} {'action':8s} {'device':6s} note"]
    for job in jobs:
        lines.append(
            f"{job.method:18s} {job.env_id:30s} {job.seed:4d}  {job.status:10s} {job.action:8s} {job.device:6s} "
            f"{job.note}"
        )
        lines.append(f"    {shlex.join(job.command)}")
    return "\n".join(lines)
