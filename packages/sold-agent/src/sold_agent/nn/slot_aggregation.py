"""The Slot Aggregation Transformer (agent.md §5, decision A2): per step [slots, out, registers] tokens,
block-causal over steps with ALiBi in time steps; the per-step embedding is read from the [out] token."""

from __future__ import annotations

import torch
from torch import nn

from sold_agent.nn.masks import alibi_slopes, sat_mask
from sold_agent.nn.transformer import SATBlock


class SlotAggregationTransformer(nn.Module):
    def __init__(self, slot_dim: int, dim: int, heads: int, layers: int, ffn: int, registers: int) -> None:
        super().__init__()
        self.heads, self.registers = heads, registers
        self.project = nn.Linear(slot_dim, dim)
        self.extra = nn.Parameter(torch.empty(1, 1, 1 + registers, dim))
        nn.init.xavier_uniform_(self.extra)
        self.blocks = nn.ModuleList(SATBlock(dim, heads, ffn) for _ in range(layers))
        self.slopes = alibi_slopes(heads)
        self._masks: dict[tuple[int, int, str], torch.Tensor] = {}

    def mask(self, steps: int, num_slots: int, device: torch.device) -> torch.Tensor:
        key = (steps, num_slots, str(device))
        if key not in self._masks:
            self._masks[key] = sat_mask(steps, num_slots, 1 + self.registers, self.slopes).to(device)
        return self._masks[key]

    def forward(
        self, slots: torch.Tensor, start: int = 0, need_weights: bool = False
    ) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """slots (B, T, N, slot_dim) -> embeddings (B, T − start, dim) of the [out] tokens of steps start..T−1,
        and (with ``need_weights``) each layer's attention (B, heads, L, L), L = T·(N + 1 + R)."""
        b, t, n, _ = slots.shape
        tokens = torch.cat([self.project(slots), self.extra.expand(b, t, -1, -1)], dim=2)  # (B, T, N+1+R, dim)
        x = tokens.flatten(1, 2)
        mask = self.mask(t, n, x.device)[None].to(x.dtype)
        weights = []
        for block in self.blocks:
            x, w = block(x, mask, need_weights)
            if need_weights:
                weights.append(w)
        out = x.view(b, t, n + 1 + self.registers, -1)[:, start:, n]  # the [out] token (A2)
        return out, weights
