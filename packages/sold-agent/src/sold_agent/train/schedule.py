"""Learning-rate schedule of SAVi pre-training (agent.md §13.2): linear warm-up, then cosine to 0 (paper) or
constant."""

from __future__ import annotations

import math


def lr_at(step: int, base_lr: float, warmup_steps: int, total_steps: int, kind: str = "cosine") -> float:
    """Learning rate of gradient step ``step`` (0-based).

    Warm-up: base·(step + 1)/warmup, so the first step already learns (the reference's epoch 0 ran at
    LR 0, agent.md §16 #15). Then, ``kind`` 'cosine': base·½(1 + cos(π·(step − warmup)/(total − warmup))),
    0 from ``total`` on; 'constant': base from the end of the warm-up on, ``total`` unused.
    """
    if kind not in ("cosine", "constant"):
        raise ValueError(f"schedule must be 'cosine' or 'constant', got {kind!r}")
    if step < warmup_steps:
        return base_lr * (step + 1) / warmup_steps
    if kind == "constant":
        return base_lr
    if step >= total_steps:
        return 0.0
    progress = (step - warmup_steps) / (total_steps - warmup_steps)
    return base_lr * 0.5 * (1.0 + math.cos(math.pi * progress))
