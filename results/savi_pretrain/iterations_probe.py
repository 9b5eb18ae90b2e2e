"""How much of a SAVi's probe error comes from carrying slots through time? (issue 18, 2026-12-24)

The probe of ``sold-agent probe`` reads slots encoded as the agent's slot cache does: the first frame with
``iterations_first`` slot-attention iterations from the learned initial slots, every later frame from the
predictor's output with ``iterations`` (1). This script scores the same probe (same 300 episodes, same
held-out third, same fit seed) on the same weights encoded other ways, without any training:

- ``iterations`` = 1 (as trained), 2 or 3 on every later frame (the corrector's weights are shared across
  iterations, so extra iterations at inference are well defined);
- ``per-frame``: every frame encoded on its own from the learned initial slots with ``iterations_first``
  iterations (no predictor), which says whether propagation helps or hurts.

For each it reports the held-out RMSE per entity, per frame range (first frame, frames 2-9, frames 10-26),
FG-ARI with and without the robot, the target's and the robot's best-slot share and purity, and the CPU time.

    python results/savi_pretrain/iterations_probe.py CHECKPOINT --out iterations_probe.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from sold_agent.probe.run import savi_and_probe, score_savi

FRAME_RANGES = {"frame 1": (0, 1), "frames 2-9": (1, 9), "frames 10-26": (9, None)}


class PerFrame(torch.nn.Module):
    """A SAVi whose ``encode`` treats every frame as the first of its own sequence (no predictor)."""

    def __init__(self, model: torch.nn.Module) -> None:
        super().__init__()
        self.model = model

    def encode(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """images (B, T, 3, H, W) -> slots (B, T, N, D), attention (B, T, N, L)."""
        b, t = images.shape[:2]
        slots, attention = self.model.encode(images.flatten(0, 1).unsqueeze(1))  # (B·T, 1, ...)
        return slots.view(b, t, *slots.shape[2:]), attention.view(b, t, *attention.shape[2:])

    def decode(self, slots: torch.Tensor) -> object:  # the SAVi's Decoded
        return self.model.decode(slots)


def range_rmse(pred: np.ndarray, true: np.ndarray, row: int) -> dict[str, float]:
    """pred, true (E, T, 6, 2) pixels -> Euclidean RMSE of entity ``row`` in each frame range."""
    out = {}
    for name, (lo, hi) in FRAME_RANGES.items():
        diff = (pred[:, lo:hi, row] - true[:, lo:hi, row]).reshape(-1, 2)
        diff = diff[~np.isnan(diff).any(axis=1)]
        out[name] = float(np.sqrt((diff**2).sum(axis=1).mean()))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--data", type=Path, default=Path("data/probe"))
    parser.add_argument("--mask-stride", type=int, default=3)
    parser.add_argument("--modes", nargs="+", default=["1", "2", "3", "per-frame"])
    args = parser.parse_args()
    if args.mask_stride < 1:
        raise SystemExit(f"--mask-stride must be >= 1, got {args.mask_stride}")
    unknown = [m for m in args.modes if m not in ("per-frame",) and not (m.isdigit() and int(m) >= 1)]
    if unknown:
        raise SystemExit(f"--modes takes iteration counts >= 1 or per-frame, got {unknown}")
    torch.set_num_threads(1)
    model, state, probe = savi_and_probe(args.checkpoint, args.episodes, args.data, "cpu")
    trained = model.config
    result = {"checkpoint": str(args.checkpoint), "step": state.get("step"), "trained_iterations": trained.iterations}
    for mode in args.modes:
        start = time.process_time()
        if mode == "per-frame":
            model.config = trained
            encoder = PerFrame(model)
        else:
            model.config = dataclasses.replace(trained, iterations=int(mode))
            encoder = model
        scores, fit = score_savi(encoder, probe, "cpu", args.mask_stride)
        result[mode] = {
            "rmse_px": scores["rmse_px"],
            "grip_by_frames": range_rmse(fit.predictions, fit.targets, 0),
            "target_by_frames": range_rmse(fit.predictions, fit.targets, 1),
            "fg_ari": scores["fg_ari"],
            "fg_ari_with_robot": scores["fg_ari_with_robot"],
            "robot": scores["robot"],
            "object0": scores["object0"],
            "cpu_seconds": round(time.process_time() - start, 1),
        }
        r = result[mode]
        print(
            f"{mode:>9}: grip {r['rmse_px']['grip']:.2f} target {r['rmse_px']['target']:.2f} px "
            f"| target by frames {', '.join(f'{v:.2f}' for v in r['target_by_frames'].values())} "
            f"| FG-ARI {r['fg_ari']:.3f} with robot {r['fg_ari_with_robot']:.3f} "
            f"| target slot {r['object0']['share']:.2f}/{r['object0']['purity']:.2f} ({r['cpu_seconds']} s)",
            flush=True,
        )
    model.config = trained
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
