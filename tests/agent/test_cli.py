"""The sold-agent command end to end, in a subprocess as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch


def sold_agent(*args: str) -> subprocess.CompletedProcess:
    script = Path(sys.executable).with_name("sold-agent")
    command = [str(script)] if script.exists() else [sys.executable, "-m", "sold_agent"]
    return subprocess.run([*command, *args], capture_output=True, text=True, timeout=300)


def test_collect_then_pretrain_then_resume(tmp_path):
    data, run = tmp_path / "data", tmp_path / "run"
    done = sold_agent(
        "collect",
        "--env",
        "SOLD/ReachSpecific-v0",
        "--episodes",
        "2",
        "--val-episodes",
        "1",
        "--episode-steps",
        "3",
        "--segmentation",
        "--out",
        str(data),
    )
    assert done.returncode == 0, done.stderr
    assert "2 train + 1 val episodes of 4 frames" in done.stdout
    common = [
        "--data",
        str(data),
        "--out",
        str(run),
        "--preset",
        "debug",
        "--device",
        "cpu",
        "--no-tensorboard",
        "--val-episodes",
        "1",
    ]
    done = sold_agent("pretrain", *common, "--steps", "2")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["out"] == str(run) and "val/fg_ari" in result
    done = sold_agent("pretrain", *common, "--steps", "2")
    assert done.returncode != 0 and "is not empty; pass --resume" in done.stderr
    done = sold_agent("pretrain", *common, "--steps", "3", "--resume")
    assert done.returncode == 0, done.stderr
    assert json.loads((run / "config.json").read_text())["steps"] == 3


def test_clear_errors(tmp_path):
    done = sold_agent("collect", "--env", "SOLD/Nope-v0", "--episodes", "1", "--out", str(tmp_path / "a"))
    assert done.returncode != 0 and "SOLD/ReachSpecific-v0" in done.stderr  # lists the valid ids
    done = sold_agent(
        "collect",
        "--env",
        "SOLD/ReachSpecific-v0",
        "--episodes",
        "1",
        "--out",
        str(tmp_path / "b"),
        "--env-kwargs",
        "{bad json",
    )
    assert done.returncode != 0 and "not valid JSON" in done.stderr
    done = sold_agent("pretrain", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "run"), "--steps", "1")
    assert done.returncode != 0 and "no manifest.json" in done.stderr
    done = sold_agent(
        "pretrain", "--data", str(tmp_path), "--out", str(tmp_path / "run"), "--steps", "1", "--preset", "huge"
    )
    assert done.returncode != 0 and "paper" in done.stderr


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the error on a machine without CUDA")
def test_cuda_without_a_gpu_is_an_error_not_a_fallback(tiny_data, tmp_path):
    done = sold_agent(
        "pretrain",
        "--data",
        str(tiny_data),
        "--out",
        str(tmp_path / "run"),
        "--steps",
        "1",
        "--preset",
        "debug",
        "--device",
        "cuda",
    )
    assert done.returncode != 0 and "no CUDA device" in done.stderr


def test_train_and_evaluate_commands_are_wired(tmp_path):
    done = sold_agent("train", "--help")
    assert done.returncode == 0 and "--savi" in done.stdout and "--resume" in done.stdout
    assert "--cnn" in done.stdout and "--from-scratch" in done.stdout  # the w/o-OCE variants
    done = sold_agent("pretrain", "--help")
    assert done.returncode == 0 and "--autoencoder" in done.stdout and "{savi,cnn}" in done.stdout
    done = sold_agent("evaluate", str(tmp_path / "nothing"))
    assert done.returncode != 0 and "no checkpoint at" in done.stderr


def _one_line_refusal(done, *needles: str) -> None:
    """Issue 20, item 8: a bad value the user passed is one line on stderr, exit status 2, no traceback."""
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and lines[0].startswith("sold-agent: error: "), done.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def test_bad_input_is_one_line_exit_2_and_leaves_no_run_folder(tmp_path):
    out = tmp_path / "run"
    done = sold_agent("train", "--env", "SOLD/Nope-v0", "--preset", "debug", "--out", str(out))
    _one_line_refusal(done, "--env", "unknown environment id 'SOLD/Nope-v0'", "SOLD/ReachSpecific-v0")
    assert not out.exists()
    corrupt = tmp_path / "savi.pt"
    corrupt.write_bytes(b"not a checkpoint")
    done = sold_agent(
        "train", "--env", "SOLD/ReachSpecific-v0", "--preset", "debug", "--savi", str(corrupt), "--out", str(out)
    )
    _one_line_refusal(done, str(corrupt), "corrupt", "--savi")
    assert "resume" not in done.stderr and not out.exists()  # advice for --savi, not for --resume
    done = sold_agent("collect", "--env", "SOLD/Nope-v0", "--episodes", "1", "--out", str(tmp_path / "a"))
    _one_line_refusal(done, "--env", "SOLD/Nope-v0")
    assert not (tmp_path / "a").exists()
    done = sold_agent("probe", str(tmp_path / "missing.pt"))
    _one_line_refusal(done, "does not exist")
    done = sold_agent("pretrain", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "p"), "--steps", "1")
    _one_line_refusal(done, "no manifest.json")
