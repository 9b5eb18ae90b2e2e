"""Finding and checking a user's clone of the official TD-MPC2 repository (baselines.md §3.3, §3.4)."""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

from baselines.tdmpc2 import UPSTREAM_REPO, upstream_commit

_SHA = re.compile(r"[0-9a-f]{40}")


class CloneError(SystemExit):
    """The clone is missing, incomplete or at the wrong commit; the message says what to do."""


@dataclass(frozen=True)
class Clone:
    root: Path  # the git work tree
    code_dir: Path  # the folder with train.py (``<root>/tdmpc2`` upstream); goes on sys.path
    commit: str

    @property
    def train_script(self) -> Path:
        return self.code_dir / "train.py"


def _read_ref(git_dir: Path, ref: str) -> str | None:
    path = git_dir / ref
    if path.is_file():
        return path.read_text().strip()
    packed = git_dir / "packed-refs"
    if packed.is_file():
        for line in packed.read_text().splitlines():
            sha, _, name = line.partition(" ")
            if name.strip() == ref:
                return sha
    return None


def head_commit(root: Path) -> str | None:
    """The commit checked out in ``root``: read from ``.git`` directly, else ``git rev-parse HEAD``."""
    git_dir = root / ".git"
    sha = None
    if (git_dir / "HEAD").is_file():
        head = (git_dir / "HEAD").read_text().strip()
        sha = _read_ref(git_dir, head[len("ref:") :].strip()) if head.startswith("ref:") else head
    if sha is None and git_dir.exists():  # a worktree or submodule (.git is a file): ask git
        try:
            result = subprocess.run(
                ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
            )
            sha = result.stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return None
    return sha if sha and _SHA.fullmatch(sha) else None


def find_clone(path: str | Path, expected: str | None = None, allow_other_commit: bool = False) -> Clone:
    """Locate train.py and the git root under ``path`` and check the commit against ``UPSTREAM_COMMIT``."""
    expected = expected or upstream_commit()
    given = Path(path).expanduser().resolve()
    code_dir = next((d for d in (given / "tdmpc2", given) if (d / "train.py").is_file()), None)
    if code_dir is None:
        raise CloneError(
            f"{given} is not a TD-MPC2 clone: no tdmpc2/train.py in it. Clone it with\n"
            f"  git clone {UPSTREAM_REPO} && git -C tdmpc2 checkout {expected}"
        )
    root = next((d for d in (code_dir, code_dir.parent) if (d / ".git").exists()), None)
    commit = head_commit(root) if root is not None else None
    if commit is None and not allow_other_commit:
        raise CloneError(
            f"cannot tell which commit {given} is at (no readable .git). Clone it with git, or pass "
            "--allow-other-commit to run anyway."
        )
    if commit is not None and commit != expected and not allow_other_commit:
        raise CloneError(
            f"the TD-MPC2 clone {root} is at commit {commit}, but this adapter is pinned to {expected} "
            f"(baselines/tdmpc2/UPSTREAM_COMMIT). Run\n  git -C {root} checkout {expected}\n"
            "or pass --allow-other-commit to run anyway (run.json then records the other commit)."
        )
    return Clone(root=root or code_dir, code_dir=code_dir, commit=commit or "unknown")
