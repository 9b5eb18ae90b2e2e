"""The corrector: Slot Attention (agent.md §2.3). Attention is returned, never stored on the module."""

from __future__ import annotations

import math

import torch
from torch import nn

EPS = 1e-8  # added to the slot-softmax before the per-slot renormalisation (reference)
GRADIENTS = ("full", "last", "straight_through")


class SlotAttention(nn.Module):
    def __init__(self, feature_dim: int, slot_dim: int) -> None:
        super().__init__()
        self.norm_input = nn.LayerNorm(feature_dim, eps=1e-3)
        self.norm_slots = nn.LayerNorm(slot_dim, eps=1e-3)
        self.norm_mlp = nn.LayerNorm(slot_dim, eps=1e-3)
        self.to_q = nn.Linear(slot_dim, slot_dim)
        self.to_k = nn.Linear(feature_dim, slot_dim)
        self.to_v = nn.Linear(feature_dim, slot_dim)
        self.gru = nn.GRUCell(slot_dim, slot_dim)
        self.mlp = nn.Sequential(nn.Linear(slot_dim, slot_dim), nn.ReLU(), nn.Linear(slot_dim, slot_dim))
        # Paper eq. 1: logits scaled by 1/sqrt(D), D the common q/k dimension (decision A6).
        self.scale = 1.0 / math.sqrt(slot_dim)

    def keys_values(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """features (B, L, F) -> k, v (B, L, D); computed once per frame, shared by all iterations."""
        x = self.norm_input(features)
        return self.to_k(x), self.to_v(x)

    def forward(
        self,
        keys: torch.Tensor,
        values: torch.Tensor,
        slots: torch.Tensor,
        iterations: int,
        gradient: str = "full",
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """keys, values (B, L, D), slots (B, N, D) -> slots (B, N, D), attention (B, N, L) of the last iteration.

        The attention sums to 1 over the slots at every location (before the eps). ``gradient`` (decision S4):
        'full' backpropagates through every iteration (the paper); 'last' detaches the slots before the last
        iteration, so gradients pass through that one only (implicit differentiation, Chang et al. 2022);
        'straight_through' also detaches them but adds ``init − init.detach()``, so the gradient of the last
        iteration's input reaches the slots this call started from (BO-QSA, Jia et al., ICLR 2023). With one
        iteration the three are the same.
        """
        if gradient not in GRADIENTS:
            raise ValueError(f"gradient must be one of {GRADIENTS}, got {gradient!r}")
        batch, num_slots, dim = slots.shape
        initial = slots
        attn = slots.new_empty(0)
        for iteration in range(iterations):
            if iteration == iterations - 1 and iterations > 1 and gradient != "full":
                slots = slots.detach()
                if gradient == "straight_through":
                    slots = slots + initial - initial.detach()
            previous = slots
            q = self.to_q(self.norm_slots(slots))
            logits = torch.einsum("bnd,bld->bnl", q, keys) * self.scale
            attn = logits.softmax(dim=1)  # competition between slots
            weights = attn + EPS
            weights = weights / weights.sum(dim=-1, keepdim=True)  # weighted mean over locations
            updates = torch.einsum("bnl,bld->bnd", weights, values)
            slots = self.gru(updates.reshape(-1, dim), previous.reshape(-1, dim)).view(batch, num_slots, dim)
            slots = slots + self.mlp(self.norm_mlp(slots))
        return slots, attn
