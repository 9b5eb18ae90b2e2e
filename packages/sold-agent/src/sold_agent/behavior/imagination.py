"""Latent imagination (agent.md §8.1): the actor drives the dynamics model from the end of the context."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

import torch
from torch import nn


@contextmanager
def frozen(*modules: nn.Module):
    """Parameters without gradients inside the block (activations still carry them)."""
    params = [p for m in modules for p in m.parameters()]
    states = [p.requires_grad for p in params]
    for p in params:
        p.requires_grad_(False)
    try:
        yield
    finally:
        for p, state in zip(params, states, strict=True):
            p.requires_grad_(state)


@dataclass
class Rollout:
    slots: torch.Tensor  # (B, C + H, N, D): the context, then the imagined frames (with gradients, unless R14)
    actions: torch.Tensor  # (B, H, A) imagined actions as the dynamics got them, at frames C − 1 .. C + H − 2
    entropies: torch.Tensor  # (B, H)
    samples: torch.Tensor  # (B, H, A) the actor's samples before R10's clip (= actions without it)
    log_probs: torch.Tensor | None  # (B, H) log π(sample_k | history), actor gradients only; R14 only, else None


def imagine(
    dynamics: nn.Module,
    actor: nn.Module,
    slots: torch.Tensor,
    actions: torch.Tensor,
    horizon: int,
    actor_window: int = 0,
    clamp_actions: bool = False,
    pathwise: bool = True,
) -> Rollout:
    """slots (B, C, N, D) real context (detached), actions (B, C − 1, A) applied at frames 0..C−2.

    Step k: the actor sees the (detached) history, its last ``actor_window`` frames if that is > 0 (R6),
    and samples a_k with rsample at frame C − 1 + k; the dynamics predict frame C + k from their window
    (the last max_length frames). Gradients flow a_k → dynamics → later frames. With ``clamp_actions``
    (R10) the dynamics get the action clipped to [−1, 1], as the env clips it; entropies are unchanged.
    Without ``pathwise`` (R14, the REINFORCE estimator) the samples carry no gradient and the dynamics run
    without autograd: only the log-probabilities and entropies reach the actor.
    """
    z, acted = slots, actions
    taken, entropies, samples, log_probs = [], [], [], []
    for _ in range(horizon):
        seen = z.detach() if actor_window <= 0 else z.detach()[:, -actor_window:]
        dist = actor(seen, start=seen.shape[1] - 1)  # batch shape (B, 1)
        sample = dist.rsample() if pathwise else dist.sample()  # (B, 1, A), unclamped (reference)
        action = sample.clamp(-1.0, 1.0) if clamp_actions else sample
        entropies.append(dist.entropy()[:, 0])
        if not pathwise:  # only the score function reads them
            log_probs.append(dist.log_prob(sample.detach())[:, 0])
        taken.append(action[:, 0])
        samples.append(sample[:, 0])
        acted = torch.cat([acted, action], dim=1)
        with torch.set_grad_enabled(pathwise and torch.is_grad_enabled()):
            z = torch.cat([z, dynamics.rollout(z, acted, steps=1, num_context=z.shape[1])], dim=1)
    stack = lambda items: torch.stack(items, 1)  # noqa: E731
    return Rollout(z, stack(taken), stack(entropies), stack(samples), None if pathwise else stack(log_probs))
