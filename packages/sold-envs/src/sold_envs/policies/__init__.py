"""Oracle policies that read the privileged state in ``info`` (tests, demos, upper bounds)."""

from sold_envs.policies.scripted import (
    MetaWorldPolicy,
    PickPolicy,
    PushPolicy,
    RandomPolicy,
    ReachPolicy,
    has_scripted_policy,
    scripted_policy,
)

__all__ = [
    "MetaWorldPolicy",
    "PickPolicy",
    "PushPolicy",
    "RandomPolicy",
    "ReachPolicy",
    "has_scripted_policy",
    "scripted_policy",
]
