"""Position grids for soft positional embeddings (agent.md §2.1)."""

from __future__ import annotations

import torch


def position_grid(size: int) -> torch.Tensor:
    """(size, size, 4) grid [y, x, 1 - y, 1 - x] with y, x from linspace(-1, 1, size).

    As in the reference, the 1 - · channels therefore lie in [0, 2], not [0, 1] (agent.md §2.1).
    """
    coords = torch.linspace(-1.0, 1.0, size)
    y, x = torch.meshgrid(coords, coords, indexing="ij")
    return torch.stack([y, x, 1.0 - y, 1.0 - x], dim=-1)
