"""results.sweep: a tiny local sweep through submitit, skipping finished runs, resuming unfinished ones, dry runs
and the SLURM parameters (built, never submitted)."""

from __future__ import annotations

import json
import os
import shutil
import socket
import sys
from pathlib import Path

import pytest

from results import sweep
from results.sweep_commands import SweepOptions, action_repeat_for, tdmpc2_task
from results.sweep_executor import SLURM_TIMEOUT_MIN, ClusterOptions, executor_parameters, make_executor
from results.sweep_job import JobFailed, run_job
from results.sweep_plan import plan
from results.sweep_status import LOCK_FILE, LOG_FILE, SWEEP_DIR, job_name, move_aside
from sold_envs.protocol import EvalProtocol, RunInfo, RunWriter, read_run, run_dir_for

TASKS = ("SOLD/ReachSpecific-v0", "SOLD/ReachDistinct-v0")
FAST = json.dumps({"fast_render": True})


def tiny_args(root: Path, *extra: str) -> list[str]:
    return ["--methods", "random", "--tasks", ",".join(TASKS), "--seeds", "0,1", "--episodes", "2", "--out",
            str(root), "--parallel", "2", "--poll-s", "0.2", *extra, "--", "--env-kwargs", FAST]  # fmt: skip


def run_dirs(root: Path) -> list[Path]:
    return [run_dir_for(root, "random", env_id, seed) for env_id in TASKS for seed in (0, 1)]


