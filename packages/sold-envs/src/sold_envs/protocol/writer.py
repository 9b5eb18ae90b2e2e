"""Writing run directories: ``run.json`` atomically, JSON lines appended and flushed one record each."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import tempfile
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from sold_envs.protocol.schema import (
    EPISODES_FILE,
    EVALS_FILE,
    RUN_FILE,
    EpisodeRecord,
    EvalRecord,
    RunInfo,
    to_json,
    validate_episode,
    validate_eval,
    validate_run_info,
)


def config_sha256(config: dict[str, Any]) -> str:
    """A stable hash of a resolved config (keys sorted), for ``run.json``."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def run_dir_for(root: str | Path, method: str, env_id: str, seed: int) -> Path:
    """The default run directory: ``<root>/<method>/<env id, path-safe>/seed<k>``."""
    return Path(root) / method / env_id.replace("/", "-") / f"seed{seed}"


def relative_path(path: str | Path, base: str | Path | None = None) -> str:
    """``path`` relative to ``base`` (default: the working directory) when it lies below it, else as given.

    For paths written into results files, so that run folders and summaries do not carry one machine's
    absolute paths.
    """
    base = Path.cwd() if base is None else Path(base)
    try:
        return str(Path(path).resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)


def git_sha(path: str | Path) -> str | None:
    """The commit checked out in the git work tree holding ``path`` (``+dirty`` with local changes), or None."""
    folder = Path(path).resolve()
    folder = folder if folder.is_dir() else folder.parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=folder, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=folder,
                               capture_output=True, text=True, check=True)  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    return sha.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def cpu_description() -> str:
    """``'cpu (<model name>, <n> cores)'`` for ``run.json``'s ``device`` (the model from /proc/cpuinfo)."""
    model = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = f"{os.cpu_count()} cores"
    return f"cpu ({model}, {cores})" if model else f"cpu ({cores})"


def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


class RunWriter:
    """Appends records to a run directory; every record is validated before it is written.

    Each record is one ``write`` of one full line to a file opened in append mode, then flushed, so
    workers in several processes can share a run and a killed run loses at most the line in flight.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)

    def write_run_info(self, info: RunInfo) -> None:
        validate_run_info(info, str(self.path / RUN_FILE))
        self._atomic_write(self.path / RUN_FILE, json.dumps(to_json(info), indent=2, default=str))

    def finish(self, end_time: str | None = None) -> None:
        """Stamp ``end_time`` into ``run.json``."""
        from sold_envs.protocol.schema import read_run

        info = read_run(self.path).info
        self.write_run_info(replace(info, end_time=end_time or now()))

    def episode(self, record: EpisodeRecord) -> None:
        validate_episode(record, f"{self.path / EPISODES_FILE} (new record)")
        self._append(self.path / EPISODES_FILE, to_json(record))

    def eval(self, record: EvalRecord) -> None:
        validate_eval(record, f"{self.path / EVALS_FILE} (new record)")
        self._append(self.path / EVALS_FILE, to_json(record))

    @staticmethod
    def _append(path: Path, data: dict[str, Any]) -> None:
        line = json.dumps(data, separators=(",", ":")) + "\n"
        with open(path, "a") as f:
            f.write(line)
            f.flush()

    @staticmethod
    def _atomic_write(path: Path, text: str) -> None:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
