"""CPU-only: what the launcher patches exists in a real TD-MPC2 clone at the pinned commit (baselines.md §3.3).

Reads the clone's source (``patches.missing_patch_points``), imports nothing from it, so neither CUDA
nor upstream's dependencies are needed. Skipped unless ``TDMPC2_DIR`` points at a clone of
nicklashansen/tdmpc2; a clone at another commit than ``UPSTREAM_COMMIT`` fails. Run by hand:
``TDMPC2_DIR=~/tdmpc2 pytest -q tests/baselines/test_tdmpc2_upstream.py``.
"""

import ast
import os
from pathlib import Path

import pytest

from baselines.tdmpc2 import patches, upstream_commit
from baselines.tdmpc2.clone import find_clone

CLONE = os.environ.get("TDMPC2_DIR")

pytestmark = pytest.mark.skipif(
    not CLONE or not Path(CLONE).is_dir(),
    reason="needs TDMPC2_DIR: a clone of nicklashansen/tdmpc2 at baselines/tdmpc2/UPSTREAM_COMMIT",
)


@pytest.fixture(scope="module")
def code_dir() -> Path:
    clone = find_clone(CLONE)  # raises CloneError at any other commit
    assert clone.commit == upstream_commit()
    return clone.code_dir


def test_every_patch_point_exists_at_the_pinned_commit(code_dir):
    assert patches.missing_patch_points(code_dir) == []


def test_the_facts_the_hooks_work_around_still_hold(code_dir):
    """Why the hooks exist: a bare CUDA assert, save_agent dropped without wandb, no max_episode_steps."""
    train = (code_dir / "train.py").read_text()
    assert "assert torch.cuda.is_available()" in train  # launch.require_cuda says it first, plainly
    logger = ast.parse((code_dir / "common" / "logger.py").read_text())
    assigns = {ast.unparse(t) for n in ast.walk(logger) if isinstance(n, ast.Assign) for t in n.targets}
    assert "cfg.save_agent" in assigns  # Logger sets it False without wandb: Session saves the agent itself
    wrapper = ast.parse((code_dir / "envs" / "wrappers" / "tensor.py").read_text())
    names = {n.name for n in ast.walk(wrapper) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
    assert "max_episode_steps" not in names  # patches.patch_tensor_wrapper adds the forwarding property
