"""The actor: a SAT over the slot history and a Gaussian head (agent.md §6.2)."""

from __future__ import annotations

import torch
from torch import nn
from torch.distributions import Independent, Normal

from sold_agent.nn.slot_aggregation import SlotAggregationTransformer
from sold_agent.nn.transformer import MLPHead

MIN_STD, MAX_STD = 0.1, 1.0


def gaussian(head_output: torch.Tensor) -> Independent:
    """(…, 2A) -> Independent(Normal(tanh(m), 0.9·σ(s + 2) + 0.1), 1). mean = tanh(m), no clamp (A5)."""
    m, s = head_output.chunk(2, dim=-1)
    std = (MAX_STD - MIN_STD) * torch.sigmoid(s + 2.0) + MIN_STD
    return Independent(Normal(torch.tanh(m), std), 1)


class Actor(nn.Module):
    def __init__(
        self,
        slot_dim: int,
        action_dim: int,
        dim: int,
        heads: int,
        layers: int,
        ffn: int,
        registers: int,
        head_hidden: int,
    ) -> None:
        super().__init__()
        self.sat = SlotAggregationTransformer(slot_dim, dim, heads, layers, ffn, registers)
        self.head = MLPHead(dim, head_hidden, 2 * action_dim)

    def forward(self, slots: torch.Tensor, start: int | None = None) -> Independent:
        """slots (B, T, N, D) -> the action distribution for each step start..T−1 (default: the last one),
        batch shape (B, T − start)."""
        start = slots.shape[1] - 1 if start is None else start
        embedding, _ = self.sat(slots, start)
        return gaussian(self.head(embedding))

    def act(self, slots: torch.Tensor, mode: str) -> torch.Tensor:
        """The action at the last step of the history slots (B, T, N, D) -> (B, A) in [−1, 1].
        'train': a sample; 'eval': the mean (agent.md §10)."""
        dist = self(slots)
        if mode == "train":
            action = dist.sample()
        elif mode == "eval":
            action = dist.mean
        else:
            raise ValueError(f"mode must be 'train' or 'eval', got {mode!r}")
        return action[:, -1].clamp(-1.0, 1.0)


def replay_policy(actor: nn.Module, slots: torch.Tensor, first: int, window: int) -> Independent:
    """slots (B, T, N, D) of a replay window -> the actor's distribution at each frame t = first .. T − 2,
    batch shape (B, T − 1 − first), given the window's frames up to t (at most the last ``window``, R6; all
    of them with 0). A frame near the window's start sees fewer frames than the actor saw when acting there,
    mid-episode."""
    t_len = slots.shape[1]
    if window <= 0:  # the SAT is block-causal over steps: step t's output sees frames 0 .. t only
        return actor(slots[:, :-1], start=first)
    means, stds = [], []
    for t in range(first, t_len - 1):
        seen = slots[:, max(0, t - window + 1) : t + 1]
        dist = actor(seen, start=seen.shape[1] - 1)
        means.append(dist.mean[:, 0])
        stds.append(dist.stddev[:, 0])
    return Independent(Normal(torch.stack(means, dim=1), torch.stack(stds, dim=1)), 1)
