"""Registers the SOLD ids with Gymnasium on ``import sold_envs`` (decision E1), cheaply.

Entry points are strings, so registering imports neither mujoco nor dm_control nor metaworld; the
heavy imports happen in ``gymnasium.make``.
"""

from __future__ import annotations

import difflib
from typing import Any

import gymnasium

from sold_envs.suites.catalog import WRAPPERS
from sold_envs.tasks.catalog import TASKS

NAMESPACE = "SOLD"


class UnknownEnvError(gymnasium.error.Error, KeyError):
    """An id that sold_envs does not register; the message lists the valid ids."""

    def __str__(self) -> str:  # KeyError would print the message quoted
        return str(self.args[0])


def register_all() -> None:
    for spec in (*TASKS, *WRAPPERS):
        if spec.id not in gymnasium.registry:
            gymnasium.register(id=spec.id, entry_point=spec.entry_point, kwargs=spec.kwargs)


def registered_ids() -> list[str]:
    """Every id in the SOLD namespace, sorted (the eight tasks plus any wrapper ids)."""
    return sorted(env_id for env_id, spec in gymnasium.registry.items() if spec.namespace == NAMESPACE)


def check_id(env_id: str) -> None:
    """Raise ``UnknownEnvError`` listing the valid ids if ``env_id`` is not a registered SOLD id."""
    valid = registered_ids()
    if env_id in valid:
        return
    close = difflib.get_close_matches(env_id, valid, n=1)
    hint = f" Did you mean {close[0]!r}?" if close else ""
    raise UnknownEnvError(f"unknown environment id {env_id!r}.{hint} Valid ids: {', '.join(valid)}")


def make(env_id: str, **kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make`` for SOLD ids, with an error that lists the valid ids for unknown ones."""
    check_id(env_id)
    return gymnasium.make(env_id, **kwargs)
