"""λ-returns and discount weights (agent.md §8.2, §8.3), as pure functions."""

from __future__ import annotations

import torch


def lambda_returns(rewards: torch.Tensor, values: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """rewards, values (B, H): r̂_k and v̂_k of the frame after imagined step k. -> returns (B, H).

    R_H := v̂_{H-1};  R_k = r̂_k + γ·((1 − λ)·v̂_k + λ·R_{k+1}). No continuation flags: episodes only truncate.
    """
    if rewards.shape != values.shape or rewards.dim() != 2:
        raise ValueError(f"need rewards and values of the same (B, H) shape, got {rewards.shape}, {values.shape}")
    returns = []
    following = values[:, -1]
    for k in range(rewards.shape[1] - 1, -1, -1):
        following = rewards[:, k] + gamma * ((1.0 - lam) * values[:, k] + lam * following)
        returns.append(following)
    return torch.stack(returns[::-1], dim=1)


def discount_weights(horizon: int, gamma: float) -> torch.Tensor:
    """(1, H): γ^k, k = 0..H−1."""
    return (gamma ** torch.arange(horizon, dtype=torch.float32))[None]
