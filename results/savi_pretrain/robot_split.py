"""Where does a SAVi put the robot's static parts? (issue 18, 2026-12-24)

FG-ARI with the robot counts the whole robot as one segment. Part of the robot never moves in a 64×64
frontview frame (its base and the links above the workspace), and a reconstruction objective has no reason
to put pixels that never move in the slot of the moving arm rather than in the background's. This script
splits the robot's pixels of the probe's held-out episodes into **static** ones (pixel locations that are
robot in at least ``--static`` of all probe frames, the fitted episodes' included) and **moving** ones (the
rest), and reports, over the frames whose masks are decoded (every ``--mask-stride``-th):

- the static and moving parts' share of the robot's pixels;
- for each part, the share held by the robot's best slot and by the scene's best slot (the slot holding most
  background and table pixels), and how often those are one slot;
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
from sold_agent.metrics import adjusted_rand_index, fg_ari, nanmean
from sold_agent.probe.run import savi_and_probe
from sold_agent.probe.segments import best_slots
from sold_agent.probe.slots import savi_slots


def static_robot(segmentation: np.ndarray, robot: int, threshold: float) -> np.ndarray:
    """segmentation (E, T, H, W) -> (H, W) bool: pixel locations that show the robot in at least ``threshold``
    of all frames."""
    return (segmentation == robot).reshape(-1, *segmentation.shape[-2:]).mean(axis=0) >= threshold


def best_slot_of(seg: torch.Tensor, assigned: torch.Tensor, labels: tuple[int, ...], num_slots: int) -> torch.Tensor:
    """seg, assigned (F, P) true ids and slot indices -> (F,) the slot holding most pixels of ``labels``."""
    inside = torch.isin(seg, torch.tensor(labels)).double()
    return torch.zeros(seg.shape[0], num_slots, dtype=torch.float64).scatter_add_(1, assigned, inside).argmax(dim=1)


def part_shares(assigned: torch.Tensor, part: torch.Tensor, slots: dict[str, torch.Tensor]) -> dict[str, float]:
    """assigned (F, P) slot indices, part (F, P) bool (robot pixels of one part), slots: name -> (F,) a slot per
    frame -> the share of the part's pixels each named slot holds, averaged over the frames that show the part."""
    size = part.sum(dim=1).double()
    shown = size > 0
    out: dict[str, float] = {"frames": int(shown.sum())}
    for name, slot in slots.items():
        held = (part & (assigned == slot[:, None])).sum(dim=1).double()
        out[f"{name}_slot_share"] = float((held[shown] / size[shown]).mean())
    return out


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
    robot_pixels = flat_seg == ROBOT
    static_part = robot_pixels & torch.from_numpy(static).flatten()[None]
    moving_part = robot_pixels & ~static_part
    scene = tuple(envs.scene_ids())
    slots = {  # per frame: the robot's best slot (as `probe` picks it) and the background's and table's
        "robot": torch.from_numpy(best_slots(seg, masks)["robot"]["slot"]),
        "scene": best_slot_of(flat_seg, assigned, scene, masks.shape[1]),
    }
    shown = robot_pixels.any(dim=1)
    foreground = ~torch.isin(flat_seg, torch.tensor(scene))
    result = {
        "checkpoint": str(args.checkpoint),
        "step": state.get("step"),
        "static_threshold": args.static,
        "static_pixel_locations": int(static.sum()),
        "robot_pixels_static_share": float(static_part.sum() / robot_pixels.sum().clamp_min(1)),
        "robot_slot_is_scene_slot": float((slots["robot"] == slots["scene"])[shown].double().mean()),
        "static": part_shares(assigned, static_part, slots),
        "moving": part_shares(assigned, moving_part, slots),
        "fg_ari_with_robot": nanmean(fg_ari(seg, masks, scene)),
        "fg_ari_with_moving_robot": nanmean(adjusted_rand_index(flat_seg, assigned, foreground & ~static_part)),
    }
    print(json.dumps(result, indent=2))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
