"""S8: the 'decay' schedule (constant, then cosine to 0) by hand, and a pre-training branched from another
run's checkpoint (--branch-from) with that tail: it continues the same run exactly, and is refused where it
would not. S9: a larger batch from a step on (--batch-tail), by hand and as a branch."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil

import pytest
from test_pretrain import assert_same_state, debug_run

from sold_agent.config import PretrainConfig, preset
from sold_agent.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from sold_agent.train.pretrain import pretrain, with_batch_tail
from sold_agent.train.schedule import lr_at


def test_the_decay_schedule_holds_then_anneals_to_zero_by_hand():
    # warm-up 250, constant 4e-4 up to step 7,200, cosine to 0 at 10,000
    assert lr_at(124, 4e-4, 250, 10_000, "decay", 7_200) == pytest.approx(4e-4 * 125 / 250)
    assert lr_at(7_199, 4e-4, 250, 10_000, "decay", 7_200) == 4e-4
    assert lr_at(7_200, 4e-4, 250, 10_000, "decay", 7_200) == pytest.approx(4e-4)
    assert lr_at(8_600, 4e-4, 250, 10_000, "decay", 7_200) == pytest.approx(2e-4)  # half-way: 1400 / 2800
    quarter = 7_200 + 700
    assert lr_at(quarter, 4e-4, 250, 10_000, "decay", 7_200) == pytest.approx(4e-4 * (1 + math.cos(math.pi / 4)) / 2)
    assert lr_at(10_000, 4e-4, 250, 10_000, "decay", 7_200) == 0.0
    # decay_start at the end of the warm-up is the plain cosine
    for step in (250, 3_000, 9_999):
        assert lr_at(step, 4e-4, 250, 10_000, "decay", 250) == lr_at(step, 4e-4, 250, 10_000, "cosine")


def test_the_decay_settings_are_checked():
    with pytest.raises(ValueError, match="warmup_steps <= decay_start < schedule_steps"):
        PretrainConfig(warmup_steps=10, schedule_steps=100, schedule="decay", decay_start=100)
    with pytest.raises(ValueError, match="warmup_steps <= decay_start < schedule_steps"):
        PretrainConfig(warmup_steps=10, schedule_steps=100, schedule="decay", decay_start=5)
    with pytest.raises(ValueError, match="has none"):
        PretrainConfig(warmup_steps=10, schedule_steps=100, schedule="constant", decay_start=50)


def _records(out):
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def test_a_branch_with_a_decay_tail_is_the_straight_decay_run(tiny_data, tmp_path):
    """A constant run to step 4, branched there with 'decay' from step 4 to 0 at step 8, trains the weights,
    Adam state and data RNG of one run with that schedule from the start; its metrics hold the source's up
    to step 4, then its own; it records where it came from, and a resume of it keeps that."""
    common = {"warmup_steps": 2, "eval_every": 2, "image_every": 2}
    decay = {**common, "schedule": "decay", "decay_start": 4, "schedule_steps": 8}
    source, straight, branch = tmp_path / "source", tmp_path / "straight", tmp_path / "branch"
    pretrain(debug_run(tiny_data, source, steps=6, schedule="constant", **common))  # runs on past step 4
    pretrain(debug_run(tiny_data, straight, steps=8, **decay))
    # the source's step-4 checkpoint, as a run's checkpoints/latest.pt would hold it
    at4 = tmp_path / "at4"
    pretrain(debug_run(tiny_data, at4, steps=4, schedule="constant", **common))
    pretrain(debug_run(tiny_data, branch, steps=6, branch_from=at4 / "checkpoints" / "latest.pt", **decay))
    pretrain(debug_run(tiny_data, branch, steps=8, resume=True, **decay))
    assert_same_state(
        load_checkpoint(straight / "checkpoints" / "latest.pt"), load_checkpoint(branch / "checkpoints" / "latest.pt")
    )
    lrs = {r["step"]: r["train/lr"] for r in _records(branch) if "train/lr" in r}
    # each record holds the rate of the step before it: steps 1 and 3 at the base, 5 and 7 a quarter and three
    # quarters into the cosine from step 4 to 8
    assert lrs[2] == lrs[4] == pytest.approx(1e-3)
    assert lrs[6] == pytest.approx(1e-3 * (1 + math.cos(math.pi / 4)) / 2)
    assert lrs[8] == pytest.approx(1e-3 * (1 + math.cos(3 * math.pi / 4)) / 2)
    steps = [r["step"] for r in _records(branch)]
    assert steps == sorted(steps) and steps[0] == 2  # the source's records first, none repeated
    assert [r for r in _records(branch) if r["step"] <= 4] == [r for r in _records(at4) if r["step"] <= 4]
    record = {"checkpoint": str(at4 / "checkpoints" / "latest.pt"), "step": 4}
    assert json.loads((branch / "config.json").read_text())["branched_from"] == record  # after the resume too
    assert load_checkpoint(branch / "checkpoints" / "latest.pt")["extra"]["branched_from"] == record
    # a branch from a checkpoint of a source that ran on past it (to step 6): the source's later records are
    # cut, and the branch logs its own from step 4 on
    shutil.copyfile(at4 / "checkpoints" / "latest.pt", source / "checkpoints" / "step4.pt")
    late = tmp_path / "late"
    pretrain(debug_run(tiny_data, late, steps=6, branch_from=source / "checkpoints" / "step4.pt", **decay))
    late_lrs = [(r["step"], r["train/lr"]) for r in _records(late) if "train/lr" in r]
    assert [step for step, _ in late_lrs] == [2, 4, 6]
    assert late_lrs[2][1] == pytest.approx(lrs[6]) and late_lrs[2][1] < 1e-3  # the source's step 6 was at 1e-3


def test_a_branch_is_refused_where_it_would_not_continue_the_run(tiny_data, tmp_path):
    common = {"warmup_steps": 2, "eval_every": 2, "image_every": 2}
    source = tmp_path / "source"
    pretrain(debug_run(tiny_data, source, steps=4, schedule="constant", **common))
    checkpoint = source / "checkpoints" / "latest.pt"
    # the decay would have begun before the checkpoint's step: another run's history (at step 2 the cosine
    # is still at the base rate; step 3 is the first that differs)
    early = tmp_path / "early"
    with pytest.raises(CheckpointError, match="differs from the checkpoint's at step 3"):
        pretrain(
            debug_run(
                tiny_data,
                early,
                steps=8,
                branch_from=checkpoint,
                schedule="decay",
                decay_start=2,
                schedule_steps=8,
                **common,
            )
        )
    assert not early.exists()  # refused before the run folder was made
    with pytest.raises(CheckpointError, match=r"different model: pretrain\.lr"):  # another rate: not the same run
        pretrain(
            debug_run(
                tiny_data, tmp_path / "lr", steps=8, branch_from=checkpoint, schedule="constant", lr=5e-4, **common
            )
        )
    with pytest.raises(ValueError, match="adds none"):
        pretrain(
            debug_run(tiny_data, tmp_path / "short", steps=4, branch_from=checkpoint, schedule="constant", **common)
        )
    # a checkpoint of other data (here: its record says another collection seed)
    state = {k: v for k, v in load_checkpoint(checkpoint).items() if k != "format"}
    state["extra"]["data"]["seed"] = int(state["extra"]["data"]["seed"]) + 1
    other = tmp_path / "other-data.pt"
    save_checkpoint(other, state)
    with pytest.raises(CheckpointError, match=r"its data differs from --data .* in seed"):
        pretrain(debug_run(tiny_data, tmp_path / "data", steps=8, branch_from=other, schedule="constant", **common))
    assert not (tmp_path / "data").exists()
    # the same check on --resume: a run continued on other data is refused, and its folder is left as it was
    shutil.copyfile(other, checkpoint)
    before = sorted(p.name for p in source.rglob("*"))
    with pytest.raises(CheckpointError, match=r"--resume .* its data differs from --data .* in seed"):
        pretrain(debug_run(tiny_data, source, steps=8, schedule="constant", resume=True, **common))
    assert sorted(p.name for p in source.rglob("*")) == before
    with pytest.raises(ValueError, match="pass one of them"):
        pretrain(debug_run(tiny_data, source, steps=8, branch_from=checkpoint, resume=True, **common))
    with pytest.raises(CheckpointError, match="not a checkpoint"):
        pretrain(debug_run(tiny_data, tmp_path / "none", steps=8, branch_from=tmp_path / "missing.pt", **common))


def test_a_batch_tail_appends_a_last_stage_by_hand():
    """S9: the small preset's curriculum (16 × 2, 8 × 4 from step 1,000, 4 × 8 from 1,600) at a constant rate
    with 16 sequences of 8 frames from step 23,142; a preset without a curriculum keeps batch_size × seq_len
    before the tail."""
    constant = dataclasses.replace(preset("small").pretrain, schedule="constant")  # schedule_steps 2,600
    small = with_batch_tail(constant, 23_142, 16)
    assert small.curriculum == ((0, 2, 16), (1_000, 4, 8), (1_600, 8, 4), (23_142, 8, 16))
    assert small.window_at(23_141) == (8, 4) and small.window_at(23_142) == (8, 16)
    debug = with_batch_tail(preset("debug").pretrain, 5, 8)  # batch 4 × 3 frames, no curriculum
    assert debug.curriculum == ((0, 3, 4), (5, 3, 8))
    assert [debug.window_at(step) for step in (0, 4, 5, 100)] == [(3, 4), (3, 4), (3, 8), (3, 8)]
    with pytest.raises(ValueError, match="not after the curriculum's last stage"):
        with_batch_tail(preset("small").pretrain, 1_600, 16)
    with pytest.raises(ValueError, match="at least 1 sequence"):
        with_batch_tail(preset("debug").pretrain, 5, 0)
    # a constant rate goes on past schedule_steps, as above; a cosine's rate is 0 there
    with pytest.raises(ValueError, match="at or after the end of the schedule"):
        with_batch_tail(preset("small").pretrain, 5_000, 16)


def test_a_branch_with_a_batch_tail_is_the_straight_run_with_it(tiny_data, tmp_path):
    """A constant run to step 4, branched there with 8 sequences per step from step 4 (the debug preset's
    batch is 4), trains the same weights, Adam state and data RNG as one run with that tail from the start,
    counts the larger batch's frames, and is refused where the tail would begin before the checkpoint."""
    common = {"warmup_steps": 2, "eval_every": 2, "image_every": 2, "schedule": "constant"}
    at4, straight, branch = tmp_path / "at4", tmp_path / "straight", tmp_path / "branch"
    pretrain(debug_run(tiny_data, at4, steps=4, **common))
    pretrain(debug_run(tiny_data, straight, steps=6, batch_tail=(4, 8), **common))
    checkpoint = at4 / "checkpoints" / "latest.pt"
    pretrain(debug_run(tiny_data, branch, steps=6, branch_from=checkpoint, batch_tail=(4, 8), **common))
    a, b = (
        load_checkpoint(straight / "checkpoints" / "latest.pt"),
        load_checkpoint(branch / "checkpoints" / "latest.pt"),
    )
    assert_same_state(a, b)
    assert b["extra"]["frames_seen"] == 4 * 3 * 4 + 2 * 3 * 8  # 4 steps of 4 × 3 frames, then 2 of 8 × 3
    assert json.loads((branch / "config.json").read_text())["pretrain"]["curriculum"] == [[0, 3, 4], [4, 3, 8]]
    with pytest.raises(CheckpointError, match=r"curriculum .* differs from the checkpoint's .* before its step 4"):
        pretrain(debug_run(tiny_data, tmp_path / "early", steps=6, branch_from=checkpoint, batch_tail=(3, 8), **common))
    assert not (tmp_path / "early").exists()
    with pytest.raises(CheckpointError, match=r"different model: pretrain\.curriculum"):  # a resume may not change it
        pretrain(debug_run(tiny_data, at4, steps=6, resume=True, batch_tail=(4, 8), **common))
