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
segments present in the batch (each counts equally), so that an object of 30 pixels weighs as much as the
table of 2,000.
"""

from __future__ import annotations

import torch

BACKGROUND_IDS, ROBOT_ID, FIRST_OBJECT_ID, GOAL_ID = (0, 1), 2, 3, 8


def slot_targets(segmentation: torch.Tensor, num_slots: int) -> torch.Tensor:
    """segmentation (...) ground-truth ids -> (...) long: the slot each pixel is assigned to (table above)."""
    seg = segmentation.long()
    target = torch.where(seg >= ROBOT_ID, seg - 1, torch.zeros_like(seg))
    target = torch.where(seg == GOAL_ID, torch.zeros_like(seg), target)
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
    nll = -owned.clamp_min(1e-6).log()
    flat_target, flat_nll = target.flatten(), nll.flatten()
    counts = torch.bincount(flat_target, minlength=masks.shape[2]).to(nll.dtype)
    sums = torch.zeros_like(counts).scatter_add_(0, flat_target, flat_nll)
    present = counts > 0
    return (sums[present] / counts[present]).mean()
