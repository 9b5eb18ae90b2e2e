"""SAVi as the autoencoder being pre-trained (agent.md §13): its checkpoint fields, FG-ARI scoring and the
reconstruction grid with one row per slot."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from sold_agent import envs
from sold_agent.config import SAViConfig, savi_from_dict, to_dict
from sold_agent.data.offline import to_float_images
from sold_agent.logging.images import reconstruction_grid
from sold_agent.metrics import fg_ari, nanmean
from sold_agent.world_model.savi.model import SAVi

# fields that change memory or speed but not the model or its training: may differ on resume
RUNTIME_ONLY = ("decode_chunk", "channels_last")


class SAViTarget:
    """``PretrainTarget`` for SAVi: scored by reconstruction MSE and FG-ARI against the ground truth."""

    name = "savi"

    def __init__(self, config: SAViConfig) -> None:
        self.config = config

    def build(self) -> SAVi:
        return SAVi(self.config)

    def model_config(self) -> dict[str, Any]:
        # no 'autoencoder' key: checkpoints without one are SAVi's (those written before the CNN path existed)
        return {f"savi.{k}": v for k, v in to_dict(self.config).items() if k not in RUNTIME_ONLY}

    def resolved(self) -> dict[str, Any]:
        return {"savi": to_dict(self.config)}

    def evaluate(
        self, model: SAVi, frames: torch.Tensor, segmentation: torch.Tensor | None, batch: int, device: torch.device
    ) -> dict[str, float]:
        return evaluate(model, frames, segmentation, batch, device)

    def grid(self, model: SAVi, frames: torch.Tensor, device: torch.device) -> np.ndarray:
        return grid_image(model, frames, device)


def savi_from_state(state: dict[str, Any]) -> SAVi:
    """The SAVi of a loaded pre-training checkpoint (its config and weights)."""
    values = {k.split(".", 1)[1]: v for k, v in state["config"].items() if k.startswith("savi.")}
    model = SAVi(savi_from_dict(values))
    model.load_state_dict(state["model"])
    return model


@torch.no_grad()
def evaluate(
    model: SAVi, frames: torch.Tensor, segmentation: torch.Tensor | None, batch: int, device: torch.device
) -> dict[str, float]:
    """Validation reconstruction MSE and FG-ARI (objects only, and with the robot as a segment).

    frames uint8 (E, T, H, W, 3), segmentation (E, T, H, W) or None.
    """
    model.eval()
    losses, ari, ari_robot = [], [], []
    t = frames.shape[1]
    for start in range(0, frames.shape[0], batch):
        images = to_float_images(frames[start : start + batch]).to(device)
        out = model(images)
        losses.append(float(out.loss) * images.shape[0])
        if segmentation is not None:
            seg = segmentation[start : start + batch].flatten(0, 1)
            masks = out.decoded.masks.flatten(0, 1).cpu()
            ari.append(fg_ari(seg, masks, envs.background_ids()).view(-1, t))
            ari_robot.append(fg_ari(seg, masks, envs.scene_ids()))
    model.train()
    metrics = {"val/reconstruction_loss": sum(losses) / frames.shape[0]}
    if segmentation is not None:
        per_image = torch.cat(ari)  # (E, T)
        metrics["val/fg_ari"] = nanmean(per_image)
        metrics["val/fg_ari_with_robot"] = nanmean(torch.cat(ari_robot))
        for k in range(t):  # S2: does the decomposition hold over time? frame index 1-based
            metrics[f"val/fg_ari_frame_{k + 1:02d}"] = nanmean(per_image[:, k])
        if t >= 10:
            metrics["val/fg_ari_frames_10_18"] = nanmean(per_image[:, 9:18])
    return metrics


@torch.no_grad()
def grid_image(model: SAVi, frames: torch.Tensor, device: torch.device) -> np.ndarray:
    """Reconstruction grid of the first validation sequence. frames uint8 (T, H, W, 3)."""
    model.eval()
    images = to_float_images(frames[None]).to(device)
    out = model(images)
    model.train()
    d = out.decoded
    return reconstruction_grid(images[0].cpu(), d.reconstruction[0].cpu(), d.rgbs[0].cpu(), d.masks[0].cpu())
