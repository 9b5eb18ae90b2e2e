"""Where a sweep job's files are and what state its run is in: finished, unfinished or new; locked or free."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from results.sweep_commands import BOUNDS, SOLD_METHODS, SweepOptions
from sold_envs.protocol import SchemaError, read_run
from sold_envs.protocol.schema import RUN_FILE

SWEEP_DIR = "_sweep"  # under the results root; not a method, so run discovery should skip it
LOG_FILE, LOCK_FILE = "command.log", "job.json"  # in ROOT/_sweep/<job>/


def job_name(method: str, env_id: str, seed: int) -> str:
    return f"{method}__{env_id.replace('/', '-')}__seed{seed}"


def run_status(run_dir: Path) -> str:
    """``'finished'``, ``'unfinished'`` (exists with files, no validated ``end_time``) or ``'new'``."""
    if not run_dir.is_dir() or not any(run_dir.iterdir()):
        return "new"
    try:
        return "finished" if read_run(run_dir).info.end_time is not None else "unfinished"
    except SchemaError:
        return "unfinished"


def resumable(method: str, run_dir: Path) -> bool:
    """Whether an unfinished run of ``method`` can be continued in place."""
    if method in BOUNDS:
        return True  # a bounds run is replayed from scratch; results.bounds clears its own unfinished files
    if method in SOLD_METHODS:
        return (run_dir / "checkpoints" / "latest.pt").exists()
    return False


def conflict(method: str, run_dir: Path, opts: SweepOptions) -> str | None:
    """Why a finished run does not belong to this sweep (method, budget, preset, episodes), or None."""
    info = read_run(run_dir).info
    if info.method != method:
        return f"run.json says method {info.method!r}"
    if method in BOUNDS:
        if info.eval_protocol.n_episodes != opts.episodes:
            return f"{info.eval_protocol.n_episodes} episodes, the sweep asks for {opts.episodes}"
        return None
    if opts.env_steps is not None and info.budget_env_steps != opts.env_steps:
        return f"budget {info.budget_env_steps} env steps, the sweep asks for {opts.env_steps}"
    wanted = opts.preset_for(method)
    if wanted is not None and info.preset is not None and info.preset != wanted:
        return f"preset {info.preset!r}, the sweep asks for {wanted!r}"
    return None


def read_lock(log_dir: Path) -> Any:
    """The contents of ``log_dir``'s lock file (written by the running job), or None when it has none."""
    try:
        return json.loads((log_dir / LOCK_FILE).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def lock_holder(log_dir: Path) -> str | None:
    """A description of the job that holds ``log_dir``'s lock, or None when there is none or it is stale."""
    lock, data = log_dir / LOCK_FILE, read_lock(log_dir)
    if data is None:
        return None
    if data.get("host") == socket.gethostname() and data.get("slurm_job_id") is None:
        try:
            os.kill(int(data["pid"]), 0)
        except (ProcessLookupError, KeyError, ValueError, TypeError):
            return None  # the process is gone: stale
        except PermissionError:
            pass
    if data.get("slurm_job_id") and shutil.which("squeue"):
        try:
            state = subprocess.run(
                ["squeue", "-h", "-j", str(data["slurm_job_id"]), "-o", "%T"],
                capture_output=True,
                text=True,
                timeout=30,
            ).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            state = "unknown"
        if not state:
            return None  # SLURM no longer knows the job: stale
    where = f"slurm job {data['slurm_job_id']}" if data.get("slurm_job_id") else f"pid {data.get('pid')}"
    return f"{where} on {data.get('host')} since {data.get('start')} (delete {lock} if it is not running)"


def move_aside(run_dir: Path, log_dir: Path) -> Path:
    """Move an unfinished run directory under its job's sweep folder ``log_dir``; return where it went.

    Its ``run.json`` is renamed ``run.json.unfinished`` so that tools searching the results root for run
    directories do not count the old attempt next to the new one.
    """
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
    target = log_dir / f"unfinished-{stamp}"
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.move(str(run_dir), str(target))
    if (target / RUN_FILE).exists():
        (target / RUN_FILE).rename(target / f"{RUN_FILE}.unfinished")
    return target
