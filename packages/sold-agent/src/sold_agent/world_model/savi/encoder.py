"""CNN frame encoder with a soft positional embedding (agent.md §2.1)."""

from __future__ import annotations

import torch
from torch import nn

from sold_agent.config import SAViConfig
from sold_agent.nn.positional import position_grid


class Encoder(nn.Module):
    """images (B, 3, H, W) in [0, 1] -> features (B, L, feature_dim), L = feature_size².

    Convs with "same" padding (k // 2 each side; for k = 5, stride 1 this is the reference's TF-style 2/2),
    ReLU after all but the last conv, then a learned projection of the position grid is added, and a
    per-location LayerNorm -> Linear -> ReLU -> Linear MLP.
    """

    def __init__(self, config: SAViConfig) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        in_channels = 3
        for i, (channels, stride) in enumerate(zip(config.encoder_channels, config.encoder_strides, strict=True)):
            k = config.encoder_kernel
            layers.append(nn.Conv2d(in_channels, channels, k, stride=stride, padding=k // 2))
            if i < len(config.encoder_channels) - 1:
                layers.append(nn.ReLU())
            in_channels = channels
        self.convs = nn.Sequential(*layers)
        self.register_buffer("grid", position_grid(config.feature_size), persistent=False)
        self.position = nn.Linear(4, in_channels)
        self.mlp = nn.Sequential(
            nn.LayerNorm(in_channels, eps=1e-5),
            nn.Linear(in_channels, config.feature_dim),
            nn.ReLU(),
            nn.Linear(config.feature_dim, config.feature_dim),
        )

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = self.convs(images).permute(0, 2, 3, 1)  # (B, h, w, C)
        x = x + self.position(self.grid)
        return self.mlp(x.flatten(1, 2))  # (B, h·w, feature_dim)
