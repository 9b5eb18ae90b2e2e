"""results.sweep: a tiny local sweep through submitit, skipping finished runs, resuming unfinished ones (after
comparing budgets and tiers), dry runs with every method's device, budget and tier, per-method extra arguments and
the SLURM parameters (built, never submitted)."""

from __future__ import annotations

import ast
import itertools
import json
import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.dreamerv3.train import parse as dreamer_parse
from baselines.tdmpc2.launch import override_value
from baselines.tdmpc2.launch import parser as tdmpc2_parser
from baselines.tdmpc2.session import resolve_tier
from results.collect import TIER_OF_PRESET
from results.sweep import cli as sweep
from results.sweep.commands import (
    METHODS,
    TIER_ARGS,
    TIERS,
    SweepOptions,
    action_repeat_for,
    parse_extra,
    tdmpc2_task,
    tier_of_preset,
)
from results.sweep.executor import (
    REPO_ROOT,
    SLURM_TIMEOUT_MIN,
    ClusterOptions,
    executor_parameters,
    job_env,
    job_has_gpu,
    make_executor,
    visible_gpus,
)
from results.sweep.job import JobFailed, run_job
from results.sweep.plan import plan
from results.sweep.status import LOCK_FILE, LOG_FILE, SWEEP_DIR, job_name, move_aside
from sold_envs.protocol import EvalProtocol, EvalRecord, RunInfo, RunWriter, read_run, run_dir_for

TASKS = ("SOLD/ReachSpecific-v0", "SOLD/ReachDistinct-v0")
FAST = json.dumps({"fast_render": True})


def tiny_args(root: Path, *extra: str) -> list[str]:
    return ["--methods", "random", "--tasks", ",".join(TASKS), "--seeds", "0,1", "--episodes", "2", "--out",
            str(root), "--parallel", "2", "--poll-s", "0.2", *extra,
            "--extra", f"random=--env-kwargs {shlex.quote(FAST)}"]  # fmt: skip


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


def test_tiny_local_sweep(swept):
    root, code = swept
    assert code == 0
    for run_dir in run_dirs(root):
        run = read_run(run_dir)
        assert run.info.end_time is not None and run.info.method == "random"
        assert len(run.evals) == 1 and run.evals[0].n_episodes == 2
        assert run.info.config["env_kwargs"] == {"fast_render": True}
        log = root / SWEEP_DIR / job_name("random", run.info.env_id, run.info.seed) / LOG_FILE
        assert "=== exit 0" in log.read_text()


def test_rerun_skips_every_finished_run(swept, tmp_path, capsys, monkeypatch):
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


def _unfinished(
    root: Path, method: str, env_id: str = TASKS[0], seed: int = 0, budget: int = 1000, preset: str | None = None
) -> Path:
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
            budget_env_steps=budget,
            config={},
            config_sha256="x",
            sold_envs_version="0",
            preset=preset,
            eval_protocol=EvalProtocol(),
        )
    )
    return run_dir


def test_unfinished_training_runs_resume_or_wait_for_restart(tmp_path):
    opts = SweepOptions(env_steps=1000, tier="small")
    sold_dir = _unfinished(tmp_path, "sold")
    (sold_dir / "checkpoints").mkdir()
    (sold_dir / "checkpoints" / "latest.pt").write_bytes(b"")
    _unfinished(tmp_path, "dreamerv3-sheeprl")
    jobs = {j.method: j for j in plan(["sold", "dreamerv3-sheeprl"], TASKS[:1], [0], tmp_path, opts)}
    assert jobs["sold"].action == "resume" and "--resume" in jobs["sold"].command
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
            "--poll-s", "0.2", "--extra", "random=--no-such-flag"]  # fmt: skip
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
            "--seeds", "0,2", "--env-steps", "1000", "--out", str(root), "--tier", "small",
            "--tdmpc2-dir", str(tmp_path / "clone"), "--gpus-per-job", "1", "--dry-run"]  # fmt: skip
    assert sweep.main(args) == 0
    out = capsys.readouterr().out
    assert not root.exists()
    sold_dir = run_dir_for(root, "sold", TASKS[0], 2)
    assert f"-m sold_agent train --env {TASKS[0]} --preset small --steps 500 --seed 2 --out {sold_dir}" in out
    assert "--autoencoder cnn" in out
    assert f"-m baselines.dreamerv3.train --out {run_dir_for(root, 'dreamerv3-sheeprl', TASKS[0], 0)}" in out
    assert "--env-steps 1000 --preset small" in out  # one tier for every method
    tdmpc2 = f"task={tdmpc2_task(TASKS[0])} obs=rgb seed=0 steps=500 eval_freq=1500 eval_episodes=5"
    assert f"{tdmpc2} enable_wandb=false" in out  # the protocol's 3,000 env steps at repeat 2, 5 episodes
    assert "--preset small model_size=1 num_channels=8 task=" in out
    assert "tier small: sold --preset small; sold-wo-oce --preset small; dreamerv3-sheeprl --preset small" in out
    assert "-m results.bounds --policy scripted" in out
    assert "dry run: 10 jobs (10 run); nothing submitted" in out


