"""Spatial broadcast decoders (agent.md §2.5, §14): each slot -> RGB (3) + a mask logit (1).

``BroadcastDecoder`` ('paper'): the slot is broadcast to full resolution, a learned projection of the
position grid is added, then 5×5 convs and a 3×3 conv to 4 channels. Its first conv is evaluated exactly
without materialising the broadcast (decision A9): conv(broadcast(z) + P) = conv_nobias(broadcast(z)) + conv(P),
and conv_nobias(broadcast(z)) at a pixel only depends on which kernel taps fall inside the image there, so it
is one of (2p+1)² matrices (sums of kernel taps) applied to z. P is shared by every slot, so conv(P) is
computed once per call. That removes the largest conv (128 input channels) from the per-slot work.

``UpsampleDecoder`` ('small'): broadcast at 8×8, stride-2 transposed convs up to the image size, then a
3×3 conv to 4 channels (the original SAVi's decoder, narrower).
"""

from __future__ import annotations

import itertools

import torch
from torch import nn

from sold_agent.config import SAViConfig
from sold_agent.nn.positional import position_grid


def _tap_classes(size: int, kernel: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Which kernel taps fall inside the image, per output row of a stride-1 'same' conv.

    -> masks (R, kernel) of the R distinct patterns and index (size,) mapping each row to its pattern.
    """
    pad = kernel // 2
    rows = torch.arange(size)[:, None] + torch.arange(kernel)[None, :] - pad  # input row of each tap
    valid = ((rows >= 0) & (rows < size)).float()
    patterns, index = torch.unique(valid, dim=0, return_inverse=True)
    return patterns, index


class BroadcastConv(nn.Module):
    """The first decoder conv applied to broadcast slots plus a shared position embedding.

    Same result (up to float rounding) as ``conv(z[:, :, None, None].expand(...) + P)`` with zero padding.
    """

    def __init__(self, slot_dim: int, channels: int, kernel: int, size: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(slot_dim, channels, kernel, padding=kernel // 2)
        self.position = nn.Linear(4, slot_dim)
        self.register_buffer("grid", position_grid(size), persistent=False)
        patterns, index = _tap_classes(size, kernel)
        self.register_buffer("patterns", patterns, persistent=False)
        self.register_buffer("index", index, persistent=False)

    def forward(self, slots: torch.Tensor) -> torch.Tensor:
        """slots (M, D) -> pre-activation (M, C, H, W)."""
        # (R, R, C, D): the kernel summed over the taps that are inside the image for each border class
        taps = torch.einsum("ra,sb,cdab->rscd", self.patterns, self.patterns, self.conv.weight)
        per_class = torch.einsum("rscd,md->mcrs", taps, slots)  # (M, C, R, R)
        broadcast = per_class[:, :, self.index][:, :, :, self.index]  # (M, C, H, W)
        position = self.position(self.grid).permute(2, 0, 1)[None]  # (1, D, H, W)
        shared = self.conv(position)  # (1, C, H, W), includes the bias
        if self.conv.weight.is_contiguous(memory_format=torch.channels_last):
            broadcast = broadcast.contiguous(memory_format=torch.channels_last)
        return broadcast + shared


class BroadcastDecoder(nn.Module):
    def __init__(self, config: SAViConfig) -> None:
        super().__init__()
        k = config.decoder_kernel
        channels = config.decoder_channels
        self.first = BroadcastConv(config.slot_dim, channels[0], k, config.image_size)
        layers: list[nn.Module] = []
        for c_in, c_out in itertools.pairwise(channels):
            layers += [nn.Conv2d(c_in, c_out, k, padding=k // 2), nn.ReLU()]
        layers.append(nn.Conv2d(channels[-1], 4, 3, padding=1))
        self.rest = nn.Sequential(*layers)

    def forward(self, slots: torch.Tensor) -> torch.Tensor:
        """slots (M, D) -> (M, 4, H, W): RGB (3, unclamped) and a mask logit (1)."""
        return self.rest(torch.relu(self.first(slots)))


class UpsampleDecoder(nn.Module):
    def __init__(self, config: SAViConfig) -> None:
        super().__init__()
        k = config.decoder_kernel
        self.size = config.decoder_broadcast
        self.position = nn.Linear(4, config.slot_dim)
        self.register_buffer("grid", position_grid(self.size), persistent=False)
        layers: list[nn.Module] = []
        c_in = config.slot_dim
        for c_out in config.decoder_channels:
            # stride 2, "same"-style padding: exactly doubles the side
            layers += [nn.ConvTranspose2d(c_in, c_out, k, stride=2, padding=k // 2, output_padding=1), nn.ReLU()]
            c_in = c_out
        layers.append(nn.Conv2d(c_in, 4, 3, padding=1))
        self.net = nn.Sequential(*layers)

    def forward(self, slots: torch.Tensor) -> torch.Tensor:
        """slots (M, D) -> (M, 4, H, W)."""
        x = slots[:, :, None, None] + self.position(self.grid).permute(2, 0, 1)[None]  # (M, D, 8, 8)
        if self.net[0].weight.is_contiguous(memory_format=torch.channels_last):
            x = x.contiguous(memory_format=torch.channels_last)
        return self.net(x)


def make_decoder(config: SAViConfig) -> nn.Module:
    return BroadcastDecoder(config) if config.decoder == "broadcast" else UpsampleDecoder(config)


def composite(decoded: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """decoded (..., N, 4, H, W) -> reconstruction (..., 3, H, W), rgbs (..., N, 3, H, W), masks (..., N, 1, H, W).

    RGB is hard-clamped to [0, 1] (zero gradient outside), masks are a softmax over the slots per pixel,
    and the composite is clamped to [0, 1] (agent.md §2.5).
    """
    rgbs = decoded[..., :3, :, :].clamp(0.0, 1.0)
    masks = decoded[..., 3:, :, :].softmax(dim=-4)
    reconstruction = (rgbs * masks).sum(dim=-4).clamp(0.0, 1.0)
    return reconstruction, rgbs, masks


def decode_frames(decoder: nn.Module, slots: torch.Tensor, chunk: int = 0) -> torch.Tensor:
    """slots (F, N, D) -> decoded (F, N, 4, H, W).

    With ``chunk`` > 0 the frames are decoded ``chunk`` at a time under activation checkpointing: only the
    4-channel outputs are kept for the backward pass, the hidden activations are recomputed (same gradients).
    """
    num_slots, dim = slots.shape[1:]

    def run(part: torch.Tensor) -> torch.Tensor:
        out = decoder(part.reshape(-1, dim))
        return out.view(part.shape[0], num_slots, *out.shape[1:])

    if chunk <= 0:
        return run(slots)
    if not torch.is_grad_enabled():
        return torch.cat([run(part) for part in slots.split(chunk)], dim=0)
    from torch.utils.checkpoint import checkpoint

    params = list(decoder.parameters())
    wanted = [p.requires_grad for p in params]  # frozen or not, as in the forward pass

    def recomputable(part: torch.Tensor) -> torch.Tensor:
        """The backward recomputes with the parameters' requires_grad of the forward pass (the dynamics
        image loss decodes through a frozen decoder and runs its backward after unfreezing)."""
        current = [p.requires_grad for p in params]
        for p, flag in zip(params, wanted, strict=True):
            p.requires_grad_(flag)
        try:
            return run(part)
        finally:
            for p, flag in zip(params, current, strict=True):
                p.requires_grad_(flag)

    return torch.cat([checkpoint(recomputable, part, use_reentrant=False) for part in slots.split(chunk)], dim=0)


__all__ = ["BroadcastDecoder", "UpsampleDecoder", "composite", "decode_frames", "make_decoder"]
