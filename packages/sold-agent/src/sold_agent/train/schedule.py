"""Learning-rate schedule of SAVi pre-training (agent.md §13.2): linear warm-up, then cosine to 0 (paper),
constant, or constant then cosine to 0 (S8, the decay tail of a run that went on at a constant rate)."""

from __future__ import annotations

import math


def lr_at(
    step: int, base_lr: float, warmup_steps: int, total_steps: int, kind: str = "cosine", decay_start: int = 0
) -> float:
    """Learning rate of gradient step ``step`` (0-based).

    Warm-up: base·(step + 1)/warmup, so the first step already learns (the reference's epoch 0 ran at
    LR 0, agent.md §16 #15). Then, ``kind`` 'cosine': base·½(1 + cos(π·(step − warmup)/(total − warmup))),
    0 from ``total`` on; 'constant': base from the end of the warm-up on, ``total`` unused; 'decay' (S8): base
    up to ``decay_start``, then base·½(1 + cos(π·(step − decay_start)/(total − decay_start))), 0 from ``total``
    on, so that up to ``decay_start`` it is the 'constant' schedule.
    """
    if kind not in ("cosine", "constant", "decay"):
        raise ValueError(f"schedule must be 'cosine', 'constant' or 'decay', got {kind!r}")
    if step < warmup_steps:
        return base_lr * (step + 1) / warmup_steps
    if kind == "constant" or (kind == "decay" and step < decay_start):
        return base_lr
    if step >= total_steps:
        return 0.0
    begin = decay_start if kind == "decay" else warmup_steps
    progress = (step - begin) / (total_steps - begin)
    return base_lr * 0.5 * (1.0 + math.cos(math.pi * progress))
