"""SAVi's transition between frames (agent.md §2.4): one post-LN transformer block over the slots."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class Predictor(nn.Module):
    """slots (B, N, D) -> the slot initialisation for the next frame (B, N, D). Actions are not used (reference)."""

    def __init__(self, slot_dim: int, heads: int, mlp_dim: int) -> None:
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(slot_dim, 3 * slot_dim, bias=False)
        self.out = nn.Linear(slot_dim, slot_dim, bias=False)
        self.norm_attn = nn.LayerNorm(slot_dim, eps=1e-6)
        self.norm_mlp = nn.LayerNorm(slot_dim, eps=1e-6)
        self.mlp = nn.Sequential(nn.Linear(slot_dim, mlp_dim), nn.ReLU(), nn.Linear(mlp_dim, slot_dim))

    def forward(self, slots: torch.Tensor) -> torch.Tensor:
        b, n, d = slots.shape
        q, k, v = self.qkv(slots).view(b, n, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        attended = F.scaled_dot_product_attention(q, k, v)  # scale head_dim^-1/2
        x = self.norm_attn(slots + self.out(attended.transpose(1, 2).reshape(b, n, d)))
        return self.norm_mlp(x + self.mlp(x))
