"""Attention masks for slot × time token grids (agent.md §5.2): block-causal over steps and ALiBi in time steps."""

from __future__ import annotations

import math

import torch


def alibi_slopes(heads: int) -> list[float]:
    """The reference's slopes: start^(h+1) with start = 2^(−2^(−(log2 n − 2))), i.e. 2^(−0.5) for 8 heads
    (the standard ALiBi has − 3 there). Head counts that are not powers of two interleave as standard ALiBi."""

    def power_of_two(n: int) -> list[float]:
        start = 2.0 ** (-(2.0 ** -(math.log2(n) - 2)))
        return [start ** (h + 1) for h in range(n)]

    if heads < 1:
        raise ValueError("need at least one head")
    if heads & (heads - 1) == 0:
        return power_of_two(heads)
    closest = 2 ** math.floor(math.log2(heads))
    return power_of_two(closest) + power_of_two(2 * closest)[0::2][: heads - closest]


def sat_mask(steps: int, num_slots: int, extra: int, slopes: list[float]) -> torch.Tensor:
    """Additive mask (heads, L, L), L = steps·(num_slots + extra), per-step tokens [slots, out, registers].

    Query i may see key j iff τ(j) ≤ τ(i), and an out/register key only from its own step. Allowed entries
    carry the ALiBi bias slope_h·τ(j) (key-position form: the row constant slope_h·τ(i) cancels in the
    softmax), so all tokens of one step share a position.
    """
    per_step = num_slots + extra
    tau = torch.arange(steps).repeat_interleave(per_step)  # (L,)
    is_extra = (torch.arange(steps * per_step) % per_step) >= num_slots
    future = tau[None, :] > tau[:, None]
    hidden_extra = (tau[None, :] < tau[:, None]) & is_extra[None, :]
    blocked = future | hidden_extra  # (L, L)
    bias = torch.tensor(slopes)[:, None, None] * tau[None, None, :].float()  # (heads, 1, L)
    return bias.expand(len(slopes), tau.numel(), tau.numel()).masked_fill(blocked[None], float("-inf"))
