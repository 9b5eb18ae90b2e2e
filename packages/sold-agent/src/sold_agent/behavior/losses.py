"""Actor and critic losses (agent.md §8.5, §8.6) as pure functions -> (loss, metrics)."""

from __future__ import annotations

import torch

from sold_agent.nn.distributions import TwoHot


def actor_loss(
    returns: torch.Tensor,
    baseline: torch.Tensor,
    entropies: torch.Tensor,
    weights: torch.Tensor,
    scale: float,
    entropy_weight: float,
    log_probs: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, float]]:
    """returns R, baseline v_targ, entropies (B, H); weights γ^k (1, H).

    'dynamics' estimator (``log_probs`` None; paper): L = −mean(w·(R − v_targ)/S) over k < H − 1
    −  η·mean(w·H) over all k, each step's entropy weighted by its own w_k (decision A5; the reference
    broadcast (B, H, 1) against (1, H)). The gradient flows from R back through the imagined dynamics.

    'reinforce' estimator (R14, ``log_probs`` (B, H) of the sampled actions): the advantage is held
    constant and weighs the log-probability of the action taken at step k, L = −mean(w·sg((R − v_targ)/S)
    ·log π(a_k)) over k < H − 1, with the same entropy term (the score-function form of DreamerV3's actor
    loss, Hafner et al. 2023, section "Actor Learning"). R_k is the return after a_k, v_targ the value of
    the state a_k was taken in.
    """
    advantage = (returns[:, :-1] - baseline[:, :-1].detach()) / scale
    if log_probs is not None:
        advantage = advantage.detach() * log_probs[:, :-1]
    return_loss = -(weights[:, :-1] * advantage).mean()
    entropy_loss = -(weights * entropies).mean()
    loss = return_loss + entropy_weight * entropy_loss
    return loss, {
        "train/actor_loss": loss.item(),
        "train/actor_return_loss": return_loss.item(),
        "train/actor_entropy_loss": entropy_weight * entropy_loss.item(),
    }


def critic_loss(
    values: TwoHot, returns: torch.Tensor, target_values: torch.Tensor, weights: torch.Tensor, regularizer: float
) -> tuple[torch.Tensor, dict[str, float]]:
    """values: the critic's distribution (B, H, 255) for the states the returns belong to; returns, target
    values (B, H) detached targets. L = mean(w·−log p(R)) + reg·mean(w·−log p(v_targ))."""
    return_loss = -(weights * values.log_prob(returns.detach())).mean()
    regularization = -(weights * values.log_prob(target_values.detach())).mean()
    loss = return_loss + regularizer * regularization
    mse = ((values.mean.squeeze(-1) - returns.detach()) ** 2).mean()
    return loss, {
        "train/critic_loss": loss.item(),
        "train/critic_return_loss": return_loss.item(),
        "train/critic_target_regularization_loss": regularizer * regularization.item(),
        "train/return_mse_loss": mse.item(),
    }
