"""Pre-training with the slot probe at its evaluations, CPU accounting, the constant schedule, the slot
gradient variants (S4) and resuming checkpoints written before those settings existed (issue 18)."""

from __future__ import annotations

import json

import pytest
import torch
from test_pretrain import debug_run

from sold_agent.config import SAViConfig
from sold_agent.train.checkpoint import load_checkpoint, save_checkpoint
from sold_agent.train.pretrain import frames_up_to, pretrain
from sold_agent.world_model.savi.slot_attention import SlotAttention


def _records(out):
    return [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]


def test_evaluations_log_the_probe_and_cpu_hours_and_resume_exactly(tiny_data, tmp_path):
    probe = {"probe_episodes": 9, "probe_data": tmp_path / "probe", "schedule": "constant", "probe_fit_steps": 60}
    straight = tmp_path / "straight"
    pretrain(debug_run(tiny_data, straight, **probe))
    evals = [r for r in _records(straight) if "val/reconstruction_loss" in r]
    assert [r["step"] for r in evals] == [3, 6]
    for record in evals:
        assert record["probe/grip_rmse_px"] > 0 and record["probe/target_rmse_px"] > 0
        assert "probe/robot_share" in record and "probe/fg_ari_with_robot" in record
        assert 0 < record["cpu/train_core_hours"] < record["cpu/core_hours"]
    assert evals[-1]["data/frames_seen"] == frames_up_to(debug_run(tiny_data, straight).configs()[1], 6)
    assert (straight / "probe.json").exists() and (straight / "probe.png").exists()
    # the probe draws from its own generators: a run without it trains the same weights
    plain = tmp_path / "plain"
    pretrain(debug_run(tiny_data, plain, schedule="constant"))
    a, b = load_checkpoint(straight / "checkpoints" / "latest.pt"), load_checkpoint(plain / "checkpoints" / "latest.pt")
    for name, tensor in a["model"].items():
        assert torch.equal(tensor, b["model"][name]), name
    # two segments (stop at step 3, resume to 6) give the uninterrupted run's weights and add up their CPU
    split = tmp_path / "split"
    pretrain(debug_run(tiny_data, split, steps=3, **probe))
    first_cpu = load_checkpoint(split / "checkpoints" / "latest.pt")["extra"]["cpu_seconds"]
    pretrain(debug_run(tiny_data, split, resume=True, **probe))
    c = load_checkpoint(split / "checkpoints" / "latest.pt")
    for name, tensor in a["model"].items():
        assert torch.equal(tensor, c["model"][name]), name
    assert c["extra"]["cpu_seconds"] > first_cpu and c["extra"]["frames_seen"] == a["extra"]["frames_seen"]
    lrs = [r["train/lr"] for r in _records(split) if "train/lr" in r]
    assert lrs[-1] == pytest.approx(1e-3 * 6 / 10)  # debug preset: step index 5 of its 10 warm-up steps
    with pytest.raises(ValueError, match="probe-every"):
        pretrain(debug_run(tiny_data, tmp_path / "bad", probe_every=4, **probe))


def test_a_cpu_budget_stops_the_run_with_a_final_evaluation(tiny_data, tmp_path):
    out = tmp_path / "budget"
    pretrain(debug_run(tiny_data, out, steps=50, max_train_core_hours=1e-9))
    state = load_checkpoint(out / "checkpoints" / "latest.pt")
    assert state["step"] == 1 and [r["step"] for r in _records(out) if "val/reconstruction_loss" in r] == [1]


def test_a_checkpoint_from_before_the_new_settings_resumes(tiny_data, tmp_path):
    out = tmp_path / "old"
    pretrain(debug_run(tiny_data, out, steps=2))
    path = out / "checkpoints" / "latest.pt"
    state = load_checkpoint(path)
    # what older checkpoints lack (S4, the schedule, S5, S7)
    for key in (
        "savi.slot_gradient",
        "pretrain.schedule",
        "pretrain.mask_supervision",
        "pretrain.foreground_weight",
        "pretrain.foreground_tau",
    ):
        del state["config"][key]
    save_checkpoint(path, state)
    pretrain(debug_run(tiny_data, out, steps=4, resume=True))
    assert load_checkpoint(path)["step"] == 4
    with pytest.raises(Exception, match="slot_gradient"):
        pretrain(debug_run(tiny_data, out, steps=6, resume=True, slot_gradient="last"))


def test_slot_gradient_variants_route_the_gradient_to_the_initial_slots_as_documented():
    torch.manual_seed(0)
    attention = SlotAttention(8, 8)
    keys, values = torch.randn(2, 5, 8), torch.randn(2, 5, 8)

    def initial_grad(mode: str, iterations: int = 3) -> torch.Tensor:
        init = torch.randn(2, 3, 8, generator=torch.Generator().manual_seed(1)).requires_grad_()
        slots, _ = attention(keys, values, init, iterations, mode)
        slots.square().sum().backward()
        return init.grad

    full, last, straight = initial_grad("full"), initial_grad("last"), initial_grad("straight_through")
    assert last is None or torch.count_nonzero(last) == 0  # 'last': nothing reaches the initial slots
    # straight-through: the gradient of the last iteration with respect to its input, handed to the init
    init = torch.randn(2, 3, 8, generator=torch.Generator().manual_seed(1))
    before_last, _ = attention(keys, values, init, 2)
    before_last = before_last.detach().requires_grad_()
    out, _ = attention(keys, values, before_last, 1)
    out.square().sum().backward()
    torch.testing.assert_close(straight, before_last.grad)
    assert not torch.allclose(full, straight)
    torch.testing.assert_close(initial_grad("full", 1), initial_grad("last", 1))  # one iteration: all the same
    with pytest.raises(ValueError, match="gradient"):
        attention(keys, values, init, 2, "none")
    with pytest.raises(ValueError, match="slot_gradient"):
        SAViConfig(slot_gradient="none")
