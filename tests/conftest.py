"""Shared pytest setup: headless rendering and the ``slow`` marker."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco (packaging.md §7.5)
