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

from results.sweep.commands import BOUNDS, EXTENDABLE, RESUMABLE, SweepOptions, tier_of_preset
from sold_envs.protocol import SchemaError, read_run
from sold_envs.protocol.schema import RUN_FILE

SWEEP_DIR = "_sweep"  # under the results root; not a method, so run discovery should skip it
LOG_FILE, LOCK_FILE = "command.log", "job.json"  # in ROOT/_sweep/<job>/


def job_name(method: str, env_id: str, seed: int) -> str:
    """The job's folder name under ``ROOT/_sweep`` (also its submitit and SLURM name)."""
    return f"{method}__{env_id.replace('/', '-')}__seed{seed}"


def run_status(run_dir: Path) -> str:
    """``'finished'``, ``'unfinished'`` (exists with files, no validated ``end_time``) or ``'new'``."""
    if not run_dir.is_dir() or not any(run_dir.iterdir()):
        return "new"
    try:
        return "finished" if read_run(run_dir).info.end_time is not None else "unfinished"
    except SchemaError:
        return "unfinished"


def recorded_info(run_dir: Path) -> dict[str, Any]:
    """The run's ``run.json`` as plain JSON ({} when it has none or it does not parse).

    Not ``read_run``: an unfinished run's other files may end mid-line, which ``read_run`` refuses.
    """
    try:
        info = json.loads((run_dir / RUN_FILE).read_text())
    except (OSError, json.JSONDecodeError):
        return {}
    return info if isinstance(info, dict) else {}


def recorded_budget(run_dir: Path) -> int | None:
    """``budget_env_steps`` as the run's ``run.json`` records it, or None when it records none."""
    budget = recorded_info(run_dir).get("budget_env_steps")
    return budget if isinstance(budget, int) and not isinstance(budget, bool) else None


def tier_mismatch(preset: object, wanted: str | None) -> str | None:
    """Why a run recorded with ``preset`` is not of the planned tier ``wanted``, or None (also when either is
    unknown); the preset is read as its tier (``tier_of_preset``)."""
    if not isinstance(preset, str) or wanted is None or tier_of_preset(preset) == wanted:
        return None
    tier = tier_of_preset(preset)
    shown = repr(preset) if tier == preset else f"{preset!r} (tier {tier})"
    return f"preset {shown} recorded, the sweep asks for tier {wanted!r}"


def resume_check(method: str, run_dir: Path, opts: SweepOptions) -> tuple[bool, str]:
    """Whether an unfinished run of ``method`` can be continued in place to the sweep's budget, and why (not).

    A resume keeps the run's tier and never shrinks its budget; it raises the budget only for the methods that
    can (``EXTENDABLE``: sold-agent's ``--resume`` with a larger ``--steps`` updates ``run.json``). The recorded
    preset is read as its tier (``tier_of_preset``: a SOLD run's "debug" is tier smoke).
    """
    if method in BOUNDS:
        return True, "replayed from scratch"  # results.bounds clears its own unfinished files
    if method not in RESUMABLE:
        return False, f"{method} cannot resume a run"
    if not (run_dir / "checkpoints" / "latest.pt").exists():
        return False, "no checkpoints/latest.pt to resume from"
    mismatch = tier_mismatch(recorded_info(run_dir).get("preset"), opts.tier_for(method))
    if mismatch:
        return False, f"{mismatch}; a resume keeps the tier"
    recorded, planned = recorded_budget(run_dir), opts.env_steps
    if recorded is None:
        return False, f"its {RUN_FILE} records no budget_env_steps to compare with the planned budget"
    if planned is None or planned == recorded:
        return True, f"to its recorded budget of {recorded} env steps"
    if planned < recorded:
        return False, (
            f"run.json records a budget of {recorded} env steps, more than the planned {planned}; a resume never "
            f"shrinks a budget (--env-steps {recorded} finishes it)"
        )
    if method not in EXTENDABLE:
        return False, f"run.json records a budget of {recorded} env steps; {method} cannot extend it to {planned}"
    return True, f"budget raised from the recorded {recorded} to {planned} env steps (run.json follows)"


def conflict(method: str, run_dir: Path, opts: SweepOptions) -> str | None:
    """Why a finished run does not belong to this sweep (method, budget, tier, episodes), or None."""
    info = read_run(run_dir).info
    if info.method != method:
        return f"run.json says method {info.method!r}"
    if method in BOUNDS:
        if info.eval_protocol.n_episodes != opts.episodes:
            return f"{info.eval_protocol.n_episodes} episodes, the sweep asks for {opts.episodes}"
        return None
    if opts.env_steps is not None and info.budget_env_steps != opts.env_steps:
        return f"budget {info.budget_env_steps} env steps, the sweep asks for {opts.env_steps}"
    return tier_mismatch(info.preset, opts.tier_for(method))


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
