"""Score a pre-trained SAVi on a dataset's validation split: reconstruction MSE and FG-ARI.

    python results/savi_pretrain/score.py --checkpoint RUN/checkpoints/best.pt --data DATA [--frames 8]

Every validation episode is encoded from its first frame (learned initial slots, then the predictor),
``--frames`` frames long; FG-ARI is averaged over all frames with foreground. Prints one JSON object
(and writes it with ``--out``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from sold_agent.data.offline import EpisodeDataset
from sold_agent.train.pretrain import evaluate, hardware, load_savi


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", type=Path, required=True)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--grid", type=Path, help="also write the reconstruction grid of validation episodes here")
    parser.add_argument("--grid-episodes", type=int, nargs="+", default=[0, 1])
    args = parser.parse_args()
    model, state = load_savi(args.checkpoint)
    val = EpisodeDataset.load(args.data, "val")
    frames, segmentation = val.first_windows(len(val), args.frames)
    scores = evaluate(model, frames, segmentation, args.batch, torch.device("cpu"))
    first = evaluate(model, frames[:, :1], segmentation[:, :1], args.batch, torch.device("cpu"))
    result = {
        "checkpoint": str(args.checkpoint),
        "step": state["step"],
        "preset": state["preset"],
        "env_id": val.manifest.env_id,
        "val_episodes": len(val),
        "frames": args.frames,
        **scores,
        "val/fg_ari_first_frame": first["val/fg_ari"],
        "hardware": hardware(),
    }
    if args.grid:
        import numpy as np

        from sold_agent.logging.images import save_png
        from sold_agent.train.pretrain import grid_image

        grids = [grid_image(model, frames[e], torch.device("cpu")) for e in args.grid_episodes]
        gap = np.full((grids[0].shape[0], 8, 3), 255, np.uint8)
        save_png(np.concatenate([part for g in grids for part in (g, gap)][:-1], axis=1), args.grid)
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
