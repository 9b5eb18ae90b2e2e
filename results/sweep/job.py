"""The sweep's job itself: what runs inside a submitit job (locally or on a SLURM node).

``run_job`` is the function the sweep submits; submitit pickles it by reference (module and name), so it stays a
top-level function of a module the job process can import (the sweep puts this checkout on ``PYTHONPATH``).
"""

from __future__ import annotations

import json
import os
import shlex
import socket
import subprocess
from collections.abc import MutableMapping
from datetime import datetime, timezone
from pathlib import Path

from results.sweep.status import LOCK_FILE

TAIL_LINES = 30


class JobFailed(RuntimeError):
    """A method's command exited non-zero; the message carries the tail of its log."""


def tail(path: Path, lines: int = TAIL_LINES) -> str:
    """The last ``lines`` lines of a text file ('' if it does not exist)."""
    try:
        with open(path, errors="replace") as f:
            return "".join(f.readlines()[-lines:])
    except OSError:
        return ""


def make_importable(env: MutableMapping[str, str], checkout: str) -> None:
    """Put ``checkout`` first on the ``PYTHONPATH`` of ``env`` and render headless (MUJOCO_GL=egl) unless set."""
    env["PYTHONPATH"] = os.pathsep.join(p for p in (checkout, env.get("PYTHONPATH")) if p)
    env.setdefault("MUJOCO_GL", "egl")


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def run_job(command: list[str], log_path: str, cwd: str, env_overrides: dict[str, str | None]) -> int:
    """Run one method command in a subprocess, its output appended to ``log_path``; raise ``JobFailed`` on failure.

    ``env_overrides`` sets (or, for None, removes) variables of the child's environment. While it runs, a lock
    file next to the log names this process, so a second sweep does not start the same run.
    """
    log = Path(log_path)
    log.parent.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    for key, value in env_overrides.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    make_importable(env, cwd)
    lock = log.parent / LOCK_FILE
    start = _now()
    holder = {"host": socket.gethostname(), "pid": os.getpid(), "slurm_job_id": os.environ.get("SLURM_JOB_ID"),
              "start": start}  # fmt: skip
    lock.write_text(json.dumps(holder))
    try:
        with open(log, "a") as out:
            out.write(f"=== {start} on {socket.gethostname()} in {cwd}\n=== {shlex.join(command)}\n")
            out.flush()
            process = subprocess.Popen(command, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT)
            lock.write_text(json.dumps({**holder, "command_pid": process.pid}))  # lets the sweep stop the command
            try:
                code = process.wait()
            except BaseException:  # interrupted or timed out: do not leave the command running
                process.terminate()
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    process.kill()
                raise
            out.write(f"=== exit {code} at {_now()}\n")
    finally:
        lock.unlink(missing_ok=True)
    if code != 0:
        raise JobFailed(f"exit {code}: {shlex.join(command)}\n--- last lines of {log}:\n{tail(log)}")
    return code
