"""Value-style models on slots: reward model and critic (SAT + two-hot head), and the critic's EMA target."""

from __future__ import annotations

import copy

import torch
from torch import nn

from sold_agent.nn.distributions import NUM_BINS, TwoHot, symmetric_bins
from sold_agent.nn.slot_aggregation import SlotAggregationTransformer
from sold_agent.nn.transformer import MLPHead


class TwoHotModel(nn.Module):
    """SAT + MLP head over 255 symlog bins (agent.md §5, §6.1): the reward model and the critic."""

    def __init__(
        self, slot_dim: int, dim: int, heads: int, layers: int, ffn: int, registers: int, head_hidden: int
    ) -> None:
        super().__init__()
        self.sat = SlotAggregationTransformer(slot_dim, dim, heads, layers, ffn, registers)
        self.head = MLPHead(dim, head_hidden, NUM_BINS)
        self.register_buffer("bins", symmetric_bins(), persistent=False)

    def forward(self, slots: torch.Tensor, start: int = 0) -> TwoHot:
        """slots (B, T, N, D) -> TwoHot with logits (B, T − start, 255)."""
        embedding, _ = self.sat(slots, start)
        return TwoHot(self.head(embedding), self.bins)


class EMATarget:
    """A frozen copy updated as θ_targ ← (1 − decay)·θ + decay·θ_targ (decay 0.98, agent.md §7 step 4)."""

    def __init__(self, model: nn.Module, decay: float = 0.98) -> None:
        self.decay = decay
        self.model = copy.deepcopy(model).requires_grad_(False)

    @torch.no_grad()
    def update(self, source: nn.Module) -> None:
        for target, online in zip(self.model.parameters(), source.parameters(), strict=True):
            target.lerp_(online, 1.0 - self.decay)
