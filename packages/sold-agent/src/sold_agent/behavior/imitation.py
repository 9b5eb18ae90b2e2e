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

R21 (ours, off in every preset): ``OracleWindows`` draws R18's cloning windows at the oracle's steps.

R23 (ours, off in every preset; privileged): the loop asks the oracle at every step what it would do, whoever
acts (``LoopConfig.oracle_advice``), and the replay keeps that answer. The loss is then R17's at every step,
the actor's own, the random ones and the decoys' included, against the oracle's answer in place of the action
taken: DAgger's relabelling (Ross, Gordon and Bagnell, AISTATS 2011). Why: a Reach-Distinct actor cloned on
the oracle's own steps moves in the first 2-3 steps and then holds still wherever it is; 3-5 cm from the
target its mean action is 0.05 long where the oracle's is 0.76, pointing away from it (cosine -0.3), since
the oracle's episodes never leave the target once there (results/sold_state_r23_reach). Where its first
moves land a few cm off, it stays there: 25 of its 30 failures in 100 episodes touched the target and then
drifted 5-10 cm away, outside the 5 cm success radius.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from sold_agent.config import LearnConfig
from sold_agent.data.replay import ReplayBuffer, Window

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


def oracle_window_length(learn: LearnConfig) -> int:
    """R21's window length: the actor's history (R6) plus the entry whose action it imitates; the training
    window's length where the actor sees all of it (actor_window 0)."""
    return learn.actor_window + 1 if learn.actor_window else learn.seq_len


class OracleWindows:
    """R21 (ours, off in every preset): R18's cloning windows drawn around the oracle's steps.

    R18 draws its windows uniformly from the replay, as the world model's are: on Reach the oracle's
    episodes are a third of the seed steps and its sphere is chosen in their first 2-3 steps, so few windows
    hold the choice (results/sold_state_r19_d640: 640 demonstrations cloned in the run gave 5 %, the same
    640 alone offline 30 %). Here every oracle step of the replay (entries 1.. of an episode whose flag is
    set) is a candidate, drawn uniformly, or a moving step (R19's MOVING) ``draw_weight`` times as often,
    and its window is the ``length`` entries that end at it, or the first ``length`` of its episode where
    it lies closer to the start. With ``length`` = the actor's window (R6) + 1 the step's frame sees as much
    history as when the actor acted, and a window at the episode's start sees exactly what the actor saw.
    R17's loss then runs on the window unchanged (R19's weights included): it also fits the window's other
    oracle steps, those before the drawn one with less history (for a 5-entry window in a 25-step oracle
    episode, step k is fitted from the windows of 4, 5, 6, 7 draws for k = 1..4, of 4 in the middle and of
    3, 2, 1 for the last three steps). The run draws uniformly (draw_weight 1): offline, drawing the moving
    steps 10 times as often touched the target as often but stayed on it less (results/sold_state_r21_reach).

    R23: where the replay holds the oracle's answers, every step (entries 1.. of every episode) is a
    candidate, its answer deciding whether it moves.

    The candidates are read once, at construction: build it on the replay that is then sampled (R18's
    cloning runs at one training point, on a replay that does not change meanwhile)."""

    def __init__(self, replay: ReplayBuffer, length: int, draw_weight: float = 1.0) -> None:
        if length < 2:
            raise ValueError(f"an imitation window needs >= 2 entries, got {length}")
        if not (math.isfinite(draw_weight) and draw_weight > 0):  # an infinite weight breaks the draw
            raise ValueError(f"draw_weight must be finite and > 0, got {draw_weight}")
        if "oracle" not in replay.arrays:
            raise ValueError("OracleWindows needs a replay with oracle flags (R17)")
        self.replay, self.length = replay, length
        advised = "advice" in replay.arrays  # R23: every step is labelled
        targets = replay.arrays["advice" if advised else "action"]
        rows, weights = [], []
        for start, n in replay.episodes:
            if n < length:
                continue
            index = (start + np.arange(n)) % replay.capacity
            # entry 0 is the reset, never acted
            steps = np.arange(1, n) if advised else np.flatnonzero(replay.arrays["oracle"][index[1:]]) + 1
            if steps.size == 0:
                continue
            first = np.clip(steps - (length - 1), 0, n - length)  # the window ends at the step, or starts at 0
            rows.append(index[first[:, None] + np.arange(length)])
            moving = np.linalg.norm(targets[index[steps], :3], axis=1) >= MOVING
            weights.append(np.where(moving, draw_weight, 1.0))
        if not rows:
            raise ValueError(f"the replay holds no oracle step in an episode of >= {length} entries")
        self.rows = np.concatenate(rows)  # (candidates, length) ring indices
        self.weights = torch.as_tensor(np.concatenate(weights))  # (candidates,) float64

    def __len__(self) -> int:
        return len(self.rows)

    def sample(self, batch: int, generator: torch.Generator) -> Window:
        """``batch`` windows (B = batch, T = length), candidates drawn with replacement by weight."""
        picks = torch.multinomial(self.weights, batch, replacement=True, generator=generator)
        return self.replay.window(self.rows[picks.numpy()])
