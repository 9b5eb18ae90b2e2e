"""Opt-in: the real TD-MPC2 trainer through our launcher for ~300 steps (baselines.md §3.5.3).

Skipped unless ``TDMPC2_DIR`` points at a clone of nicklashansen/tdmpc2 at ``UPSTREAM_COMMIT`` and CUDA
is available (upstream's train.py asserts it), with baselines/tdmpc2/requirements.txt installed. Planning
and batch settings are cut down (a smoke run, never a result); ``--seed-steps 100`` leaves 200 steps
with updates. Run by hand: ``TDMPC2_DIR=~/tdmpc2 pytest -q tests/baselines/test_tdmpc2_integration.py``.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.tdmpc2 import upstream_commit
from sold_envs.protocol import read_run

REPO = Path(__file__).resolve().parents[2]
CLONE = os.environ.get("TDMPC2_DIR")


def _cuda() -> bool:
    try:
        import torch
    except ImportError:
        return False
    return torch.cuda.is_available()


pytestmark = pytest.mark.skipif(
    not CLONE or not Path(CLONE).is_dir() or not _cuda(), reason="needs TDMPC2_DIR (a clone) and a CUDA GPU"
)

SMOKE = [
    "iterations=2", "num_samples=64", "num_elites=8", "num_pi_trajs=8", "batch_size=32",
    "compile=false", "save_video=false", "save_agent=false", "enable_wandb=false",
]  # fmt: skip


def test_real_trainer_writes_a_valid_run(tmp_path):
    out = tmp_path / "run"
    command = [
        sys.executable, "-m", "baselines.tdmpc2.launch", "--tdmpc2-dir", CLONE, "--out", str(out),
        "--preset", "smoke", "--seed-steps", "100", "--env-kwargs", '{"fast_render": true}',
        "task=ours-SOLD/ReachSpecific-v0", "obs=rgb", "model_size=5", "seed=0", "steps=300",
        "eval_freq=100", "eval_episodes=2", *SMOKE,
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(REPO), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "Training completed successfully" in done.stdout
    run = read_run(out)
    assert run.info.method == "tdmpc2" and run.info.method_version == upstream_commit()
    assert run.info.end_time is not None and run.info.budget_env_steps == 600
    assert [e.env_steps for e in run.episodes] == [50 * k for k in range(1, 13)]  # 12 episodes of 25 steps
    assert [e.env_steps for e in run.evals] == [0, 200, 400, 600]
    assert all(e.n_episodes == 2 for e in run.evals)
    assert run.info.preset == "smoke" and run.info.config["model_size"] == 5
    # saved without wandb (save_agent=false, enable_wandb=false): the newest 2 evaluations and the end
    assert [e.checkpoint for e in run.evals][-2:] == ["checkpoints/env_steps_400.pt", "checkpoints/env_steps_600.pt"]
    kept = sorted(p.name for p in (out / "checkpoints").iterdir())
    assert kept == ["env_steps_400.pt", "env_steps_600.pt", "final.pt"]
    mirrored = (out / "tdmpc2_log.jsonl").read_text()
    assert '"category":"train"' in mirrored and '"category":"eval"' in mirrored
