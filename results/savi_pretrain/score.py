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
    text = json.dumps(result, indent=2)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
