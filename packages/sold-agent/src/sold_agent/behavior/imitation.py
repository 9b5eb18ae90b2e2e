"""R17 (ours, off in every preset): the actor's mean also regresses onto the oracle's recorded actions.

With R12/R13/R16 the replay holds steps the env's scripted oracle played (its own episodes and the first
steps of hand-off episodes), each flagged when it was stored. On a replay window the actor sees the real
slots up to each frame, as when acting, and its mean action is pulled towards the oracle's action at the
frames where the oracle acted: L = Σ m_t·‖μ(s_≤t) − a_t‖² / Σ m_t, the squared error summed over the action's
dimensions. This is the behaviour-cloning term of TD3+BC (Fujimoto and Gu, NeurIPS 2021), added to an actor
loss whose return term is already normalised by S, on demonstrations gathered as MoDem does (Hansen et al.,
ICLR 2023: model-based RL seeded with and oversampling demonstrations). It leaves the actor's spread to the
entropy term. Runs with it learn from the oracle's actions, not from the reward alone, and are marked so.

R19 (ours, off in every preset): the oracle's moving steps, whose action moves the gripper (the norm of its
first three entries ≥ MOVING), count ``moving_weight`` times: L = Σ w_t·‖μ − a_t‖² / Σ w_t with
w_t = m_t·(1 + (W − 1)·[‖a_t,xyz‖ ≥ MOVING]). On Reach the oracle moves in its first 2-3 steps and holds
still for the other ~22 (results/sold_state_r18_reach/oracle_actions.json: 86 % of its steps are near-zero
actions), so with W = 1 the loss is mostly about holding still, and the few steps that choose the sphere
weigh little.
"""

from __future__ import annotations

import torch

MOVING = 0.2  # R19: an action moves the gripper when the norm of its first three entries reaches this


def oracle_bc_loss(
    means: torch.Tensor, actions: torch.Tensor, oracle: torch.Tensor, moving_weight: float = 1.0
) -> tuple[torch.Tensor, dict[str, float]]:
    """means, actions (B, K, A): the actor's mean at frames t and the recorded action taken there; oracle
    (B, K) bool, whether the oracle took it. -> (Σ w·‖μ − a‖² / max(1, Σ w), metrics), w = m but for R19's
    weight: the mean over the oracle's steps, whatever their share of the batch (so its weight does not fall
    as they get rarer), and 0 where no step is the oracle's, so a batch of the actor's own steps adds
    nothing. The error is logged only for batches that hold an oracle step, so that those zeros do not pull
    its curve down. R19: with MOVING_WEIGHT W ≠ 1 an oracle step whose action moves the gripper counts W times."""
    if not moving_weight > 0:  # also refuses nan
        raise ValueError(f"moving_weight must be > 0, got {moving_weight}")
    mask = oracle.float()
    if moving_weight != 1.0:
        moving = actions[..., :3].norm(dim=-1) >= MOVING  # (B, K)
        mask = mask * (1.0 + (moving_weight - 1.0) * moving.float())
    squared = ((means - actions) ** 2).sum(-1)  # (B, K)
    loss = (mask * squared).sum() / mask.sum().clamp_min(1.0)
    metrics = {"actor/bc_share": oracle.float().mean().item()}  # the share of oracle steps, unweighted
    if mask.sum() > 0:
        metrics["train/actor_bc_loss"] = loss.item()
    return loss, metrics
