"""How the slots' masks cover the true segments: FG-ARI, and for each segment its best slot's share and purity.

For one frame, every pixel goes to its most probable slot. For a true segment S (the robot, object i), the
best slot is the one holding most of S's pixels; its **share** is the fraction of S it holds and its
**purity** the fraction of its own pixels that belong to S. A slot that owns the robot has both near 1; a
background slot that also covers the robot has a fair share and a low purity.
"""

from __future__ import annotations

import numpy as np
import torch

from sold_agent import envs
from sold_agent.metrics import fg_ari, nanmean


def segment_ids() -> dict[str, int]:
    """The scored segments: robot and objects 0..4 (sold_envs.core.segmentation)."""
    from sold_envs.core.segmentation import FIRST_OBJECT, ROBOT

    return {"robot": ROBOT, **{f"object{i}": FIRST_OBJECT + i for i in range(envs.ENTITIES - 1)}}


def best_slots(segmentation: torch.Tensor, masks: torch.Tensor) -> dict[str, dict[str, np.ndarray]]:
    """segmentation (F, H, W) true ids, masks (F, N, H, W) soft -> per segment: 'slot' (F,) the best slot's
    index (-1 where the segment is absent), 'share' and 'purity' (F,) (NaN where absent)."""
    assigned = masks.argmax(dim=1).flatten(1)  # (F, P)
    frames, num_slots = masks.shape[:2]

    def per_slot(weights: torch.Tensor) -> torch.Tensor:  # (F, P) -> (F, N): summed over each slot's pixels
        return torch.zeros(frames, num_slots, dtype=torch.float64).scatter_add_(1, assigned, weights)

    slot_sizes = per_slot(torch.ones_like(assigned, dtype=torch.float64))
    out = {}
    for name, label in segment_ids().items():
        inside = (segmentation.flatten(1) == label).double()  # (F, P)
        size = inside.sum(dim=1)  # (F,)
        best_overlap, best = per_slot(inside).max(dim=1)
        present = size > 0
        share = torch.where(present, best_overlap / size.clamp_min(1), torch.nan)
        purity = torch.where(present, best_overlap / slot_sizes.gather(1, best[:, None])[:, 0].clamp_min(1), torch.nan)
        out[name] = {
            "slot": torch.where(present, best, -1).numpy(),
            "share": share.numpy(),
            "purity": purity.numpy(),
        }
    return out


def segment_scores(segmentation: torch.Tensor, masks: torch.Tensor) -> dict[str, float | dict[str, float]]:
    """segmentation (E, T, H, W), masks (E, T, N, H, W) -> FG-ARI (objects only; with the robot as a segment)
    and per segment the mean share and purity of its best slot over the frames that show it, plus for the
    robot how often its best slot changes from one frame to the next."""
    e, t = segmentation.shape[:2]
    seg = segmentation.flatten(0, 1).long()
    m = masks.flatten(0, 1)
    if m.dim() == 5:
        m = m.squeeze(2)
    scores: dict[str, float | dict[str, float]] = {
        "fg_ari": nanmean(fg_ari(seg, m, envs.background_ids())),
        "fg_ari_with_robot": nanmean(fg_ari(seg, m, envs.scene_ids())),
    }
    per_segment = best_slots(seg, m)
    for name, values in per_segment.items():
        shown = ~np.isnan(values["share"])
        if not shown.any():
            continue
        entry = {
            "frames": int(shown.sum()),
            "share": float(np.nanmean(values["share"])),
            "purity": float(np.nanmean(values["purity"])),
        }
        slots = values["slot"].reshape(e, t)
        both = (slots[:, 1:] >= 0) & (slots[:, :-1] >= 0)
        if both.any():
            entry["best_slot_changes"] = float((slots[:, 1:] != slots[:, :-1])[both].mean())
        scores[name] = entry
    return scores
