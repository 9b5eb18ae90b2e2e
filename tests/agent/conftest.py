"""Fixtures for the sold-agent tests: a tiny real dataset collected once per session."""

from __future__ import annotations

import pytest
import torch

from sold_agent.data.collect import collect

TINY = {"episodes": 6, "val_episodes": 2, "shard_size": 4, "episode_steps": 8, "seed": 3}


@pytest.fixture(scope="session")
def tiny_data(tmp_path_factory):
    """A dataset folder: 6 train + 2 val episodes of 9 frames of SOLD/ReachSpecific-v0 with segmentation."""
    root = tmp_path_factory.mktemp("data") / "reach"
    collect("SOLD/ReachSpecific-v0", out=root, segmentation=True, progress=False, **TINY)
    return root


@pytest.fixture(autouse=True)
def _two_threads():
    """The same thread count in every test, so that CPU results are bit-reproducible."""
    previous = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(previous)
