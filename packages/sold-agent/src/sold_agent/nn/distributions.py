"""Output distributions of the reward model and critic (agent.md §6.1): symlog two-hot over 255 bins."""

from __future__ import annotations

import torch
import torch.nn.functional as F

NUM_BINS = 255
BIN_LIMIT = 20.0


def symlog(x: torch.Tensor) -> torch.Tensor:
    """sign(x)·ln(1 + |x|)."""
    return torch.sign(x) * torch.log1p(x.abs())


def symexp(x: torch.Tensor) -> torch.Tensor:
    """sign(x)·(exp(|x|) − 1), the inverse of symlog."""
    return torch.sign(x) * torch.expm1(x.abs())


def symmetric_bins(num_bins: int = NUM_BINS, limit: float = BIN_LIMIT) -> torch.Tensor:
    """linspace(−limit, limit, num_bins) built from one half, so that bins[i] == −bins[-1 - i] exactly."""
    if num_bins % 2 == 0 or num_bins < 3:
        raise ValueError(f"need an odd number of bins >= 3, got {num_bins}")
    half = torch.linspace(0.0, limit, num_bins // 2 + 1)
    return torch.cat([-half.flip(0)[:-1], half])


class TwoHot:
    """A categorical over symlog-spaced bins. logits (..., K).

    ``mean`` reads symexp(softmax(logits)ᵀ·b) (decision A4), summed in mirrored pairs so that uniform
    logits give exactly 0. ``log_prob(x)`` is the negative cross-entropy against x's two-hot encoding.
    """

    def __init__(self, logits: torch.Tensor, bins: torch.Tensor) -> None:
        if logits.shape[-1] != bins.shape[0]:
            raise ValueError(f"{logits.shape[-1]} logits for {bins.shape[0]} bins")
        self.logits = logits
        self.bins = bins.to(logits.device, logits.dtype)

    @property
    def mean(self) -> torch.Tensor:
        """(..., 1)."""
        probs = self.logits.softmax(dim=-1)
        k = self.bins.shape[0] // 2
        # b[k + j] = −b[k − j]: p[k+j]·b[k+j] + p[k−j]·b[k−j] = b[k+j]·(p[k+j] − p[k−j]), exactly 0 if equal
        upper = probs[..., k + 1 :]
        lower = probs[..., :k].flip(-1)
        return symexp(((upper - lower) * self.bins[k + 1 :]).sum(dim=-1, keepdim=True))

    def target(self, x: torch.Tensor) -> torch.Tensor:
        """The two-hot encoding of values x (...) -> (..., K)."""
        y = symlog(x)
        count = self.bins.shape[0]
        raw = torch.bucketize(y, self.bins, right=True) - 1  # (#bins <= y) - 1
        below = raw.clamp(0, count - 1)
        above = (raw + 1).clamp(0, count - 1)
        d_below = (self.bins[below] - y).abs()
        d_above = (self.bins[above] - y).abs()
        same = below == above
        total = torch.where(same, torch.ones_like(y), d_below + d_above)
        w_below = torch.where(same, torch.ones_like(y), d_above / total)
        w_above = torch.where(same, torch.zeros_like(y), 1.0 - w_below)
        return F.one_hot(below, count) * w_below[..., None] + F.one_hot(above, count) * w_above[..., None]

    def log_prob(self, x: torch.Tensor) -> torch.Tensor:
        """x (...) -> (...)."""
        return (self.target(x) * self.logits.log_softmax(dim=-1)).sum(dim=-1)
