"""Pixel wrappers for dm_control and Meta-World under the SOLD suite's contract (decisions W1-W6).

dm_control and metaworld are optional (``sold-envs[dmc]``, ``sold-envs[metaworld]``) and imported only
when an env of theirs is made.
"""
