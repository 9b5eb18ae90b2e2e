"""The eight registered SOLD tasks (decision E1) as data: family x target rule."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

FAMILIES = {
    "reach": "sold_envs.tasks.reach:ReachEnv",
    "push": "sold_envs.tasks.manipulate:PushEnv",
    "pick": "sold_envs.tasks.manipulate:PickEnv",
}


@dataclass(frozen=True)
class TaskSpec:
    """One registered id: ``gymnasium.make(id)`` builds ``FAMILIES[family]`` with ``target``."""

    id: str
    paper_name: str
    reference_name: str  # the task's name in the reference suite (multi-object-fetch)
    family: str
    target: str
    description: str
    tags: tuple[str, ...] = field(default=())

    @property
    def entry_point(self) -> str:
        return FAMILIES[self.family]

    @property
    def kwargs(self) -> dict[str, Any]:
        return {"target": self.target}

    @property
    def locked(self) -> dict[str, Any]:
        """The kwargs that define this id: ``gymnasium.make`` refuses other values for them."""
        return {"family": self.family, "target": self.target}


TASKS: tuple[TaskSpec, ...] = (
    TaskSpec(
        "SOLD/ReachSpecific-v0", "Reach-Specific", "ReachRed", "reach", "specific",
        "Reach the red sphere among 0-4 distractors of other, distinct colours.",
    ),
    TaskSpec(
        "SOLD/ReachSpecificRelative-v0", "Reach-Specific-Relative", "ReachReddest", "reach", "specific_relative",
        "Reach the reddest sphere (smallest CIEDE2000 distance to red) among 1-5 of distinct colours.",
    ),
    TaskSpec(
        "SOLD/PushSpecific-v0", "Push-Specific", "PushRed", "push", "specific",
        "Push the red block onto the goal on the table among 0-4 distractor blocks.",
    ),
    TaskSpec(
        "SOLD/PickSpecific-v0", "Pick-Specific", "PickRed", "pick", "specific",
        "Pick up the red block and bring it to a goal that may float above the table; 0-4 distractors.",
    ),
    TaskSpec(
        "SOLD/ReachDistinct-v0", "Reach-Distinct", "ReachOdd", "reach", "distinct",
        "Reach the odd-one-out sphere: 3-5 spheres, all but the target share one colour.",
    ),
    TaskSpec(
        "SOLD/ReachDistinctGroups-v0", "Reach-Distinct-Groups", "ReachOddGroups", "reach", "distinct_groups",
        "Reach the sphere whose colour appears once among 5 spheres in colour counts {1, 2, 2}.",
    ),
    TaskSpec(
        "SOLD/PushDistinct-v0", "Push-Distinct", "PushOdd", "push", "distinct",
        "Push the odd-one-out block onto the goal: 3-5 blocks, all but the target share one colour.",
    ),
    TaskSpec(
        "SOLD/PickDistinct-v0", "Pick-Distinct", "PickOdd", "pick", "distinct",
        "Pick the odd-one-out block and bring it to the goal, on or above the table; 3-5 blocks.",
    ),
)  # fmt: skip

TASKS_BY_ID = {task.id: task for task in TASKS}
