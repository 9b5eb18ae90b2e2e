"""The pre-training LR schedule (agent.md §13.2) at hand-computed points."""

from __future__ import annotations

import math

import pytest

from sold_agent.train.schedule import lr_at


def test_warmup_starts_above_zero_and_reaches_the_base_rate():
    assert lr_at(0, 1e-4, 2500, 400_000) == pytest.approx(1e-4 / 2500)
    assert lr_at(1249, 1e-4, 2500, 400_000) == pytest.approx(0.5e-4)
    assert lr_at(2499, 1e-4, 2500, 400_000) == pytest.approx(1e-4)


def test_cosine_after_warmup():
    assert lr_at(2500, 1e-4, 2500, 400_000) == pytest.approx(1e-4)
    half = 2500 + (400_000 - 2500) // 2
    assert lr_at(half, 1e-4, 2500, 400_000) == pytest.approx(0.5e-4, rel=1e-5)
    quarter = 2500 + (400_000 - 2500) / 4
    assert lr_at(int(quarter), 1e-4, 2500, 400_000) == pytest.approx(1e-4 * (1 + math.cos(math.pi / 4)) / 2, rel=1e-5)
    assert lr_at(400_000, 1e-4, 2500, 400_000) == 0.0
    assert lr_at(500_000, 1e-4, 2500, 400_000) == 0.0


def test_no_warmup():
    assert lr_at(0, 2e-4, 0, 100) == pytest.approx(2e-4)


def test_the_constant_schedule_warms_up_then_holds_past_the_schedule_end():
    assert lr_at(0, 4e-4, 250, 2600, "constant") == pytest.approx(4e-4 / 250)
    assert lr_at(249, 4e-4, 250, 2600, "constant") == pytest.approx(4e-4)
    assert lr_at(2600, 4e-4, 250, 2600, "constant") == 4e-4  # the cosine would be 0 here
    assert lr_at(1_000_000, 4e-4, 250, 2600, "constant") == 4e-4
    with pytest.raises(ValueError, match="schedule"):
        lr_at(0, 1e-4, 10, 100, "linear")
