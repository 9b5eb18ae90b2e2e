"""Training visualisations (agent.md §11.6): labelled image rows and attention rollout over slots."""

from __future__ import annotations

import numpy as np
import torch
from PIL import Image, ImageDraw

from sold_agent.logging.images import slot_colors

PAD, LABEL_W, CAPTION_H, TITLE_H = 2, 52, 12, 14


def image_rows(
    rows: list[tuple[str, torch.Tensor]], title: str, captions: list[list[str]] | None = None, scale: int = 2
) -> np.ndarray:
    """rows: (label, frames (T, 3, H, W) in [0, 1]); captions: one list of T strings per row (or None).

    -> uint8 image with a title bar, a label column and a caption line under each captioned row.
    """
    t, _, h, w = rows[0][1].shape
    cell_w, cell_h = w * scale, h * scale
    row_h = [cell_h + PAD + (CAPTION_H if captions and captions[i] else 0) for i in range(len(rows))]
    canvas = Image.new("RGB", (LABEL_W + t * (cell_w + PAD) + PAD, TITLE_H + sum(row_h) + PAD), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    draw.text((2, 1), title, fill=(0, 0, 0))
    y = TITLE_H
    for r, (label, frames) in enumerate(rows):
        draw.text((2, y + cell_h // 2 - 5), label, fill=(0, 0, 0))
        for c in range(frames.shape[0]):
            x = LABEL_W + PAD + c * (cell_w + PAD)
            tile = (frames[c].clamp(0, 1).permute(1, 2, 0).cpu().numpy() * 255).round().astype(np.uint8)
            canvas.paste(Image.fromarray(tile).resize((cell_w, cell_h), Image.NEAREST), (x, y))
            if captions and captions[r]:
                draw.text((x, y + cell_h + 1), captions[r][c], fill=(0, 0, 0))
        y += row_h[r]
    return np.asarray(canvas)


def attention_rollout(weights: list[torch.Tensor]) -> torch.Tensor:
    """Attention Rollout (Abnar & Zuidema 2020): per layer the head-averaged attention + I, rows renormalised,
    multiplied through the layers. weights: per layer (B, heads, L, L) -> (B, L, L)."""
    rollout = None
    for layer in weights:
        a = layer.mean(dim=1)
        a = a + torch.eye(a.shape[-1], device=a.device)
        a = a / a.sum(dim=-1, keepdim=True)
        rollout = a if rollout is None else a @ rollout
    return rollout


def slot_attention_weights(weights: list[torch.Tensor], steps: int, num_slots: int, extra: int) -> torch.Tensor:
    """How much the last step's [out] token draws on each slot of each step: (B, T, N), max-normalised."""
    rollout = attention_rollout(weights)
    per_step = num_slots + extra
    row = rollout[:, (steps - 1) * per_step + num_slots]  # the [out] token of the last step, (B, L)
    per_slot = row.view(row.shape[0], steps, per_step)[:, :, :num_slots]
    return per_slot / per_slot.amax(dim=(1, 2), keepdim=True).clamp_min(1e-12)


def attention_rows(reconstruction: torch.Tensor, rgbs: torch.Tensor, masks: torch.Tensor, slot_weights: torch.Tensor):
    """One sequence: reconstruction (T, 3, H, W), rgbs (T, N, 3, H, W), masks (T, N, 1, H, W), weights (T, N).
    -> rows: reconstruction, attention-weighted RGB, attention map (plasma-like colour ramp)."""
    w = slot_weights[:, :, None, None, None]
    weighted = (rgbs * masks * w).sum(dim=1)
    heat = (masks * w).sum(dim=1)  # (T, 1, H, W) in [0, 1]
    ramp = torch.cat([heat.sqrt(), heat**2, 0.6 * (1 - heat) + 0.2 * heat], dim=1)  # dark blue -> yellow
    return [("recon", reconstruction), ("weighted", weighted), ("attention", ramp)]


def overlay(masks: torch.Tensor) -> torch.Tensor:
    """masks (T, N, 1, H, W) -> each slot's mask times its colour, summed: (T, 3, H, W)."""
    colors = slot_colors(masks.shape[1])[None, :, :, None, None].to(masks.device)
    return (masks * colors).sum(dim=1)
