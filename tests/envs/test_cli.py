"""The ``sold-envs`` command line, run as a subprocess like a user would."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest


def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "sold_envs", *args], capture_output=True, text=True, check=check, timeout=600
    )


def test_list():
    out = run("list").stdout.splitlines()
    assert len(out) == 14  # the eight tasks, then the six dm_control / Meta-World ids
    assert out[0].startswith("SOLD/ReachSpecific-v0 ") and "red sphere" in out[0]
    assert out[8].startswith("SOLD/DMC-CartpoleBalance-v0 ") and "sold-envs[dmc]" in out[8]


def test_play_writes_a_video(tmp_path):
    path = tmp_path / "push.mp4"
    result = run("play", "SOLD/PushSpecific-v0", "--episodes", "2", "--seed", "3",
                 "--out", str(path), "--size", "64")  # fmt: skip
    assert "policy: scripted" in result.stdout  # the default where an env has a scripted policy
    assert "seed 3:" in result.stdout and "seed 4:" in result.stdout and "success rate" in result.stdout
    frames = iio.imread(path)
    assert frames.shape == (2 * 51, 64, 64, 3)  # reset frame + 50 agent steps, per episode
    assert frames.std() > 10


def test_play_random_without_video_is_seeded():
    a = run("play", "SOLD/ReachDistinct-v0", "--policy", "random", "--episodes", "2", "--seed", "1").stdout
    b = run("play", "SOLD/ReachDistinct-v0", "--policy", "random", "--episodes", "2", "--seed", "1").stdout
    assert a == b and "return" in a


def test_gallery(tmp_path):
    path = tmp_path / "gallery.png"
    run("gallery", "--out", str(path), "--size", "96")
    image = iio.imread(path)
    assert image.shape[0] > 2 * 96 and image.shape[1] == 4 * 96
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 100


def test_demo_refuses_a_non_empty_folder(tmp_path):
    (tmp_path / "old.txt").write_text("keep me")
    result = run("demo", "--out", str(tmp_path), check=False)
    assert result.returncode != 0 and "not empty" in result.stderr
    assert (tmp_path / "old.txt").read_text() == "keep me"


@pytest.mark.parametrize(
    "args, message",
    [
        (("play", "SOLD/Nope-v0"), "SOLD/PickDistinct-v0, SOLD/PickSpecific-v0"),
        (("play", "SOLD/ReachSpecific-v0", "--out", "x.gif"), ".mp4"),
        (("play", "SOLD/ReachSpecific-v0", "--episodes", "0"), "at least 1"),
        (("play", "SOLD/ReachSpecific-v0", "--policy", "smart"), "invalid choice"),
    ],
)
def test_bad_arguments(args, message):
    result = run(*args, check=False)
    assert result.returncode != 0 and message in result.stderr


@pytest.mark.slow
def test_demo_writes_every_task(tmp_path):
    run("demo", "--out", str(tmp_path), "--size", "64")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary) == 8 and all(s["episodes"] == 1 for s in summary)
    assert len(list(tmp_path.glob("*.mp4"))) == 8 and (tmp_path / "gallery.png").exists()


def test_bench_points_wrapper_ids_to_their_own_benchmark():
    result = run("bench", "--tasks", "SOLD/DMC-CartpoleBalance-v0", check=False)
    assert result.returncode == 2 and "python -m sold_envs.suites.bench" in result.stderr
    result = run("bench", "--tasks", "SOLD/Nope-v0", check=False)
    assert result.returncode == 2 and "SOLD/PickDistinct-v0" in result.stderr


@pytest.mark.parametrize(
    "env_id, module, extra",
    [("SOLD/DMC-CartpoleBalance-v0", "dm_control", "dmc"), ("SOLD/MW-v0", "metaworld", "metaworld")],
)
def test_play_on_a_wrapper_id_without_its_extra_names_the_pip_command(env_id, module, extra):
    if importlib.util.find_spec(module) is not None:
        pytest.skip(f"{module} is installed here (its suite tests play this id)")
    result = run("play", env_id, check=False)
    assert result.returncode == 2 and f"pip install 'sold-envs[{extra}]'" in result.stderr
    assert "Traceback" not in result.stderr


def test_play_takes_env_kwargs():
    out = run("play", "SOLD/PickSpecific-v0", "--policy", "random", "--env-kwargs", '{"num_distractors": 0}').stdout
    assert "success rate" in out
    for bad in ("[1]", "{nope"):
        result = run("play", "SOLD/PickSpecific-v0", "--env-kwargs", bad, check=False)
        assert result.returncode != 0 and "JSON object" in result.stderr
    result = run("play", "SOLD/PickSpecific-v0", "--env-kwargs", '{"target": "distinct"}', check=False)
    assert result.returncode == 2 and "Use SOLD/PickDistinct-v0" in result.stderr and "Traceback" not in result.stderr


def test_bench_prints_a_table():
    out = run("bench", "--steps", "5", "--repeats", "1", "--tasks", "SOLD/ReachSpecific-v0").stdout
    assert "| SOLD/ReachSpecific-v0 |" in out and "Fetch peer" in out
