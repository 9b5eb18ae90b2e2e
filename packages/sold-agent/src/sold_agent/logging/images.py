"""Reconstruction grids (agent.md §11.6 `autoencoder_reconstruction`) as uint8 images and PNG files.

Rows: ground truth, reconstruction, segmentation overlay (each slot's soft mask × that slot's colour,
summed), then one row per slot (rgb · mask) inside a frame of the slot's colour. Columns: frames.
"""

from __future__ import annotations

import colorsys
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw

PAD = 2


def slot_colors(num_slots: int) -> torch.Tensor:
    """(N, 3) evenly spaced hues in [0, 1]."""
    return torch.tensor([colorsys.hsv_to_rgb(i / num_slots, 0.85, 1.0) for i in range(num_slots)])


def reconstruction_grid(
    images: torch.Tensor, reconstruction: torch.Tensor, rgbs: torch.Tensor, masks: torch.Tensor, scale: int = 2
) -> np.ndarray:
    """One sequence: images, reconstruction (T, 3, H, W), rgbs (T, N, 3, H, W), masks (T, N, 1, H, W), in [0, 1].

    -> uint8 (rows·(H·scale + PAD) + PAD, label + T·(W·scale + PAD) + PAD, 3).
    """
    t, n = rgbs.shape[:2]
    colors = slot_colors(n)[None, :, :, None, None]  # (1, N, 3, 1, 1)
    overlay = (masks * colors).sum(dim=1)
    rows = [images, reconstruction, overlay] + [rgbs[:, k] * masks[:, k] for k in range(n)]
    labels = ["input", "recon", "masks"] + [f"slot {k}" for k in range(n)]
    h, w = images.shape[-2:]
    cell_h, cell_w = h * scale, w * scale
    label_w = 44
    canvas = Image.new("RGB", (label_w + t * (cell_w + PAD) + PAD, len(rows) * (cell_h + PAD) + PAD), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for r, (row, label) in enumerate(zip(rows, labels, strict=True)):
        y = PAD + r * (cell_h + PAD)
        draw.text((2, y + cell_h // 2 - 5), label, fill=(0, 0, 0))
        for c in range(t):
            x = label_w + PAD + c * (cell_w + PAD)
            tile = (row[c].clamp(0, 1).permute(1, 2, 0).cpu().numpy() * 255).round().astype(np.uint8)
            canvas.paste(Image.fromarray(tile).resize((cell_w, cell_h), Image.NEAREST), (x, y))
            if r >= 3:
                color = tuple(int(v * 255) for v in colors[0, r - 3, :, 0, 0])
                draw.rectangle([x - 1, y - 1, x + cell_w, y + cell_h], outline=color, width=1)
    return np.asarray(canvas)


def save_png(image: np.ndarray, path: Path) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.png")
    Image.fromarray(image).save(tmp)
    tmp.replace(path)
