"""R15 (ours, off in every preset): the actor also imitates replayed actions that beat its own value.

On a real replay window the λ-return of the recorded rewards, bootstrapped with the target critic, is compared
with the critic's value of the state the action was taken in; where the recorded action sequence did better
than the current policy is expected to (advantage > 0), the actor raises its log-probability. This is
self-imitation learning (Oh et al., ICML 2018: the return of the recorded sequence against V, weighted by
max(0, R − V)) with the binary weight 1[A > 0] of Critic Regularized Regression (Wang et al., NeurIPS 2020),
whose advantage comes from a learned Q instead. With R13's oracle episodes in the replay it pulls the actor
towards the oracle's actions wherever the critic says they beat its own; elsewhere it is self-imitation.
"""

from __future__ import annotations

import torch
from torch import nn

from sold_agent.behavior.actor import replay_policy
from sold_agent.behavior.returns import lambda_returns


def replay_advantages(rewards: torch.Tensor, values: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """rewards (B, K): the recorded rewards on reaching frames c .. c + K − 1; values (B, K + 1): the target
    critic at frames c − 1 .. c + K − 1. -> advantages (B, K) of the actions taken at frames c − 1 .. c + K − 2:
    A_k = R^λ_k − v_k, with R^λ the λ-return of ``lambda_returns`` on the recorded rewards."""
    if values.shape[1] != rewards.shape[1] + 1:
        raise ValueError(f"need one value more than rewards per row, got {values.shape} and {rewards.shape}")
    return lambda_returns(rewards, values[:, 1:], gamma, lam) - values[:, :-1]


def replay_log_probs(
    actor: nn.Module, slots: torch.Tensor, actions: torch.Tensor, context: int, window: int
) -> torch.Tensor:
    """slots (B, T, N, D), actions (B, T, A) with actions[:, j] leading to frame j. -> (B, T − C) log π of the
    recorded action at each frame t = C − 1 .. T − 2 given the window's frames up to t (at most the last
    ``window``, R6; all of them with 0)."""
    return replay_policy(actor, slots, context - 1, window).log_prob(actions[:, context:])


def replay_actor_loss(log_probs: torch.Tensor, advantages: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
    """L = −mean(1[A > 0]·log π(a_recorded)) over every (row, frame) of log_probs, advantages (B, K)."""
    better = (advantages.detach() > 0).float()
    loss = -(better * log_probs).mean()
    return loss, {
        "train/actor_replay_loss": loss.item(),
        "actor/replay_better_share": better.mean().item(),
        "actor/replay_advantage": advantages.detach().mean().item(),
    }
