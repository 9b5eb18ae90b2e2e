"""Percentile return normalisation (agent.md §8.4)."""

from __future__ import annotations

import torch


class ReturnNormalizer:
    """EMAs (decay 0.99, starting at 0) of the 5 % and 95 % quantiles of the returns; scale = max(1, high − low)."""

    def __init__(self, decay: float = 0.99, low_q: float = 0.05, high_q: float = 0.95) -> None:
        self.decay, self.low_q, self.high_q = decay, low_q, high_q
        self.low = torch.zeros(())
        self.high = torch.zeros(())

    def update(self, returns: torch.Tensor) -> None:
        """Fold one batch of (detached) returns into the EMAs; call once per update."""
        flat = returns.detach().flatten().float().cpu()
        quantiles = torch.quantile(flat, torch.tensor([self.low_q, self.high_q]))
        self.low = self.decay * self.low + (1.0 - self.decay) * quantiles[0]
        self.high = self.decay * self.high + (1.0 - self.decay) * quantiles[1]

    @property
    def scale(self) -> float:
        return max(1.0, float(self.high - self.low))

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"low": self.low.clone(), "high": self.high.clone()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.low, self.high = state["low"].clone(), state["high"].clone()
