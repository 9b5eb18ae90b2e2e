"""Registers the SOLD ids with Gymnasium on ``import sold_envs`` (decision E1), cheaply.

Each id's entry point is an ``EnvFactory``: it names its env class as a string and imports it only when
called, so registering imports neither mujoco nor dm_control nor metaworld; the heavy imports happen in
``gymnasium.make``. The factory also refuses the kwargs that would make another task under this id's name.
"""

from __future__ import annotations

import difflib
import inspect
from dataclasses import dataclass
from typing import Any

import gymnasium
from gymnasium.envs.registration import load_env_creator

from sold_envs.core.validation import LockedKwargError
from sold_envs.suites.catalog import WRAPPERS
from sold_envs.tasks.catalog import FAMILIES, TASKS

NAMESPACE = "SOLD"


@dataclass(frozen=True)
class EnvFactory:
    """The entry point of one registered id: checks the id's locked kwargs, then builds ``class_path``.

    ``locked`` holds the kwargs that define the id (a task's family and target rule, a named wrapper id's
    domain / task) with their registered values: passing one with another value raises
    ``LockedKwargError`` that points to the id or constructor meant for it, instead of silently building
    another task that results would file under this id. Having no ``metadata`` of its own, the factory
    also keeps ``gymnasium.make`` from swapping ``render_mode='human'`` for a HumanRendering wrapper that
    fails only at the first reset: the env refuses 'human' itself, when it is made.
    """

    env_id: str
    class_path: str  # "module:Class"
    locked: tuple[tuple[str, Any], ...] = ()

    @property
    def env_class(self) -> type[gymnasium.Env]:
        return load_env_creator(self.class_path)

    @property
    def __signature__(self) -> inspect.Signature:  # what inspect.signature(spec.entry_point) reports
        return inspect.signature(self.env_class)

    def __call__(self, **kwargs: Any) -> gymnasium.Env:
        env_class = self.env_class
        for key, value in self.locked:
            if key in kwargs and kwargs[key] != value:
                raise LockedKwargError(_locked_message(self, key, kwargs))
        parameters = inspect.signature(env_class).parameters
        for key, _ in self.locked:  # e.g. family: named by the class, not one of its kwargs
            if key not in parameters:
                kwargs.pop(key, None)
        return env_class(**kwargs)

    def __repr__(self) -> str:
        locked = ", ".join(f"{k}={v!r}" for k, v in self.locked)
        return f"EnvFactory({self.class_path}{', locked: ' + locked if locked else ''})"


def _locked_message(factory: EnvFactory, key: str, kwargs: dict[str, Any]) -> str:
    locked = dict(factory.locked)
    wanted = {k: kwargs.get(k, v) for k, v in locked.items()}
    head = (
        f"{factory.env_id} is defined by {', '.join(f'{k}={v!r}' for k, v in locked.items())}; {key}="
        f"{kwargs[key]!r} would build another task under its name (results keyed by the id would be mislabelled)."
    )
    if "target" in locked:  # one of the eight tasks
        match = [t.id for t in TASKS if (t.family, t.target) == (wanted["family"], wanted["target"])]
        if match:
            return f"{head} Use {match[0]}."
        if wanted["family"] not in FAMILIES:
            return f"{head} The families are {sorted(FAMILIES)}, each with its own ids: sold-envs list."
        module, name = FAMILIES[wanted["family"]].split(":")
        return (
            f"{head} No id registers family={wanted['family']!r} with target={wanted['target']!r}; the family's "
            f"class builds any target rule: {module}.{name}(target={wanted['target']!r})"
        )
    generic = next(w.id for w in WRAPPERS if w.entry_point == factory.class_path and not w.locked)
    args = ", ".join(f"{k}={v!r}" for k, v in wanted.items())
    return f"{head} For another task use the generic id: gymnasium.make({generic!r}, {args})"


class UnknownEnvError(gymnasium.error.Error, KeyError):
    """An id that sold_envs does not register; the message lists the valid ids."""

    def __str__(self) -> str:  # KeyError would print the message quoted
        return str(self.args[0])


def register_all() -> None:
    for spec in (*TASKS, *WRAPPERS):
        if spec.id not in gymnasium.registry:
            factory = EnvFactory(spec.id, spec.entry_point, tuple(spec.locked.items()))
            gymnasium.register(id=spec.id, entry_point=factory, kwargs=spec.kwargs)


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
