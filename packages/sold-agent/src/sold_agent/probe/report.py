"""The probe's PNG: held-out frames with the true (green) and probed (red) grip site and target, a scatter of
probed against true pixel coordinates, and the best-slot share and purity per segment."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw

from sold_agent.probe.set_probe import ProbeFit

SCALE = 4  # frames are drawn at 4x
GREEN, RED, GREY = (40, 200, 60), (230, 40, 40), (150, 150, 150)


def _cross(draw: ImageDraw.ImageDraw, x: float, y: float, color: tuple[int, int, int], ox: int, oy: int) -> None:
    if np.isnan(x) or np.isnan(y):
        return
    cx, cy = ox + x * SCALE, oy + y * SCALE
    draw.line([(cx - 5, cy), (cx + 5, cy)], fill=color, width=2)
    draw.line([(cx, cy - 5), (cx, cy + 5)], fill=color, width=2)


def probe_picture(frames: np.ndarray, fit: ProbeFit, scores: dict[str, Any], title: str, path: Path) -> None:
    """frames uint8 (E_held, T, H, W, 3) of the held-out episodes, in ``fit.scored_episodes`` order."""
    size = frames.shape[2]
    tile = size * SCALE
    columns = 6
    picks = [((i * max(1, len(frames) // columns)) % len(frames), (7 * i) % frames.shape[1]) for i in range(columns)]
    plot = 220
    width = columns * (tile + 4) + 4
    height = 24 + tile + 8 + plot + 40
    image = Image.new("RGB", (max(width, 3 * (plot + 30) + 260), height), (255, 255, 255))
    draw = ImageDraw.Draw(image)
    draw.text((4, 4), title, fill=(0, 0, 0))
    for c, (e, t) in enumerate(picks):
        ox, oy = 4 + c * (tile + 4), 24
        image.paste(Image.fromarray(frames[e, t]).resize((tile, tile), Image.NEAREST), (ox, oy))
        for row, marker in ((0, "g"), (1, "t")):
            _cross(draw, *fit.targets[e, t, row], GREEN, ox, oy)
            _cross(draw, *fit.predictions[e, t, row], RED, ox, oy)
            del marker
    draw.text((4, 24 + tile + 2), "green: true, red: probed (grip site and target)", fill=(0, 0, 0))
    top = 24 + tile + 16
    for k, (name, row) in enumerate((("grip", 0), ("target", 1))):
        ox = 4 + k * (plot + 30)
        draw.rectangle([ox, top, ox + plot, top + plot], outline=GREY)
        draw.line([(ox, top + plot), (ox + plot, top)], fill=GREY)
        true = fit.targets[:, :, row].reshape(-1, 2)
        pred = fit.predictions[:, :, row].reshape(-1, 2)
        keep = ~np.isnan(true).any(axis=1)
        for axis, color in ((0, RED), (1, (40, 90, 230))):
            for tv, pv in zip(true[keep, axis][::3], pred[keep, axis][::3], strict=True):
                px, py = ox + tv / size * plot, top + plot - np.clip(pv / size, 0, 1) * plot
                draw.point((px, py), fill=color)
        rmse = fit.rmse[name]
        draw.text((ox, top + plot + 4), f"{name}: probed vs true x (red), y (blue); RMSE {rmse:.2f} px", fill=(0, 0, 0))
    ox = 4 + 2 * (plot + 30)
    names = [n for n in scores if isinstance(scores[n], dict) and "share" in scores[n]]
    draw.text((ox, top - 12), "best slot per segment: share (dark), purity (light)", fill=(0, 0, 0))
    for k, name in enumerate(names):
        y = top + 8 + k * 30
        draw.text((ox, y), name, fill=(0, 0, 0))
        share, purity = scores[name]["share"], scores[name]["purity"]
        draw.rectangle([ox + 60, y, ox + 60 + share * 180, y + 10], fill=(60, 60, 160))
        draw.rectangle([ox + 60, y + 12, ox + 60 + purity * 180, y + 22], fill=(150, 150, 230))
        draw.text((ox + 250, y + 4), f"{share:.2f} / {purity:.2f}", fill=(0, 0, 0))
    y = top + 8 + len(names) * 30
    draw.text((ox, y), f"FG-ARI {scores['fg_ari']:.3f}, with robot {scores['fg_ari_with_robot']:.3f}", fill=(0, 0, 0))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    image.save(path)
