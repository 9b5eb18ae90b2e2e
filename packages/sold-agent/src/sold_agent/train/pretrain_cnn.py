"""The w/o-OCE CNN autoencoder as the autoencoder being pre-trained (agent.md §13.2, last bullet: "the same
pipeline pretrains the CNN autoencoder of §3"; the paper's ablation shares SOLD's framework, pre-training
included). Scored by reconstruction MSE only: one 512-d latent per frame has no masks, so FG-ARI does not
apply."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from sold_agent.data.offline import to_float_images
from sold_agent.logging.report import image_rows
from sold_agent.train.checkpoint import CheckpointError
from sold_agent.world_model import cnn_autoencoder
from sold_agent.world_model.cnn_autoencoder import CNNAutoencoder


class CNNTarget:
    """``PretrainTarget`` for the CNN autoencoder of decision A8 (BatchNorm in train mode while training,
    eval mode while scoring)."""

    name = "cnn"

    def __init__(self, image_size: int) -> None:
        self.image_size = image_size

    def build(self) -> CNNAutoencoder:
        return CNNAutoencoder(self.image_size)

    def model_config(self) -> dict[str, Any]:
        # the architecture's constants too, so that a checkpoint of another CNN is refused by name
        return {
            "autoencoder": "cnn",
            "cnn.image_size": self.image_size,
            "cnn.latent": cnn_autoencoder.LATENT,
            "cnn.channels": list(cnn_autoencoder.CHANNELS),
        }

    def resolved(self) -> dict[str, Any]:
        return {"cnn": {k.split(".", 1)[1]: v for k, v in self.model_config().items() if k.startswith("cnn.")}}

    @torch.no_grad()
    def evaluate(
        self,
        model: CNNAutoencoder,
        frames: torch.Tensor,
        segmentation: torch.Tensor | None,
        batch: int,
        device: torch.device,
    ) -> dict[str, float]:
        """Validation reconstruction MSE of frames uint8 (E, T, H, W, 3); the segmentation is not used."""
        model.eval()
        total = 0.0
        for start in range(0, frames.shape[0], batch):
            images = to_float_images(frames[start : start + batch]).to(device)
            total += float(model(images).loss) * images.shape[0]
        model.train()
        return {"val/reconstruction_loss": total / frames.shape[0]}

    @torch.no_grad()
    def grid(self, model: CNNAutoencoder, frames: torch.Tensor, device: torch.device) -> np.ndarray:
        """Input and reconstruction rows of one validation sequence, frames uint8 (T, H, W, 3)."""
        model.eval()
        images = to_float_images(frames[None]).to(device)
        reconstruction = model(images).decoded.reconstruction
        model.train()
        rows = [("input", images[0].cpu()), ("recon", reconstruction[0].cpu())]
        return image_rows(rows, "CNN autoencoder (w/o-OCE): one 512-d latent per frame")


def cnn_from_state(state: dict[str, Any]) -> CNNAutoencoder:
    """The CNN autoencoder of a loaded pre-training checkpoint (its image size and weights, BatchNorm
    running statistics included)."""
    config = state["config"]
    saved = (config.get("cnn.latent"), list(config.get("cnn.channels", [])))
    if saved != (cnn_autoencoder.LATENT, list(cnn_autoencoder.CHANNELS)):
        raise CheckpointError(
            f"the checkpoint's CNN has latent {saved[0]} and channels {saved[1]}, this package's "
            f"{cnn_autoencoder.LATENT} and {list(cnn_autoencoder.CHANNELS)}"
        )
    model = CNNAutoencoder(int(config["cnn.image_size"]))
    model.load_state_dict(state["model"])
    return model
