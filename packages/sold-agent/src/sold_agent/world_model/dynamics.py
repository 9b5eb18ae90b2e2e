"""OCVP-Seq action-conditional dynamics over slots (agent.md §4, decision A7)."""

from __future__ import annotations

import math

import torch
from torch import nn

from sold_agent.nn.transformer import OCVPBlock


def sinusoidal_encoding(length: int, dim: int) -> torch.Tensor:
    """(length, dim) sin/cos temporal encoding with base 10000."""
    position = torch.arange(length, dtype=torch.float32)[:, None]
    frequency = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    encoding = torch.zeros(length, dim)
    encoding[:, 0::2] = torch.sin(position * frequency)
    encoding[:, 1::2] = torch.cos(position * frequency)
    return encoding


class OCVPSeq(nn.Module):
    def __init__(
        self,
        slot_dim: int,
        action_dim: int,
        dim: int,
        heads: int,
        layers: int,
        ffn: int,
        max_length: int = 18,
        dropout: float = 0.1,
        zero_init_output: bool = False,
    ) -> None:
        super().__init__()
        self.max_length = max_length
        self.project = nn.Linear(slot_dim, dim)
        self.action = nn.Linear(action_dim, dim)
        self.register_buffer("encoding", sinusoidal_encoding(max_length, dim), persistent=False)
        self.dropout = nn.Dropout(dropout)
        self.object_blocks = nn.ModuleList(OCVPBlock(dim, heads, ffn, dropout) for _ in range(layers))
        self.time_blocks = nn.ModuleList(OCVPBlock(dim, heads, ffn, dropout) for _ in range(layers))
        self.output = nn.Linear(dim, slot_dim)
        if zero_init_output:  # R1: start as "copy the last slots" (the residual below then adds 0)
            nn.init.zeros_(self.output.weight)
            nn.init.zeros_(self.output.bias)

    def forward(self, slots: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """slots (B, T, N, D), actions (B, T, A) with actions[:, j] applied at frame j -> (B, T, N, D):
        output j predicts the slots of frame j + 1."""
        b, t, n, _ = slots.shape
        if t > self.max_length:
            raise ValueError(f"a window of {t} steps exceeds the dynamics' maximum of {self.max_length}")
        tokens = torch.cat([self.project(slots), self.action(actions)[:, :, None]], dim=2)  # (B, T, N+1, dim)
        x = self.dropout(tokens + self.encoding[:t, None])
        d = x.shape[-1]
        for object_block, time_block in zip(self.object_blocks, self.time_blocks, strict=True):
            x = object_block(x.reshape(b * t, n + 1, d)).view(b, t, n + 1, d)
            x = time_block(x.transpose(1, 2).reshape(b * (n + 1), t, d)).view(b, n + 1, t, d).transpose(1, 2)
        return self.output(x[:, :, :n]) + slots

    def rollout(self, slots: torch.Tensor, actions: torch.Tensor, steps: int, num_context: int) -> torch.Tensor:
        """Autoregressive prediction (agent.md §4.2). slots (B, ≥ num_context, N, D); actions (B, ≥ num_context +
        steps − 1, A), actions[:, j] applied at frame j. -> (B, steps, N, D), predictions for frames
        num_context .. num_context + steps − 1, each step recomputing the whole window (last 18 at most)."""
        buffer = slots[:, :num_context]
        predictions = []
        for t in range(num_context, num_context + steps):
            window = buffer[:, -self.max_length :]
            acted = actions[:, max(0, t - window.shape[1]) : t]
            prediction = self(window, acted)[:, -1:]
            predictions.append(prediction)
            buffer = torch.cat([buffer, prediction], dim=1)[:, -self.max_length :]
        return torch.cat(predictions, dim=1)
