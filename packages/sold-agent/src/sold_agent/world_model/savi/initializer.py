"""Learned slot initialiser (agent.md §2.2): one parameter, expanded over the batch, no sampling."""

from __future__ import annotations

import math

import torch
from torch import nn


class SlotInitializer(nn.Module):
    def __init__(self, num_slots: int, slot_dim: int) -> None:
        super().__init__()
        # The reference's effective init: xavier-uniform on the (1, N, D) tensor seen as a conv kernel,
        # fan_in = N·D, fan_out = D, bound sqrt(6 / ((N + 1)·D)) = 0.0765 for N = 7, D = 128 (§2.2).
        bound = math.sqrt(6.0 / ((num_slots + 1) * slot_dim))
        self.slots = nn.Parameter(torch.empty(1, num_slots, slot_dim).uniform_(-bound, bound))

    def forward(self, batch_size: int) -> torch.Tensor:
        """-> (batch_size, N, D)."""
        return self.slots.expand(batch_size, -1, -1)
