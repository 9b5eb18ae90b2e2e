"""Transformer blocks: the SAT's pre-RMSNorm SiLU block and OCVP's pre-LN ReLU block (agent.md §4.1, §5.3).

Attention goes through ``scaled_dot_product_attention``; with ``need_weights`` the weights are computed
explicitly and returned (never stored on a module, decision A5).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class Attention(nn.Module):
    """Multi-head self-attention with biases, like ``nn.MultiheadAttention(dim, heads, bias=True)``."""

    def __init__(self, dim: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        if dim % heads:
            raise ValueError(f"dim {dim} is not divisible by {heads} heads")
        self.heads, self.dropout = heads, dropout
        self.qkv = nn.Linear(dim, 3 * dim)
        self.out = nn.Linear(dim, dim)

    def forward(
        self, x: torch.Tensor, mask: torch.Tensor | None = None, need_weights: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """x (B, L, dim); mask additive, broadcastable to (B, heads, L, L). -> (B, L, dim), weights (B, heads, L, L)."""
        b, length, dim = x.shape
        q, k, v = self.qkv(x).view(b, length, 3, self.heads, dim // self.heads).permute(2, 0, 3, 1, 4)
        dropout = self.dropout if self.training else 0.0
        weights = None
        if need_weights:
            logits = q @ k.transpose(-1, -2) / (dim // self.heads) ** 0.5
            if mask is not None:
                logits = logits + mask
            weights = logits.softmax(dim=-1)
            attended = F.dropout(weights, dropout, self.training) @ v
        else:
            attended = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=dropout)
        return self.out(attended.transpose(1, 2).reshape(b, length, dim)), weights


class SATBlock(nn.Module):
    """x = x + MHA(RMSNorm(x), mask); x = x + W2·SiLU(W1·RMSNorm(x)) (agent.md §5.3)."""

    def __init__(self, dim: int, heads: int, ffn: int) -> None:
        super().__init__()
        self.norm_attn = nn.RMSNorm(dim)  # eps None: the dtype's machine epsilon
        self.attn = Attention(dim, heads)
        self.norm_ffn = nn.RMSNorm(dim)
        self.ffn = nn.Sequential(nn.Linear(dim, ffn), nn.SiLU(), nn.Linear(ffn, dim))

    def forward(self, x: torch.Tensor, mask: torch.Tensor, need_weights: bool = False):
        attended, weights = self.attn(self.norm_attn(x), mask, need_weights)
        x = x + attended
        return x + self.ffn(self.norm_ffn(x)), weights


class OCVPBlock(nn.Module):
    """Like ``nn.TransformerEncoderLayer(dim, heads, ffn, norm_first=True)``: pre-LN, ReLU, dropout on the
    attention weights, after attention, inside and after the FFN (agent.md §4.1)."""

    def __init__(self, dim: int, heads: int, ffn: int, dropout: float = 0.1) -> None:
        super().__init__()
        self.norm_attn = nn.LayerNorm(dim)
        self.attn = Attention(dim, heads, dropout)
        self.norm_ffn = nn.LayerNorm(dim)
        self.ffn = nn.Sequential(nn.Linear(dim, ffn), nn.ReLU(), nn.Dropout(dropout), nn.Linear(ffn, dim))
        self.drop_attn = nn.Dropout(dropout)
        self.drop_ffn = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.drop_attn(self.attn(self.norm_attn(x))[0])
        return x + self.drop_ffn(self.ffn(self.norm_ffn(x)))


class MLPHead(nn.Module):
    """Linear → RMSNorm(eps 1e-6, in float32) → SiLU → Linear (agent.md §5.5)."""

    def __init__(self, dim: int, hidden: int, out: int) -> None:
        super().__init__()
        self.inp = nn.Linear(dim, hidden)
        self.norm = nn.RMSNorm(hidden, eps=1e-6)
        self.outp = nn.Linear(hidden, out)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.inp(x)
        h = self.norm(h.float()).to(h.dtype)
        return self.outp(F.silu(h))
