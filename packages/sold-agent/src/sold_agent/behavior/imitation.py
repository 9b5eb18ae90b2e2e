"""R17 (ours, off in every preset): the actor's mean also regresses onto the oracle's recorded actions.

With R12/R13/R16 the replay holds steps the env's scripted oracle played (its own episodes and the first
steps of hand-off episodes), each flagged when it was stored. On a replay window the actor sees the real
slots up to each frame, as when acting, and its mean action is pulled towards the oracle's action at the
frames where the oracle acted: L = Σ m_t·‖μ(s_≤t) − a_t‖² / Σ m_t, the squared error summed over the action's
dimensions. This is the behaviour-cloning term of TD3+BC (Fujimoto and Gu, NeurIPS 2021), added to an actor
loss whose return term is already normalised by S, on demonstrations gathered as MoDem does (Hansen et al.,
ICLR 2023: model-based RL seeded with and oversampling demonstrations). It leaves the actor's spread to the
entropy term. Runs with it learn from the oracle's actions, not from the reward alone, and are marked so.
"""

from __future__ import annotations

import torch


def oracle_bc_loss(
    means: torch.Tensor, actions: torch.Tensor, oracle: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """means, actions (B, K, A): the actor's mean at frames t and the recorded action taken there; oracle
    (B, K) bool, whether the oracle took it. -> (Σ m·‖μ − a‖² / max(1, Σ m), metrics): the mean over the
    oracle's steps, whatever their share of the batch (so its weight does not fall as they get rarer), and
    0 where no step is the oracle's, so a batch of the actor's own steps adds nothing. The error is logged
    only for batches that hold an oracle step, so that those zeros do not pull its curve down."""
    mask = oracle.float()
    squared = ((means - actions) ** 2).sum(-1)  # (B, K)
    loss = (mask * squared).sum() / mask.sum().clamp_min(1.0)
    metrics = {"actor/bc_share": mask.mean().item()}
    if mask.sum() > 0:
        metrics["train/actor_bc_loss"] = loss.item()
    return loss, metrics
