"""What S7's weights cover: the foreground share of each ground-truth segment on a dataset's frames.

    python results/savi_pretrain/foreground_share.py data/reach-thirds --out results/savi_pretrain/foreground_share

Needs the agent's venv and data collected with ``--segmentation``. Computes S7's background (the per-pixel
median frame, ``sold_agent.train.foreground.background_frame``) and, on 400 training frames drawn with a
seeded generator, the mean of min(1, ‖x − b‖ / tau) over each segment id: 0 is the background, 1 the table,
2 the robot, 3 on the objects (object 0, the target, first). The segmentation is read for this report only;
S7 itself never sees it. Writes OUT.json and OUT.png (the median frame and three frames with the weighted
region outlined).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sold_agent.data.offline import EpisodeDataset, to_float_images
from sold_agent.train.foreground import background_frame, foreground_weights


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("data", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--frames", type=int, default=400)
    parser.add_argument("--tau", type=float, default=0.1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    dataset = EpisodeDataset.load(args.data, "train")
    if dataset.shard_segmentation is None:
        raise SystemExit(f"{args.data} has no segmentation: collect it with --segmentation")
    background = background_frame(dataset)
    rng = np.random.default_rng(args.seed)
    episodes = rng.integers(0, len(dataset), args.frames)
    steps = rng.integers(0, dataset.episode_length, args.frames)[:, None]
    frames = to_float_images(dataset.frames_at(episodes, steps))[:, 0]  # (K, 3, H, W)
    segmentation = dataset._gather(dataset.shard_segmentation, episodes, steps)[:, 0].numpy()  # (K, H, W)
    share = (foreground_weights(frames, background, 1.0, args.tau) - 1.0)[:, 0].numpy()  # (K, H, W) in [0, 1]
    names = {0: "background", 1: "table", 2: "robot"}
    segments = {}
    for index in np.unique(segmentation):
        mask = segmentation == index
        name = names.get(int(index), f"object{int(index) - 3}")
        segments[name] = {"pixel_share": float(mask.mean()), "mean_weight": float(share[mask].mean())}
    result = {
        "data": str(args.data),
        "frames": args.frames,
        "seed": args.seed,
        "tau": args.tau,
        "foreground_share": float(share.mean()),
        "segments": segments,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 4, figsize=(12, 3.2))
    axes[0].imshow(background.permute(1, 2, 0).numpy())
    axes[0].set_title("median frame (S7's background)")
    for k in range(3):
        axes[k + 1].imshow(frames[k].permute(1, 2, 0).numpy())
        axes[k + 1].contour(share[k], levels=[0.5], colors="yellow", linewidths=0.7)
        axes[k + 1].set_title(f"frame {k}: foreground {share[k].mean():.3f}")
    for axis in axes:
        axis.axis("off")
    figure.tight_layout()
    figure.savefig(args.out.with_suffix(".png"), dpi=100)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