def stamps(root: Path) -> dict[str, int]:
    """mtimes of every file under root (run dirs and the sweep's job folders)."""
    return {str(p): p.stat().st_mtime_ns for p in root.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def swept(tmp_path_factory) -> tuple[Path, int]:
    """One tiny local sweep: random policy, 2 tasks x 2 seeds x 2 episodes, 2 jobs at a time."""
    root = tmp_path_factory.mktemp("sweep")
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("PYTHONPATH", raising=False)  # main() extends it; restored afterwards
        code = sweep.main(tiny_args(root))
    return root, code


def rerun(root: Path, capsys, monkeypatch, *extra: str) -> tuple[int, str]:
    monkeypatch.delenv("PYTHONPATH", raising=False)
    capsys.readouterr()
    code = sweep.main(tiny_args(root, *extra))
    return code, capsys.readouterr().out


def test_tiny_local_sweep_writes_finished_runs(swept):
    root, code = swept
    assert code == 0
    for run_dir in run_dirs(root):
        run = read_run(run_dir)
        assert run.info.end_time is not None and run.info.method == "random"
        assert len(run.evals) == 1 and run.evals[0].n_episodes == 2
        assert run.info.config["env_kwargs"] == {"fast_render": True}
        log = root / SWEEP_DIR / job_name("random", run.info.env_id, run.info.seed) / LOG_FILE
        assert "=== exit 0" in log.read_text()


def test_second_sweep_skips_everything(swept, tmp_path, capsys, monkeypatch):
    root = tmp_path / "copy"
    shutil.copytree(swept[0], root)
    before = stamps(root)
    code, out = rerun(root, capsys, monkeypatch)
    assert code == 0
    assert "sweep: 0 done, 4 skipped (finished), 0 failed, 0 left alone" in out
    assert stamps(root) == before  # nothing re-ran: no file written, no new submitit job


def test_unfinished_run_is_detected_and_replayed(swept, tmp_path, capsys, monkeypatch):
    root = tmp_path / "copy"
    shutil.copytree(swept[0], root)
    target = run_dirs(root)[1]
    info = json.loads((target / "run.json").read_text())
    info["end_time"] = None
    (target / "run.json").write_text(json.dumps(info))
    jobs = plan(["random"], TASKS, [0, 1], root, SweepOptions(episodes=2))
    assert [(j.run_dir, j.status, j.action) for j in jobs if j.status != "finished"] == [
        (target, "unfinished", "resume")
    ]
    code, out = rerun(root, capsys, monkeypatch)
    assert code == 0 and "sweep: 1 done, 3 skipped (finished)" in out
    assert read_run(target).info.end_time is not None


def _unfinished(root: Path, method: str, env_id: str = TASKS[0], seed: int = 0) -> Path:
    """A run directory with run.json but no end_time, as a killed run leaves it."""
    run_dir = run_dir_for(root, method, env_id, seed)
    RunWriter(run_dir).write_run_info(
        RunInfo(
            method=method,
            method_version="0",
            env_id=env_id,
            seed=seed,
            action_repeat=2,
            episode_length=25,
            observation_shape=[64, 64, 3],
            budget_env_steps=1000,
            config={},
            config_sha256="x",
            sold_envs_version="0",
            eval_protocol=EvalProtocol(),
        )
    )
    return run_dir


def test_unfinished_training_runs_resume_or_wait_for_restart(tmp_path):
    opts = SweepOptions(env_steps=1000, preset="small")
    sold_dir = _unfinished(tmp_path, "sold")
    (sold_dir / "checkpoints").mkdir()
    (sold_dir / "checkpoints" / "latest.pt").write_bytes(b"")
    _unfinished(tmp_path, "dreamerv3-sheeprl")
    jobs = {j.method: j for j in plan(["sold", "dreamerv3-sheeprl"], TASKS[:1], [0], tmp_path, opts)}
    assert jobs["sold"].action == "resume" and jobs["sold"].command[-1] == "--resume"
    assert jobs["dreamerv3-sheeprl"].action == "leave"
    again = plan(["dreamerv3-sheeprl"], TASKS[:1], [0], tmp_path, opts, restart_unfinished=True)
    assert again[0].action == "restart"
    moved = move_aside(again[0].run_dir, again[0].log_dir)
    assert not again[0].run_dir.exists() and (moved / "run.json.unfinished").exists()
    assert plan(["dreamerv3-sheeprl"], TASKS[:1], [0], tmp_path, opts)[0].action == "run"


def test_finished_run_with_another_budget_is_a_conflict(swept):
    jobs = plan(["random"], TASKS, [0], swept[0], SweepOptions(episodes=100))
    assert {j.action for j in jobs} == {"conflict"} and "100" in jobs[0].note


def test_a_running_job_is_not_started_twice(tmp_path):
    log_dir = tmp_path / SWEEP_DIR / job_name("random", TASKS[0], 0)
    log_dir.mkdir(parents=True)
    lock = {"host": socket.gethostname(), "pid": os.getpid(), "slurm_job_id": None, "start": "now"}
    (log_dir / LOCK_FILE).write_text(json.dumps(lock))
    assert plan(["random"], TASKS[:1], [0], tmp_path, SweepOptions())[0].action == "running"
    (log_dir / LOCK_FILE).write_text(json.dumps({**lock, "pid": 2**22 + 12345}))  # no such process: stale
    assert plan(["random"], TASKS[:1], [0], tmp_path, SweepOptions())[0].action == "run"


def test_failed_job_is_reported_with_its_log(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("PYTHONPATH", raising=False)
    args = ["--methods", "random", "--tasks", TASKS[0], "--seeds", "0", "--episodes", "1", "--out", str(tmp_path),
            "--poll-s", "0.2", "--", "--no-such-flag"]  # fmt: skip
    assert sweep.main(args) == 1
    out = capsys.readouterr().out
    log = tmp_path / SWEEP_DIR / job_name("random", TASKS[0], 0) / LOG_FILE
    assert "1 failed" in out and f"log {log}" in out and "unrecognized arguments: --no-such-flag" in out


def test_run_job_raises_with_the_log_tail_and_sets_the_env(tmp_path):
    log = tmp_path / "job" / "command.log"
    script = "import os, sys; print('cuda', os.environ.get('CUDA_VISIBLE_DEVICES')); print('boom'); sys.exit(3)"
    with pytest.raises(JobFailed, match=r"(?s)exit 3.*boom"):
        run_job([sys.executable, "-c", script], str(log), str(tmp_path), {"CUDA_VISIBLE_DEVICES": None})
    assert "cuda None" in log.read_text()
    assert not (log.parent / LOCK_FILE).exists()


def test_dry_run_lists_the_commands_and_submits_nothing(tmp_path, capsys):
    root = tmp_path / "out"
    args = ["--methods", "sold,sold-wo-oce,dreamerv3-sheeprl,tdmpc2,scripted-oracle", "--tasks", TASKS[0],
            "--seeds", "0,2", "--env-steps", "1000", "--out", str(root), "--preset", "small",
            "--tdmpc2-dir", str(tmp_path / "clone"), "--dry-run"]  # fmt: skip
    assert sweep.main(args) == 0
    out = capsys.readouterr().out
    assert not root.exists()
    sold_dir = run_dir_for(root, "sold", TASKS[0], 2)
    assert f"-m sold_agent train --env {TASKS[0]} --preset small --steps 500 --seed 2 --out {sold_dir}" in out
    assert "--autoencoder cnn" in out
    assert f"-m baselines.dreamerv3.train --out {run_dir_for(root, 'dreamerv3-sheeprl', TASKS[0], 0)}" in out
    assert "--env-steps 1000 --preset 12m" in out
    tdmpc2 = f"task={tdmpc2_task(TASKS[0])} obs=rgb model_size=5 seed=0 steps=500 eval_freq=1500 eval_episodes=5"
    assert f"{tdmpc2} enable_wandb=false" in out  # the protocol's 3,000 env steps at repeat 2, 5 episodes
    assert "-m results.bounds --policy scripted" in out
    assert "dry run: 10 jobs (10 run); nothing submitted" in out


def test_budget_must_be_whole_agent_steps(tmp_path, monkeypatch):
    monkeypatch.setattr("gymnasium.make", lambda *a, **k: pytest.fail("the repeat is read without making the env"))
    assert action_repeat_for(TASKS[0]) == 2
    with pytest.raises(ValueError, match="multiple"):
        plan(["sold"], TASKS[:1], [0], tmp_path, SweepOptions(env_steps=1001))


def test_local_executor_parameters():
    params = executor_parameters(ClusterOptions(), "job")
    assert params["timeout_min"] >= 7 * 24 * 60  # submitit's local default (2 min) would kill training runs
    assert ClusterOptions().max_running == 1 and ClusterOptions(cluster="slurm").max_running == 0


def test_slurm_executor_parameters(tmp_path, monkeypatch):
    import submitit.slurm.slurm

    cluster = ClusterOptions(cluster="slurm", partition="gpu", gpus_per_job=1, cpus_per_job=8, time_min=600,
                             mem_gb=32, slurm_extra=(("account", "proj"),))  # fmt: skip
    assert executor_parameters(cluster, "job1") == {
        "name": "job1", "timeout_min": 600, "nodes": 1, "tasks_per_node": 1, "slurm_partition": "gpu",
        "gpus_per_node": 1, "cpus_per_task": 8, "mem_gb": 32, "slurm_additional_parameters": {"account": "proj"},
    }  # fmt: skip
    # Pretend srun exists so the AutoExecutor builds its SLURM executor; render the sbatch file, submit nothing.
    monkeypatch.setattr(submitit.slurm.slurm.SlurmExecutor, "affinity", classmethod(lambda cls: 2))
    executor = make_executor(cluster, tmp_path, "job1")
    text = executor._executor._make_submission_file_text("true", "uid")
    for line in ("--partition=gpu", "--gpus-per-node=1", "--cpus-per-task=8", "--time=600", "--mem=32GB",
                 "--account=proj", "--job-name=job1"):  # fmt: skip
        assert f"#SBATCH {line}" in text
    default = executor_parameters(ClusterOptions(cluster="slurm"), "j")
    assert default == {"name": "j", "timeout_min": SLURM_TIMEOUT_MIN, "nodes": 1, "tasks_per_node": 1}
