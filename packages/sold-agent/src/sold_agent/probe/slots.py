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


__all__ = ["envs", "savi_slots", "state_slots"]
