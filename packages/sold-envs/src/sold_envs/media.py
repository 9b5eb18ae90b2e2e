"""Writing videos and labelled image grids."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np


def write_video(path: str | Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Write (H, W, 3) uint8 frames as an H.264 mp4 with imageio's bundled ffmpeg; returns the path."""
    import imageio.v2 as imageio

    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"video output must end in .mp4, got {path}")
    if not frames:
        raise ValueError("no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimwrite(path, list(frames), fps=fps, macro_block_size=1)
    return path


def labelled_grid(
    images: Sequence[np.ndarray], labels: Sequence[str], columns: int, label_height: int = 28
) -> np.ndarray:
    """Tile equally sized (H, W, 3) images into a grid, each with its label in a strip above it."""
    from PIL import Image, ImageDraw, ImageFont

    if len(images) != len(labels) or not images:
        raise ValueError("need one label per image and at least one image")
    height, width = images[0].shape[:2]
    rows = -(-len(images) // columns)
    canvas = Image.new("RGB", (columns * width, rows * (height + label_height)), "white")
    draw = ImageDraw.Draw(canvas)
    font = ImageFont.load_default(size=max(10, label_height - 12))
    for i, (image, label) in enumerate(zip(images, labels, strict=True)):
        x, y = (i % columns) * width, (i // columns) * (height + label_height)
        canvas.paste(Image.fromarray(np.asarray(image, dtype=np.uint8)), (x, y + label_height))
        draw.text((x + 6, y + 5), label, fill="black", font=font)
    return np.asarray(canvas)


def write_png(path: str | Path, image: np.ndarray) -> Path:
    from PIL import Image

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
    return path
