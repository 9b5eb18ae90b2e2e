"""Oracle policies that read the privileged state in ``info`` (tests, demos, upper bounds)."""

from sold_envs.policies.scripted import PickPolicy, PushPolicy, RandomPolicy, ReachPolicy, scripted_policy

__all__ = ["PickPolicy", "PushPolicy", "RandomPolicy", "ReachPolicy", "scripted_policy"]
