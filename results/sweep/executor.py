"""Running the sweep's jobs through submitit: locally or on SLURM, at most so many at once, waiting for them all."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import textwrap
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import submitit

from results.sweep.job import run_job, tail
from results.sweep.plan import Job
from results.sweep.status import LOG_FILE, move_aside, read_lock, run_status

REPO_ROOT = Path(__file__).resolve().parents[2]  # the jobs' working directory
LOCAL_TIMEOUT_MIN = 30 * 24 * 60  # submitit's local default is 2 minutes; local runs should never time out
SLURM_TIMEOUT_MIN = 48 * 60


@dataclass(frozen=True)
class ClusterOptions:
    """Where the jobs run and with what resources."""

    cluster: str = "local"  # local | slurm
    parallel: int | None = None  # jobs at once; default 1 locally, unlimited on slurm
    partition: str | None = None
    gpus_per_job: int | None = None  # slurm: GPUs per job; local: 0 = CPU jobs, >= 1 = GPU jobs, None = detect
    cpus_per_job: int | None = None
    time_min: int | None = None
    mem_gb: float | None = None
    slurm_extra: tuple[tuple[str, str], ...] = ()  # extra sbatch options (key, value)

    @property
    def max_running(self) -> int:
        """How many jobs are in flight at once; 0 = no limit."""
        if self.parallel is not None:
            return self.parallel
        return 1 if self.cluster == "local" else 0


def executor_parameters(cluster: ClusterOptions, name: str) -> dict[str, Any]:
    """``update_parameters`` kwargs for ``submitit.AutoExecutor`` (slurm) or ``submitit.LocalExecutor`` (local).

    Locally only the timeout matters (submitit's default would stop a job after 2 minutes); GPUs are shared as the
    sweep's own environment sees them.
    """
    if cluster.cluster == "local":
        return {"timeout_min": cluster.time_min or LOCAL_TIMEOUT_MIN}
    if cluster.cluster != "slurm":
        raise ValueError(f"cluster must be 'local' or 'slurm', got {cluster.cluster!r}")
    params: dict[str, Any] = {
        "name": name,
        "timeout_min": cluster.time_min or SLURM_TIMEOUT_MIN,
        "nodes": 1,
        "tasks_per_node": 1,
        "slurm_partition": cluster.partition,
        "gpus_per_node": cluster.gpus_per_job,
        "cpus_per_task": cluster.cpus_per_job,
        "mem_gb": cluster.mem_gb,
    }
    if cluster.slurm_extra:
        params["slurm_additional_parameters"] = dict(cluster.slurm_extra)
    return {key: value for key, value in params.items() if value is not None}


def make_executor(cluster: ClusterOptions, folder: Path, name: str):
    """A submitit executor for one job whose own files go to ``folder``."""
    if cluster.cluster == "local":
        executor = submitit.LocalExecutor(folder=folder)
    else:
        executor = submitit.AutoExecutor(folder=folder, cluster=cluster.cluster)
    executor.update_parameters(**executor_parameters(cluster, name))
    return executor


def visible_gpus() -> int:
    """How many GPUs this machine shows the sweep: ``nvidia-smi -L`` within ``CUDA_VISIBLE_DEVICES`` (0 without
    nvidia-smi, or when ``CUDA_VISIBLE_DEVICES`` hides them all)."""
    visible = os.environ.get("CUDA_VISIBLE_DEVICES")
    if visible is not None and visible.strip() in ("", "-1"):
        return 0
    smi = shutil.which("nvidia-smi")
    if smi is None:
        return 0
    try:
        listed = subprocess.run([smi, "-L"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return 0
    count = sum(line.startswith("GPU ") for line in listed.stdout.splitlines()) if listed.returncode == 0 else 0
    if visible is not None:
        count = min(count, len([part for part in visible.split(",") if part.strip()]))
    return count


def job_has_gpu(cluster: ClusterOptions) -> tuple[bool, str]:
    """Whether every job gets a GPU, and why: on slurm only with ``--gpus-per-job >= 1``; locally as
    ``--gpus-per-job`` says, else when this machine shows one (``visible_gpus``)."""
    if cluster.gpus_per_job is not None:
        return cluster.gpus_per_job >= 1, f"--gpus-per-job {cluster.gpus_per_job}"
    if cluster.cluster == "slurm":
        return False, "slurm jobs get GPUs only with --gpus-per-job"
    found = visible_gpus()
    return found > 0, f"no --gpus-per-job; {found} GPU(s) visible here (nvidia-smi within CUDA_VISIBLE_DEVICES)"


def job_env(cluster: ClusterOptions) -> dict[str, str | None]:
    """Environment fixes for the job's command: locally, submitit hides every GPU (CUDA_VISIBLE_DEVICES='') unless
    told otherwise, so the command gets the sweep's own CUDA_VISIBLE_DEVICES back (unset if the sweep had none);
    local CPU jobs (``--gpus-per-job 0``) keep every GPU hidden."""
    if cluster.cluster == "local":
        if cluster.gpus_per_job == 0:
            return {"CUDA_VISIBLE_DEVICES": ""}
        return {"CUDA_VISIBLE_DEVICES": os.environ.get("CUDA_VISIBLE_DEVICES")}
    return {}


@dataclass
class Outcome:
    """What happened to the jobs of one sweep."""

    done: list[Job] = field(default_factory=list)
    skipped: list[Job] = field(default_factory=list)
    failed: list[tuple[Job, str]] = field(default_factory=list)
    left: list[Job] = field(default_factory=list)  # unfinished, running elsewhere or in conflict

    @property
    def exit_code(self) -> int:
        return 1 if self.failed else 2 if self.left else 0

    def fail(self, job: Job, reason: str) -> None:
        self.failed.append((job, reason))
        print(f"FAILED {job.label}: {reason}", flush=True)


def _check_finished(job: Job, submitted: Any) -> str | None:
    """None when the job succeeded and left a finished run directory, else why not (with the logs to read)."""
    logs = f"log {job.log_dir / LOG_FILE}"
    try:
        error = submitted.exception()
    except Exception as exc:  # the job never completed
        error = exc
    if error is not None:
        lines = [line.strip() for line in str(error).splitlines() if line.strip()]
        ours = next((line.split("JobFailed: ", 1)[1] for line in lines if "JobFailed: " in line), None)
        if ours is None:  # failed outside the command (e.g. in submitit itself): its own log has the traceback
            ours = f"{type(error).__name__}: {lines[-1] if lines else ''}"
            logs += f", submitit log {submitted.paths.stderr}"
        return f"{ours}; {logs}"
    if run_status(job.run_dir) != "finished":
        return f"the command exited 0 but {job.run_dir} is not a finished run; {logs}"
    return None


def execute(jobs: Sequence[Job], cluster: ClusterOptions, poll_s: float = 1.0) -> Outcome:
    """Submit the jobs that need running, at most ``cluster.max_running`` at once, and wait for all of them."""
    outcome = Outcome()
    pending: list[Job] = []
    for job in jobs:
        if job.action == "skip":
            print(f"skip {job.label}: finished ({job.run_dir})")
            outcome.skipped.append(job)
        elif job.action in ("conflict", "leave", "running"):
            print(f"leave {job.label}: {job.status}, {job.note} ({job.run_dir})")
            outcome.left.append(job)
        else:
            pending.append(job)
    env_overrides = job_env(cluster)
    limit = cluster.max_running
    running: dict[int, tuple[Job, Any]] = {}
    try:
        while pending or running:
            while pending and (limit == 0 or len(running) < limit):
                job = pending.pop(0)
                if job.action == "restart" and job.run_dir.exists():
                    print(f"moved unfinished {job.run_dir} to {move_aside(job.run_dir, job.log_dir)}")
                log = job.log_dir / LOG_FILE
                try:
                    executor = make_executor(cluster, job.log_dir / "submitit", job.name)
                    submitted = executor.submit(run_job, job.command, str(log), str(REPO_ROOT), env_overrides)
                except Exception as error:  # e.g. sbatch refused the parameters: report it, go on with the rest
                    outcome.fail(job, f"not submitted: {type(error).__name__}: {error}")
                    continue
                running[id(job)] = (job, submitted)
                note = f" ({job.note})" if job.note else ""
                print(f"{job.action} {job.label}{note}: job {submitted.job_id}, log {log}", flush=True)
            finished = [key for key, (_, submitted) in running.items() if submitted.done()]
            for key in finished:
                job, submitted = running.pop(key)
                reason = _check_finished(job, submitted)
                if reason is None:
                    outcome.done.append(job)
                    print(f"done {job.label}", flush=True)
                else:
                    outcome.fail(job, reason)
                    print(textwrap.indent(tail(job.log_dir / LOG_FILE, 10), "    | "), end="", flush=True)
            if not finished and (pending or running):
                time.sleep(poll_s)
    except KeyboardInterrupt:
        if cluster.cluster == "local":
            print(f"interrupted: stopping {len(running)} running job(s); {len(pending)} not submitted", flush=True)
            for job, submitted in running.values():
                stop_local(job, submitted)
            deadline = time.time() + 60
            while time.time() < deadline and not all(submitted.done() for _, submitted in running.values()):
                time.sleep(0.5)
            for job, _ in running.values():
                outcome.failed.append((job, f"stopped by the interrupt; log {job.log_dir / LOG_FILE}"))
        else:
            print(
                f"interrupted: {len(running)} submitted job(s) keep running on {cluster.cluster}; "
                f"{len(pending)} not submitted; run the sweep again to see where they are",
                flush=True,
            )
            for job, submitted in running.values():
                job.note = f"submitted as job {submitted.job_id}, not waited for"
                outcome.left.append(job)
        for job in pending:
            job.note = "not submitted (interrupted)"
        outcome.left.extend(pending)
    return outcome


def stop_local(job: Job, submitted: Any) -> None:
    """Stop a local job: SIGTERM to the method's command (named in the job's lock file), then submitit's cancel.

    submitit's own cancel alone is not enough: it sends SIGINT to the job's controller, which ignores it when the
    sweep was started in the background, and the job process ignores SIGTERM.
    """
    try:
        os.kill(int(read_lock(job.log_dir)["command_pid"]), signal.SIGTERM)
    except (OSError, KeyError, ValueError, TypeError):
        pass  # not started yet, or already gone
    submitted.cancel(check=False)


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def interrupt_on_sigterm() -> None:
    """Make SIGTERM stop the sweep as Ctrl-C does: local jobs are cancelled, not orphaned."""
    signal.signal(signal.SIGTERM, _interrupt)