def test_budget_must_be_whole_agent_steps(tmp_path, monkeypatch):
    monkeypatch.setattr("gymnasium.make", lambda *a, **k: pytest.fail("the repeat is read without making the env"))
    assert action_repeat_for(TASKS[0]) == 2
    for method in ("sold", "sold-wo-oce", "dreamerv3-sheeprl", "tdmpc2"):
        opts = SweepOptions(env_steps=1_000_001, tdmpc2_dir=tmp_path, gpu=True)
        with pytest.raises(ValueError, match=r"1000001 is not a multiple of .* action repeat 2"):
            plan([method], TASKS[:1], [0], tmp_path, opts)
    assert not (tmp_path / SWEEP_DIR).exists()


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


def test_module_entry_point_lists_the_options():
    result = subprocess.run([sys.executable, "-m", "results.sweep", "--help"], cwd=REPO_ROOT, capture_output=True,
                            text=True, timeout=120)  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "--extra METHOD=ARGS" in result.stdout and "--gpus-per-job" in result.stdout


def _dry_run_commands(args: list[str], capsys) -> tuple[str, dict[str, list[str]]]:
    """main(--dry-run) -> its output and each method's first command, split into arguments."""
    capsys.readouterr()
    assert sweep.main([*args, "--dry-run"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    commands: dict[str, list[str]] = {}
    for row, command in itertools.pairwise(lines):
        method = row.split(" ", 1)[0]
        if method in METHODS and command.startswith("    "):
            commands.setdefault(method, shlex.split(command))
    return out, commands


@pytest.mark.parametrize(
    ("where", "gpu"),
    [
        (["--cluster", "slurm", "--gpus-per-job", "1"], True),
        (["--cluster", "slurm"], False),
        (["--gpus-per-job", "1"], True),  # local, declared
        (["--gpus-per-job", "0"], False),
    ],
)
def test_dry_run_puts_every_method_on_the_job_device(where, gpu, tmp_path, capsys):
    methods = ["sold", "sold-wo-oce", "dreamerv3-sheeprl", "random", "scripted-oracle"] + (["tdmpc2"] if gpu else [])
    args = ["--methods", ",".join(methods), "--tasks", TASKS[0], "--seeds", "0", "--env-steps", "3000", "--out",
            str(tmp_path / "out"), "--tdmpc2-dir", str(tmp_path / "clone"), *where]  # fmt: skip
    out, commands = _dry_run_commands(args, capsys)
    assert set(commands) == set(methods)
    device, other = ("cuda", "cpu") if gpu else ("cpu", "cuda")
    assert ("jobs have a GPU" if gpu else "jobs run on CPU") in out
    for method in ("sold", "sold-wo-oce"):
        command = commands[method]
        assert command[command.index("--device") + 1] == device and command.count("--device") == 1
    dreamer = commands["dreamerv3-sheeprl"]
    assert f"fabric.accelerator={device}" in dreamer and f"fabric.accelerator={other}" not in dreamer
    for method in ("random", "scripted-oracle"):
        assert not any("device" in arg or "accelerator" in arg for arg in commands[method])
    if gpu:  # TD-MPC2 takes no device argument: upstream always runs on CUDA
        assert not any("device" in arg or "accelerator" in arg for arg in commands["tdmpc2"])
    for method in commands:
        row = next(line for line in out.splitlines() if line.startswith(method + " "))
        assert f" {'-' if method in ('random', 'scripted-oracle') else device} " in row  # the device column


@pytest.mark.parametrize("where", [["--cluster", "slurm"], ["--gpus-per-job", "0"]])
def test_tdmpc2_without_a_gpu_is_refused_at_plan_time(where, tmp_path, capsys):
    args = ["--methods", "sold,tdmpc2", "--tasks", TASKS[0], "--seeds", "0", "--env-steps", "3000", "--out",
            str(tmp_path / "out"), "--tdmpc2-dir", str(tmp_path / "clone"), "--dry-run", *where]  # fmt: skip
    assert sweep.main(args) == 2
    err = capsys.readouterr().err
    assert "tdmpc2 needs a GPU" in err and "CUDA" in err and "--gpus-per-job 1" in err
    with pytest.raises(ValueError, match="needs a GPU"):
        plan(["tdmpc2"], TASKS[:1], [0], tmp_path, SweepOptions(env_steps=3000, tdmpc2_dir=tmp_path))
    assert not (tmp_path / "out").exists()


def test_local_gpus_are_detected_within_cuda_visible_devices(tmp_path, monkeypatch):
    smi = tmp_path / "bin" / "nvidia-smi"
    smi.parent.mkdir()
    smi.write_text("#!/bin/sh\necho 'GPU 0: Fake (UUID: a)'\necho 'GPU 1: Fake (UUID: b)'\n")
    smi.chmod(0o755)
    monkeypatch.setenv("PATH", f"{smi.parent}{os.pathsep}{os.environ['PATH']}")
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES", raising=False)
    assert visible_gpus() == 2 and job_has_gpu(ClusterOptions())[0]
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "1")
    assert visible_gpus() == 1
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")
    assert visible_gpus() == 0 and not job_has_gpu(ClusterOptions())[0]
    assert job_has_gpu(ClusterOptions(gpus_per_job=1))[0]  # declared wins over detection
    assert not job_has_gpu(ClusterOptions(cluster="slurm"))[0]  # slurm jobs get GPUs only when asked
    assert job_env(ClusterOptions(gpus_per_job=0)) == {"CUDA_VISIBLE_DEVICES": ""}  # local CPU jobs see no GPU
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "1")
    assert job_env(ClusterOptions(gpus_per_job=1)) == {"CUDA_VISIBLE_DEVICES": "1"}  # the sweep's own setting
    assert job_env(ClusterOptions(cluster="slurm", gpus_per_job=0)) == {}


