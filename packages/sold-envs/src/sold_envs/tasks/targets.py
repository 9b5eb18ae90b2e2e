"""Target rules: which colours the objects get, and hence which object is the target (envs.md §2.3).

Object 0 is always the target; objects 1..k are the distractors. A rule draws k+1 palette indices from
the env's generator and knows the distractor counts for which its target is well defined.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sold_envs.core.colors import DELTA_E_TO_RED, NON_RED, NUM_COLORS, RED


@dataclass(frozen=True)
class TargetRule:
    """Base class: ``assign(rng, k)`` returns (k+1,) palette indices, the target's first."""

    name: ClassVar[str]
    summary: ClassVar[str]
    default_distractors: ClassVar[tuple[int, int]]  # decision E2
    allowed_distractors: ClassVar[tuple[int, int]]  # where the target is unambiguous

    def assign(self, rng: np.random.Generator, k: int) -> np.ndarray:
        raise NotImplementedError

    def extra_info(self, colors: np.ndarray) -> dict[str, np.ndarray]:
        """Rule-specific ``info`` entries for objects with palette indices ``colors``."""
        return {}


@dataclass(frozen=True)
class Specific(TargetRule):
    """The target is red; distractors take other colours, distinct unless ``distinct`` is False."""

    distinct: bool = True  # False: independent draws with replacement, as the reference code (E3)
    name: ClassVar[str] = "specific"
    summary: ClassVar[str] = "the red object"
    default_distractors: ClassVar[tuple[int, int]] = (0, 4)
    allowed_distractors: ClassVar[tuple[int, int]] = (0, 4)

    def assign(self, rng: np.random.Generator, k: int) -> np.ndarray:
        others = rng.choice(np.array(NON_RED), size=k, replace=not self.distinct)
        return np.concatenate([[RED], others]).astype(int)


@dataclass(frozen=True)
class SpecificRelative(TargetRule):
    """k+1 distinct colours; the reddest (smallest CIEDE2000 distance to pure red) marks the target."""

    name: ClassVar[str] = "specific_relative"
    summary: ClassVar[str] = "the reddest object (CIEDE2000)"
    default_distractors: ClassVar[tuple[int, int]] = (0, 4)
    allowed_distractors: ClassVar[tuple[int, int]] = (0, 4)

    def assign(self, rng: np.random.Generator, k: int) -> np.ndarray:
        drawn = rng.choice(NUM_COLORS, size=k + 1, replace=False)
        reddest = int(np.argmin(DELTA_E_TO_RED[drawn]))  # the palette's distances are all distinct
        return np.concatenate([drawn[reddest : reddest + 1], np.delete(drawn, reddest)]).astype(int)

    def extra_info(self, colors: np.ndarray) -> dict[str, np.ndarray]:
        return {"delta_e_to_red": DELTA_E_TO_RED[colors]}


@dataclass(frozen=True)
class Distinct(TargetRule):
    """Odd one out: the target has one colour, every distractor shares another."""

    name: ClassVar[str] = "distinct"
    summary: ClassVar[str] = "the odd one out"
    default_distractors: ClassVar[tuple[int, int]] = (2, 4)
    allowed_distractors: ClassVar[tuple[int, int]] = (2, 4)

    def assign(self, rng: np.random.Generator, k: int) -> np.ndarray:
        target, shared = rng.choice(NUM_COLORS, size=2, replace=False)
        return np.array([target] + [shared] * k, dtype=int)


@dataclass(frozen=True)
class DistinctGroups(TargetRule):
    """Odd one out among groups: distractors alternate between two colours, colour counts {1, 2, 2}."""

    name: ClassVar[str] = "distinct_groups"
    summary: ClassVar[str] = "the one object whose colour appears once, among pairs"
    default_distractors: ClassVar[tuple[int, int]] = (4, 4)
    allowed_distractors: ClassVar[tuple[int, int]] = (4, 4)

    def assign(self, rng: np.random.Generator, k: int) -> np.ndarray:
        target, even, odd = rng.choice(NUM_COLORS, size=3, replace=False)
        return np.array([target] + [even if i % 2 == 0 else odd for i in range(k)], dtype=int)


TARGET_RULES: dict[str, type[TargetRule]] = {
    rule.name: rule for rule in (Specific, SpecificRelative, Distinct, DistinctGroups)
}
