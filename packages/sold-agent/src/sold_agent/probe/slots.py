"""Slots of the probe's episodes, from a SAVi (each episode encoded from its first frame, as the agent's slot
cache does) or from the env's state (``sold-state``'s slots, whose positions are features: the probe's own
check)."""

from __future__ import annotations

import numpy as np
import torch

from sold_agent import envs
from sold_agent.data.offline import to_float_images
from sold_agent.probe.episodes import ProbeEpisodes
from sold_agent.world_model.savi.model import SAVi
from sold_agent.world_model.state_slots import StateSlots


@torch.no_grad()
def savi_slots(
    model: SAVi,
    frames: np.ndarray,
    device: torch.device | str = "cpu",
    batch: int = 16,
    masks_for: np.ndarray | None = None,
    mask_stride: int = 1,
) -> tuple[np.ndarray, torch.Tensor | None]:
    """frames uint8 (E, T, H, W, 3) -> slots float32 (E, T, N, D) and, for the episodes flagged in
    ``masks_for`` (E,), the decoded masks (E', T', N, H, W) of every ``mask_stride``-th frame (None without)."""
    was_training = model.training
    model.eval()
    slots, masks = [], []
    try:
        for start in range(0, len(frames), batch):
            images = to_float_images(torch.from_numpy(frames[start : start + batch])).to(device)
            encoded, _ = model.encode(images)  # (B, T, N, D)
            slots.append(encoded.cpu())
            if masks_for is not None:
                chosen = torch.from_numpy(np.asarray(masks_for[start : start + batch], bool))
                if chosen.any():
                    picked = encoded[chosen.to(encoded.device)][:, ::mask_stride]
                    masks.append(model.decode(picked).masks.squeeze(3).cpu())
    finally:
        model.train(was_training)
    mask_out = torch.cat(masks) if masks else None
    return torch.cat(slots).numpy(), mask_out


def mask_features(masks: torch.Tensor) -> torch.Tensor:
    """masks (..., N, H, W), each pixel's weights over the N slots -> (..., N, 3) per slot: the mask's centroid
    (x = column, y = row, pixel [r, c] centred at (c + 0.5, r + 0.5), as ``envs.entity_positions``) and its
    area as a share of the image. An empty mask has its centroid at the image centre."""
    h, w = masks.shape[-2:]
    weight = masks.flatten(-2).sum(-1)  # (..., N)
    cols = torch.arange(w, dtype=masks.dtype, device=masks.device) + 0.5
    rows = torch.arange(h, dtype=masks.dtype, device=masks.device) + 0.5
    safe = weight.clamp_min(1e-8)
    x = (masks.sum(-2) * cols).sum(-1) / safe
    y = (masks.sum(-1) * rows).sum(-1) / safe
    empty = weight <= 1e-8
    x, y = torch.where(empty, w / 2, x), torch.where(empty, h / 2, y)
    return torch.stack([x, y, weight / (h * w)], dim=-1)


@torch.no_grad()
def savi_mask_features(
    model: SAVi, frames: np.ndarray, device: torch.device | str = "cpu", batch: int = 8
) -> np.ndarray:
    """frames uint8 (E, T, H, W, 3) -> each slot's decoded mask reduced to (centroid x, y in pixels, area
    share), float32 (E, T, N, 3), the slots encoded as ``savi_slots`` does: what the masks say of where each
    entity is, beside what the slot vectors say."""
    was_training = model.training
    model.eval()
    out = []
    try:
        for start in range(0, len(frames), batch):
            images = to_float_images(torch.from_numpy(frames[start : start + batch])).to(device)
            encoded, _ = model.encode(images)  # (B, T, N, D)
            out.append(mask_features(model.decode(encoded).masks.squeeze(3)).cpu())  # masks (B, T, N, H, W)
    finally:
        model.train(was_training)
    return torch.cat(out).numpy().astype(np.float32)


def state_slots(probe: ProbeEpisodes) -> np.ndarray:
    """The sold-state slots (E, T, 1 + MAX_OBJECTS, FEATURES) of the probe's episodes, rebuilt from the
    recorded world positions. Colours mark the target as Reach-Specific does (object 0 red, the others blue:
    the recorded episodes keep no colours); the finger opening is 0."""
    from sold_envs.core.scene import MAX_OBJECTS

    maker = StateSlots(MAX_OBJECTS, has_goal=False)
    e, t = probe.positions.shape[:2]
    out = np.zeros((e, t, maker.num_slots, 14), np.float32)
    for i in range(e):
        previous = None
        for k in range(t):
            world = probe.positions[i, k].astype(np.float64)
            present = ~np.isnan(world[1:, 0])
            entities = {
                "grip": world[0],
                "objects": world[1:][present],
                "rgb": np.array([[1.0, 0.0, 0.0]] + [[0.0, 0.0, 1.0]] * (int(present.sum()) - 1)),
                "goal": world[1],
                "opening": 0.0,
            }
            out[i, k], previous = maker(entities, previous)
    return out


__all__ = ["envs", "mask_features", "savi_mask_features", "savi_slots", "state_slots"]