def test_extra_arguments_go_to_their_method_only(tmp_path, capsys):
    args = ["--methods", "sold,dreamerv3-sheeprl,random", "--tasks", TASKS[0], "--seeds", "0", "--env-steps", "3000",
            "--out", str(tmp_path / "out"), "--gpus-per-job", "0",
            "--extra", "dreamerv3-sheeprl=algo.replay_ratio=0.25", "--extra", "sold=--replay-on-disk",
            "--extra", "sold=--pretrain-episodes 3"]  # fmt: skip
    _, commands = _dry_run_commands(args, capsys)
    assert commands["dreamerv3-sheeprl"][-1] == "algo.replay_ratio=0.25"
    assert commands["sold"][-3:] == ["--replay-on-disk", "--pretrain-episodes", "3"]
    assert not any("replay" in arg for arg in commands["random"])
    assert "algo.replay_ratio=0.25" not in commands["sold"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("dreamerv3=algo.replay_ratio=0.25", "unknown method 'dreamerv3'; did you mean 'dreamerv3-sheeprl'"),
        ("tdmpc2=horizon=5", "tdmpc2, which is not in --methods"),
        ("sold", "METHOD=ARGS"),
        ("sold=", "gives no arguments"),
        ("sold=--device cuda", "the sweep sets --device itself"),
        ("sold=--preset small", "the sweep sets --preset itself"),
        ("sold=--steps=10", "the sweep sets --steps itself"),
        ("dreamerv3-sheeprl=fabric.accelerator=gpu", "the sweep sets fabric.accelerator itself"),
        ("dreamerv3-sheeprl=++algo.total_steps=5", "the sweep sets algo.total_steps itself"),
    ],
)
def test_extra_refuses_unknown_methods_and_owned_arguments(extra, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        parse_extra([extra], ["sold", "dreamerv3-sheeprl"])


def test_the_old_tail_and_gpu_sbatch_options_are_refused(tmp_path, capsys):
    base = ["--methods", "random", "--tasks", TASKS[0], "--out", str(tmp_path), "--dry-run"]
    with pytest.raises(SystemExit):
        sweep.parse_args([*base, "--", "--env-kwargs", FAST])
    assert "--extra METHOD=ARGS" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        sweep.parse_args([*base, "--cluster", "slurm", "--slurm-extra", "gres=gpu:1"])
    assert "--gpus-per-job" in capsys.readouterr().err
    assert sweep.parse_args([*base, "--cluster", "slurm", "--slurm-extra", "gres=tmpfs:10G"]).slurm_extra


def test_budgets_reach_each_method_in_its_unit_at_an_off_grid_budget(tmp_path, capsys):
    args = ["--methods", "sold,sold-wo-oce,dreamerv3-sheeprl,tdmpc2", "--tasks", TASKS[0], "--seeds", "0",
            "--env-steps", "1000000", "--out", str(tmp_path / "out"), "--tdmpc2-dir", str(tmp_path / "clone"),
            "--cluster", "slurm", "--gpus-per-job", "1"]  # fmt: skip
    out, commands = _dry_run_commands(args, capsys)
    for method in ("sold", "sold-wo-oce"):  # agent steps = simulator steps / action repeat 2
        assert commands[method][commands[method].index("--steps") + 1] == "500000"
    dreamer = commands["dreamerv3-sheeprl"]  # simulator steps
    assert dreamer[dreamer.index("--env-steps") + 1] == "1000000"
    assert "steps=500000" in commands["tdmpc2"] and "eval_freq=1500" in commands["tdmpc2"]
    assert "off the 3000-step evaluation grid): final evaluation index 334 in every method" in out


def _with_checkpoint(run_dir: Path) -> Path:
    (run_dir / "checkpoints").mkdir()
    (run_dir / "checkpoints" / "latest.pt").write_bytes(b"")
    return run_dir


def _planned(root: Path, method: str, env_steps: int, tier: str = "small", **kwargs):
    opts = SweepOptions(env_steps=env_steps, tier=tier)
    return plan([method], TASKS[:1], [0], root, opts, **kwargs)[0]


def test_resume_compares_the_recorded_budget(tmp_path, monkeypatch):
    _with_checkpoint(_unfinished(tmp_path, "sold", budget=1000, preset="small"))
    same = _planned(tmp_path, "sold", 1000)
    assert same.action == "resume" and "--resume" in same.command and "recorded budget of 1000" in same.note
    assert same.command[same.command.index("--steps") + 1] == "500"
    larger = _planned(tmp_path, "sold", 2000)  # sold-agent --resume extends the run and updates run.json
    assert larger.action == "resume" and "raised from the recorded 1000 to 2000" in larger.note
    assert larger.command[larger.command.index("--steps") + 1] == "1000"
    smaller = _planned(tmp_path, "sold", 500)
    assert smaller.action == "leave" and "--resume" not in smaller.command
    assert "records a budget of 1000 env steps, more than the planned 500" in smaller.note
    assert "never shrinks" in smaller.note and "--restart-unfinished" in smaller.note
    assert _planned(tmp_path, "sold", 500, restart_unfinished=True).action == "restart"
    monkeypatch.setattr("results.sweep.status.EXTENDABLE", ())  # a method that resumes but cannot extend
    fixed = _planned(tmp_path, "sold", 2000)
    assert fixed.action == "leave" and "cannot extend it to 2000" in fixed.note
    assert _planned(tmp_path, "sold", 1000).action == "resume"


def test_resume_is_refused_without_a_recorded_budget_or_with_another_preset(tmp_path):
    run_dir = _with_checkpoint(_unfinished(tmp_path, "sold", preset="paper"))
    other = _planned(tmp_path, "sold", 1000)
    assert other.action == "leave" and "preset 'paper' recorded, the sweep asks for tier 'small'" in other.note
    (run_dir / "run.json").write_text('{"method": "sold", "budget_env')  # cut off mid-write
    broken = _planned(tmp_path, "sold", 1000)
    assert broken.action == "leave" and "records no budget_env_steps" in broken.note
    _unfinished(tmp_path, "dreamerv3-sheeprl", budget=1000)
    dreamer = _planned(tmp_path, "dreamerv3-sheeprl", 2000)
    assert dreamer.action == "leave" and "dreamerv3-sheeprl cannot resume" in dreamer.note


# Each method's configuration of each tier, spelled out here rather than read from TIER_ARGS: SOLD's smoke is
# sold-agent's preset debug; TD-MPC2's paper is the 5M model, its smaller tiers the 1M one (whose pixel encoder
# needs num_channels=8: 8 x 4 x 4 conv features = its latent_dim 128).
TIER_COMMANDS = {
    "paper": {"sold": ["--preset", "paper"], "dreamerv3-sheeprl": ["--preset", "paper"],
              "tdmpc2": ["--preset", "paper", "model_size=5"]},
    "small": {"sold": ["--preset", "small"], "dreamerv3-sheeprl": ["--preset", "small"],
              "tdmpc2": ["--preset", "small", "model_size=1", "num_channels=8"]},
    "smoke": {"sold": ["--preset", "debug"], "dreamerv3-sheeprl": ["--preset", "smoke"],
              "tdmpc2": ["--preset", "smoke", "model_size=1", "num_channels=8"]},
}  # fmt: skip


def _sold_agent_presets() -> tuple[str, ...]:
    """sold-agent's PRESETS, read from its source (sold-agent is not installed beside the results scripts)."""
    source = (REPO_ROOT / "packages/sold-agent/src/sold_agent/config.py").read_text()
    line = next(line for line in source.splitlines() if line.startswith("PRESETS:"))
    return ast.literal_eval(line.split("=", 1)[1].strip())


@pytest.mark.parametrize("tier", [None, *TIERS])  # None: the default, paper
def test_one_tier_gives_every_method_its_own_configuration(tier, tmp_path, capsys):
    methods = ["sold", "sold-wo-oce", "dreamerv3-sheeprl", "tdmpc2", "random", "scripted-oracle"]
    args = ["--methods", ",".join(methods), "--tasks", TASKS[0], "--seeds", "0", "--env-steps", "3000", "--out",
            str(tmp_path / "out"), "--tdmpc2-dir", str(tmp_path / "clone"), "--gpus-per-job", "1"]  # fmt: skip
    out, commands = _dry_run_commands([*args, *(["--tier", tier] if tier else [])], capsys)
    tier = tier or "paper"
    expected = TIER_COMMANDS[tier]
    for method in ("sold", "sold-wo-oce"):
        command = commands[method]
        assert command.count("--preset") == 1
        assert command[command.index("--preset") : command.index("--preset") + 2] == expected["sold"]
        assert expected["sold"][1] in _sold_agent_presets()
    dreamer = commands["dreamerv3-sheeprl"]
    assert dreamer.count("--preset") == 1
    assert dreamer[dreamer.index("--preset") : dreamer.index("--preset") + 2] == expected["dreamerv3-sheeprl"]
    dreamer_args, _ = dreamer_parse(dreamer[3:])  # the launcher's own parser takes it, at this tier
    assert dreamer_args.preset == tier
    tdmpc2 = commands["tdmpc2"]
    start = tdmpc2.index("--preset")
    assert tdmpc2[start : start + len(expected["tdmpc2"])] == expected["tdmpc2"]
    assert sum(arg.startswith(("model_size=", "num_channels=")) for arg in tdmpc2) == len(expected["tdmpc2"]) - 2
    launch_args = tdmpc2_parser().parse_intermixed_args(tdmpc2[3:])  # the launcher's parser and tier check
    assert resolve_tier(launch_args.preset, override_value(launch_args.overrides, "model_size")) == tier
    for method in ("random", "scripted-oracle"):  # untrained bounds: no tier
        assert not any(arg in ("--preset", "--tier") or arg.startswith("model_size") for arg in commands[method])
    assert f"tier {tier}: sold {' '.join(expected['sold'])};" in out
    assert set(TIER_ARGS) == {"sold", "sold-wo-oce", "dreamerv3-sheeprl", "tdmpc2"}


@pytest.mark.parametrize(
    ("old", "hint"),
    [
        (["--preset", "small"], "(here --tier small)"),
        (["--preset", "debug"], "(here --tier smoke)"),
        (["--preset=paper"], "(here --tier paper)"),
        (["--dreamer-preset", "smoke"], "(here --tier smoke)"),
        (["--dreamer-preset", "12m"], "(here --tier paper)"),
    ],
)
def test_the_old_preset_options_are_refused_and_point_to_tier(old, hint, tmp_path, capsys):
    base = ["--methods", "sold,dreamerv3-sheeprl", "--tasks", TASKS[0], "--env-steps", "3000", "--out",
            str(tmp_path), "--dry-run"]  # fmt: skip
    with pytest.raises(SystemExit) as exit_info:
        sweep.parse_args([*base, *old])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    flag = old[0].split("=")[0]
    assert f"{flag} is gone" in err and "--tier paper|small|smoke" in err and hint in err
    assert sweep.parse_args(base).tier == "paper"


def test_tdmpc2_tier_arguments_are_the_sweeps_own():
    for extra, name in (("tdmpc2=--preset small", "--preset"), ("tdmpc2=num_channels=16", "num_channels"),
                        ("tdmpc2=model_size=19", "model_size")):  # fmt: skip
        with pytest.raises(ValueError, match=re.escape(f"the sweep sets {name} itself")):
            parse_extra([extra], ["tdmpc2"])


def test_recorded_presets_are_read_as_tiers_in_one_shared_mapping():
    assert TIER_OF_PRESET == {"debug": "smoke", "12m": "paper", "model_size=5": "paper"}
    assert [tier_of_preset(p) for p in ("debug", "12m", "model_size=5", "paper", "small", "smoke")] == [
        "smoke", "paper", "paper", "paper", "small", "smoke"
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("recorded", "tier", "action"),
    [
        ("debug", "smoke", "resume"),  # sold-agent's smallest preset is tier smoke
        ("debug", "small", "leave"),
        ("small", "small", "resume"),
        ("paper", "paper", "resume"),
        ("small", "paper", "leave"),
        (None, "smoke", "resume"),  # no preset recorded: nothing to compare
    ],
)
def test_resume_compares_the_recorded_preset_as_a_tier(recorded, tier, action, tmp_path):
    _with_checkpoint(_unfinished(tmp_path, "sold", budget=1000, preset=recorded))
    job = _planned(tmp_path, "sold", 1000, tier=tier)
    assert job.action == action
    if action == "resume":
        assert job.command[job.command.index("--preset") + 1] == TIER_COMMANDS[tier]["sold"][1]
    else:
        shown = "'debug' (tier smoke)" if recorded == "debug" else repr(recorded)
        assert f"preset {shown} recorded, the sweep asks for tier {tier!r}; a resume keeps the tier" in job.note


def _finished(root: Path, method: str, preset: str, budget: int = 3000) -> Path:
    run_dir = _unfinished(root, method, budget=budget, preset=preset)
    writer = RunWriter(run_dir)
    writer.eval(EvalRecord.from_episodes(0, [0.0] * 5, [False] * 5, [False] * 5, wall_time=0.0))
    writer.finish()
    return run_dir


@pytest.mark.parametrize(
    ("method", "recorded", "tier", "action"),
    [
        ("dreamerv3-sheeprl", "12m", "paper", "skip"),  # legacy size labels are the paper tier
        ("dreamerv3-sheeprl", "12m", "small", "conflict"),
        ("tdmpc2", "model_size=5", "paper", "skip"),
        ("sold-wo-oce", "debug", "smoke", "skip"),
        ("sold-wo-oce", "debug", "paper", "conflict"),
    ],
)
def test_finished_runs_are_compared_by_tier(method, recorded, tier, action, tmp_path):
    _finished(tmp_path, method, recorded)
    opts = SweepOptions(env_steps=3000, tier=tier, tdmpc2_dir=tmp_path, gpu=True)
    job = plan([method], TASKS[:1], [0], tmp_path, opts)[0]
    assert job.action == action
    if action == "conflict":
        assert f"recorded, the sweep asks for tier {tier!r}" in job.note and recorded in job.note
