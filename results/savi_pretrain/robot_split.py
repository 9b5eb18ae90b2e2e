"""Where does a SAVi put the robot's static parts? (issue 18, 2026-12-24)

FG-ARI with the robot counts the whole robot as one segment. Part of the robot never moves in a 64×64
frontview frame (its base and the links above the workspace), and a reconstruction objective has no reason
to put pixels that never move in the slot of the moving arm rather than in the background's. This script
splits the robot's pixels of the probe's held-out episodes into **static** ones (pixel locations that are
robot in at least ``--static`` of all probe frames, the fitted episodes' included) and **moving** ones (the
rest), and reports, over the frames whose masks are decoded (every ``--mask-stride``-th):

- the static and moving parts' share of the robot's pixels;
- for each part, the share held by the robot's best slot and by the scene's best slot (the slot holding most
  background and table pixels);
- FG-ARI with the robot as ``sold-agent probe`` scores it, and with the static robot pixels left out of the
  score, as background and table are (what the score would be if the base were not asked of the slots).

    python results/savi_pretrain/robot_split.py CHECKPOINT --out robot_split.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from sold_agent import envs
from sold_agent.metrics import adjusted_rand_index, nanmean
from sold_agent.probe.run import savi_and_probe
from sold_agent.probe.slots import savi_slots


def static_robot(segmentation: np.ndarray, robot: int, threshold: float) -> np.ndarray:
    """segmentation (E, T, H, W) -> (H, W) bool: pixel locations that show the robot in at least ``threshold``
    of all frames."""
    return (segmentation == robot).reshape(-1, *segmentation.shape[-2:]).mean(axis=0) >= threshold


def part_shares(
    seg: torch.Tensor, assigned: torch.Tensor, part: torch.Tensor, scene: tuple[int, ...], robot: int
) -> dict[str, float]:
    """seg, assigned (F, P) true ids and slot indices, part (F, P) bool (robot pixels of one part) -> the
    shares of the part's pixels held by the robot's best slot and by the scene's best slot (per frame, then
    averaged over frames that show the part)."""
    num_slots = int(assigned.max()) + 1
    frames = seg.shape[0]

    def per_slot(weights: torch.Tensor) -> torch.Tensor:
        return torch.zeros(frames, num_slots, dtype=torch.float64).scatter_add_(1, assigned, weights.double())

    robot_best = per_slot(seg == robot).argmax(dim=1)
    in_scene = torch.zeros_like(seg, dtype=torch.bool)
    for label in scene:
        in_scene |= seg == label
    scene_best = per_slot(in_scene).argmax(dim=1)
    size = part.sum(dim=1).double()
    shown = size > 0
    held = per_slot(part)
    robot_share = held.gather(1, robot_best[:, None])[:, 0] / size.clamp_min(1)
    scene_share = held.gather(1, scene_best[:, None])[:, 0] / size.clamp_min(1)
    same = robot_best == scene_best
    return {
        "frames": int(shown.sum()),
        "robot_slot_share": float(robot_share[shown].mean()),
        "scene_slot_share": float(scene_share[shown].mean()),
        "robot_slot_is_scene_slot": float(same[shown].double().mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--data", type=Path, default=Path("data/probe"))
    parser.add_argument("--mask-stride", type=int, default=3)
    parser.add_argument("--static", type=float, default=0.95, help="share of frames that makes a pixel static")
    args = parser.parse_args()
    if args.mask_stride < 1:
        raise SystemExit(f"--mask-stride must be >= 1, got {args.mask_stride}")
    if not 0.0 < args.static <= 1.0:
        raise SystemExit(f"--static must be in (0, 1], got {args.static}")
    torch.set_num_threads(1)
    model, state, probe = savi_and_probe(args.checkpoint, args.episodes, args.data, "cpu")
    from sold_envs.core.segmentation import ROBOT

    static = static_robot(probe.segmentation, ROBOT, args.static)  # (H, W)
    _, masks = savi_slots(model, probe.frames, "cpu", masks_for=probe.held_out, mask_stride=args.mask_stride)
    seg = torch.from_numpy(probe.segmentation[probe.held_out][:, :: args.mask_stride]).flatten(0, 1).long()
    masks = masks.flatten(0, 1)  # (F, N, H, W)
    assigned = masks.argmax(dim=1).flatten(1)  # (F, P)
    flat_seg = seg.flatten(1)
    static_flat = torch.from_numpy(static).flatten()[None].expand_as(flat_seg)
    robot_pixels = flat_seg == ROBOT
    static_part, moving_part = robot_pixels & static_flat, robot_pixels & ~static_flat
    scene = envs.scene_ids()
    robot_count = robot_pixels.sum().item()
    valid_all = torch.ones_like(flat_seg, dtype=torch.bool)
    for label in scene:
        valid_all &= flat_seg != label
    result = {
        "checkpoint": str(args.checkpoint),
        "step": state.get("step"),
        "static_threshold": args.static,
        "static_pixel_locations": int(static.sum()),
        "robot_pixels_static_share": float(static_part.sum().item() / max(robot_count, 1)),
        "static": part_shares(flat_seg, assigned, static_part, scene, ROBOT),
        "moving": part_shares(flat_seg, assigned, moving_part, scene, ROBOT),
        "fg_ari_with_robot": nanmean(adjusted_rand_index(flat_seg, assigned, valid_all)),
        "fg_ari_with_moving_robot": nanmean(adjusted_rand_index(flat_seg, assigned, valid_all & ~static_part)),
    }
    print(json.dumps(result, indent=2))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
