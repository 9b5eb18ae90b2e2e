"""The paper's rewards and success criteria (appendix "Environments"), written once with named constants.

Rewards are per simulator step; an agent step sums them over the action repeat (envs.md §5). Every
term carries its weight, so a reward is exactly the sum of its terms.
"""

from __future__ import annotations

import math

import numpy as np

T1 = 20.0  # t_1: steepness of the target / goal term
T2 = 10.0  # t_2: steepness of the gripper-to-block term
D_M = 0.05  # d_m: success radius in metres (strict <)
GOAL_WEIGHT = 0.9  # Push/Pick: weight of the block-to-goal term
GRIP_WEIGHT = 0.1  # Push/Pick: weight of the gripper-to-block term


def _dist(a: np.ndarray, b: np.ndarray) -> float:
    return float(math.dist(a, b))


def reach_terms(grip: np.ndarray, target: np.ndarray) -> dict[str, float]:
    """Reach: r = exp(-t1 ||p_e - p_t||)."""
    return {"reach": math.exp(-T1 * _dist(grip, target))}


def manipulate_terms(grip: np.ndarray, block: np.ndarray, goal: np.ndarray) -> dict[str, float]:
    """Push/Pick: r = 0.9 exp(-t1 ||p_c - p_t||) + 0.1 exp(-t2 ||p_e - p_c||)."""
    return {
        "goal": GOAL_WEIGHT * math.exp(-T1 * _dist(block, goal)),
        "grip": GRIP_WEIGHT * math.exp(-T2 * _dist(grip, block)),
    }


def is_success(position: np.ndarray, goal: np.ndarray) -> bool:
    """||position - goal|| < d_m: the gripper at the target (Reach) or the block at the goal (Push/Pick)."""
    return _dist(position, goal) < D_M


def sparse_terms(success: bool) -> dict[str, float]:
    """The sparse variant (decision E12): 0 on success, -1 otherwise."""
    return {"sparse": 0.0 if success else -1.0}
