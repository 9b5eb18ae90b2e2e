"""The wrapper ids (decision W1). Registration kwargs pin everything that shapes the pixels."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

DMC_ENTRY = "sold_envs.suites.dmc:DMCEnv"
MW_ENTRY = "sold_envs.suites.metaworld:MetaWorldEnv"
_DMC = {"action_repeat": 2, "image_size": 64}
_MW = {"action_repeat": 2, "image_size": 64, "camera": "corner4", "flip": True, "render_quality": "fast"}


@dataclass(frozen=True)
class WrapperSpec:
    id: str
    entry_point: str
    description: str
    extra: str  # the pip extra that provides the suite
    kwargs: dict[str, Any] = field(default_factory=dict)
    identity: tuple[str, ...] = ()  # the kwargs that define a named id (the generic ids have none)

    @property
    def locked(self) -> dict[str, Any]:
        """The kwargs that define this id, with their values: ``gymnasium.make`` refuses others."""
        return {key: self.kwargs[key] for key in self.identity}


WRAPPERS: tuple[WrapperSpec, ...] = (
    WrapperSpec("SOLD/DMC-CartpoleBalance-v0", DMC_ENTRY, "dm_control cartpole/balance (paper: return 497).",
                "dmc", {"domain": "cartpole", "task": "balance", "camera": 0, **_DMC}, ("domain", "task")),
    WrapperSpec("SOLD/DMC-FingerSpin-v0", DMC_ENTRY, "dm_control finger/spin (paper: return 645).",
                "dmc", {"domain": "finger", "task": "spin", "camera": 0, **_DMC}, ("domain", "task")),
    WrapperSpec("SOLD/DMC-v0", DMC_ENTRY, "any dm_control suite task: gymnasium.make(id, domain=..., task=...).",
                "dmc", dict(_DMC)),
    WrapperSpec("SOLD/MW-ButtonPress-v0", MW_ENTRY, "Meta-World button-press-v3 (paper: 100 % success).",
                "metaworld", {"task": "button-press-v3", **_MW}, ("task",)),
    WrapperSpec("SOLD/MW-Hammer-v0", MW_ENTRY, "Meta-World hammer-v3 (paper: 100 % success).",
                "metaworld", {"task": "hammer-v3", **_MW}, ("task",)),
    WrapperSpec("SOLD/MW-v0", MW_ENTRY, "any Meta-World v3 task: gymnasium.make(id, task='drawer-open-v3').",
                "metaworld", dict(_MW)),
)  # fmt: skip
