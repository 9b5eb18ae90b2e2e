"""The w/o-OCE ablation's CNN autoencoder (agent.md §3, decision A8), behind SAVi's encode/decode interface.

One 512-d "slot" per frame: 4 strided convs 64/128/256/512 with BatchNorm and ReLU, a linear layer to 512;
the decoder mirrors it with transposed convs and ends in a sigmoid.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from sold_agent.world_model.savi.model import Decoded, SAViOutput

LATENT = 512
CHANNELS = (64, 128, 256, 512)


class CNNAutoencoder(nn.Module):
    num_slots = 1
    slot_dim = LATENT

    def __init__(self, image_size: int = 64) -> None:
        super().__init__()
        if image_size % 16:
            raise ValueError(f"the CNN autoencoder needs an image size divisible by 16, got {image_size}")
        self.image_size = image_size
        self.side = image_size // 16
        layers: list[nn.Module] = []
        c_in = 3
        for c in CHANNELS:  # kernel 4, stride 2, padding 1: halves the side (the paper gives no kernel)
            layers += [nn.Conv2d(c_in, c, 4, 2, 1), nn.BatchNorm2d(c), nn.ReLU()]
            c_in = c
        self.encoder = nn.Sequential(*layers, nn.Flatten(), nn.Linear(CHANNELS[-1] * self.side**2, LATENT))
        self.expand = nn.Linear(LATENT, CHANNELS[-1] * self.side**2)
        layers = []
        for c_in, c_out in zip(CHANNELS[::-1], (*CHANNELS[-2::-1], 3), strict=True):
            layers.append(nn.ConvTranspose2d(c_in, c_out, 4, 2, 1))
            if c_out != 3:
                layers += [nn.BatchNorm2d(c_out), nn.ReLU()]
        self.decoder = nn.Sequential(*layers, nn.Sigmoid())

    def encode(self, images: torch.Tensor, actions=None, prior_slots=None, initial_slots=None):
        """images (B, T, 3, H, W) -> slots (B, T, 1, 512), attention None (frames are encoded independently)."""
        b, t = images.shape[:2]
        return self.encoder(images.flatten(0, 1)).view(b, t, 1, LATENT), None

    def decode(self, slots: torch.Tensor) -> Decoded:
        b, t = slots.shape[:2]
        x = self.expand(slots.reshape(b * t, LATENT)).view(b * t, CHANNELS[-1], self.side, self.side)
        image = self.decoder(x).clamp(0.0, 1.0).view(b, t, 3, self.image_size, self.image_size)
        return Decoded(image, image[:, :, None], torch.ones_like(image[:, :, None, :1]))

    def forward(self, images: torch.Tensor, initial_slots=None) -> SAViOutput:
        slots, attention = self.encode(images)
        decoded = self.decode(slots)
        return SAViOutput(slots, attention, decoded, F.mse_loss(decoded.reconstruction, images))
