"""S5 (ours, privileged; issue 18 item 4): SAVi's masks supervised by the ground-truth segmentation.

Not in the paper, whose SAVi learns from reconstruction alone, and off in every preset. It answers one
question: are slots that locate the robot and the target well enough for the agent to learn from pixels? Each
segment is tied to a fixed slot (our initial slots are learned, so slot k can specialise):

| segment id (sold_envs.core.segmentation) | slot  |
|------------------------------------------|-------|
| 0 background, 1 table, 8 goal marker     | 0     |
| 2 robot                                  | 1     |
| 3 + i, object i                          | 2 + i |

The loss is a cross-entropy between the decoder's per-pixel slot masks and that assignment, balanced over the
slots that own pixels in the batch (each slot's pixels are averaged, then the slots), so that an object of 30
pixels weighs as much as the table and background of 3,000 (those two share slot 0, pixel-weighted). The goal
marker of Push and Pick goes to slot 0 as well: it is part of the table's look, and every object keeps its slot;
a run on those tasks that needs the goal as its own slot would have to give it one.
"""

from __future__ import annotations

import torch

from sold_agent import envs

EPS = 1e-6  # added inside the log: a pixel held by the wrong slot still gets a gradient (a clamp would give 0)


def slot_targets(segmentation: torch.Tensor, num_slots: int) -> torch.Tensor:
    """segmentation (...) ground-truth ids -> (...) long: the slot each pixel is assigned to (table above)."""
    robot, first_object, goal = envs.entity_ids()
    seg = segmentation.long()
    target = torch.zeros_like(seg)  # background, table
    target = torch.where(seg == robot, torch.ones_like(seg), target)
    target = torch.where((seg >= first_object) & (seg < goal), seg - first_object + 2, target)
    if target.numel() and int(target.max()) >= num_slots:
        raise ValueError(
            f"mask supervision needs a slot per segment: segment id {int(seg[target >= num_slots].max())} "
            f"would go to slot {int(target.max())}, but SAVi has {num_slots} slots"
        )
    return target


def mask_cross_entropy(masks: torch.Tensor, segmentation: torch.Tensor) -> torch.Tensor:
    """masks (B, T, N, 1, H, W) summing to 1 over N, segmentation (B, T, H, W) -> scalar: the mean over the
    slots that own any pixel of the batch of -log(mask of the owning slot), averaged over that slot's pixels."""
    masks = masks.squeeze(3)  # (B, T, N, H, W)
    target = slot_targets(segmentation.to(masks.device), masks.shape[2])
    owned = masks.gather(2, target.unsqueeze(2)).squeeze(2)  # (B, T, H, W)
    nll = -(owned + EPS).log()
    flat_target, flat_nll = target.flatten(), nll.flatten()
    counts = torch.bincount(flat_target, minlength=masks.shape[2]).to(nll.dtype)
    sums = torch.zeros_like(counts).scatter_add_(0, flat_target, flat_nll)
    present = counts > 0
    return (sums[present] / counts[present]).mean()
