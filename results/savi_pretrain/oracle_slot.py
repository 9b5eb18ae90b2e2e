"""Where does a SAVi's set probe lose an entity: in finding its slot, or in reading the position from it?

The set probe (``sold-agent probe``) must both pick the slot that holds an entity and read its position.
This script splits the two with the true segmentation as an oracle, on the probe's own 300 episodes
(seeds 5,000,000 on; fitted and held-out episodes as the probe splits them), for the grip site (the robot's
segment) and the target (object 0):

- ``segment_centroid``: the true segment's own centroid against the entity's pixel, the floor of any
  centroid read-out (the grip site is a point on the robot, not its centroid);
- ``mask_centroid``: the centroid of the best slot's decoded mask (the slot holding most of the segment);
- ``vector``: an MLP from the best slot's vector alone to the pixel (fitted on the fitted episodes' frames,
  scored on the held-out ones): the position the slot carries once it is found;
- ``best_slot_holds``: what else the best slot covers (background, table, robot, other objects), also by
  episode kind (random, scripted, mixed: where the gripper comes near the target);
- ``identified``: how often a per-slot classifier of the slot vectors (fitted the same way) picks the best
  slot, and the ``vector`` read-out of the slot it picks (find, then read).

Masks are decoded for every ``--stride``-th frame of every episode, so every number is over those frames.

    python results/savi_pretrain/oracle_slot.py CHECKPOINT --out oracle_slot.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from sklearn.neural_network import MLPClassifier, MLPRegressor

from sold_agent.probe.run import savi_and_probe
from sold_agent.probe.segments import best_slots, segment_ids
from sold_agent.probe.slots import mask_features, savi_slots

ENTITIES = {"grip": ("robot", 0), "target": ("object0", 1)}  # name -> (segment, row in the probe's pixels)


def rmse(pred: np.ndarray, true: np.ndarray) -> float:
    """Euclidean RMSE in pixels over the rows of (F, 2) where neither is NaN."""
    ok = ~(np.isnan(pred).any(axis=1) | np.isnan(true).any(axis=1))
    return float(np.sqrt(((pred[ok] - true[ok]) ** 2).sum(axis=1).mean())) if ok.any() else float("nan")


def segment_centroids(segmentation: np.ndarray, label: int) -> np.ndarray:
    """segmentation (F, H, W) -> the centroid (x = column + 0.5, y = row + 0.5) of label's pixels (F, 2),
    NaN where the segment is absent."""
    inside = torch.from_numpy(segmentation == label).float()[:, None]  # (F, 1, H, W): one 'slot'
    out = mask_features(inside)[:, 0, :2].numpy()
    out[inside.flatten(1).sum(1).numpy() == 0] = np.nan
    return out


def composition(segmentation: np.ndarray, masks: torch.Tensor, best: np.ndarray, label: int) -> dict[str, float]:
    """What the best slot's pixels (each pixel to its most probable slot) are, as mean shares over the frames
    that show the segment: background, table, robot, the segment itself, other objects; and in how many slots
    the segment is split (slots holding at least 10 % of it)."""
    from sold_envs.core.segmentation import BACKGROUND, FIRST_OBJECT, ROBOT, TABLE

    assigned = masks.argmax(dim=1).numpy()  # (F, H, W)
    shown = best >= 0
    own = assigned[shown] == best[shown, None, None]  # (F', H, W) the best slot's pixels
    seg = segmentation[shown]
    size = own.sum(axis=(1, 2)).clip(min=1)
    inside = seg == label
    parts = {
        "background": seg == BACKGROUND,
        "table": seg == TABLE,
        "robot": seg == ROBOT if label != ROBOT else np.zeros_like(inside),
        "itself": inside,
        "other_objects": (seg >= FIRST_OBJECT) & ~inside,
    }
    out = {name: float(((own & part).sum(axis=(1, 2)) / size).mean()) for name, part in parts.items()}
    held = np.stack([((assigned[shown] == k) & inside).sum(axis=(1, 2)) for k in range(masks.shape[1])], 1)
    out["slots_holding_10pct"] = float((held >= 0.1 * inside.sum(axis=(1, 2), keepdims=False)[:, None]).sum(1).mean())
    return out


def split_scores(
    slots: np.ndarray, centroids: np.ndarray, best: np.ndarray, pixel: np.ndarray, fitted: np.ndarray, seed: int
) -> dict[str, float]:
    """slots (F, N, D), centroids (F, N, 2) of the decoded masks, best (F,) the best slot (-1 where absent),
    pixel (F, 2) the entity's true pixel, fitted (F,) bool -> RMSE of the best slot's mask centroid and of
    the best slot's vector read-out, the share of held-out frames whose best slot the classifier picks, and
    the read-out of the picked slot (all scored on the frames not fitted)."""
    shown = (best >= 0) & ~np.isnan(pixel).any(axis=1)
    rows = np.arange(len(best))
    fit, held = shown & fitted, shown & ~fitted
    vectors = slots[rows, np.maximum(best, 0)]  # (F, D)
    reader = MLPRegressor(hidden_layer_sizes=(128, 128), max_iter=300, early_stopping=True, random_state=seed)
    reader.fit(vectors[fit], pixel[fit])
    n, d = slots.shape[1:]
    is_best = (np.arange(n)[None] == best[:, None]).reshape(-1)  # (F * N,)
    chooser = MLPClassifier(hidden_layer_sizes=(128, 128), max_iter=300, early_stopping=True, random_state=seed)
    chooser.fit(slots[fit].reshape(-1, d), is_best.reshape(-1, n)[fit].reshape(-1))
    odds = chooser.predict_proba(slots[held].reshape(-1, d))[:, 1].reshape(-1, n)
    picked = odds.argmax(axis=1)
    return {
        "frames_fitted": int(fit.sum()),
        "frames_scored": int(held.sum()),
        "mask_centroid_px": rmse(centroids[rows[held], best[held]], pixel[held]),
        "vector_px": rmse(reader.predict(vectors[held]), pixel[held]),
        "identified": float((picked == best[held]).mean()),
        "identified_then_vector_px": rmse(reader.predict(slots[rows[held], picked]), pixel[held]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoint", type=Path)
    parser.add_argument("--env", default=None, help="the probe's task (default: the checkpoint's)")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--data", type=Path, default=Path("data/probe"))
    parser.add_argument("--stride", type=int, default=3, help="decode every k-th frame")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    if args.stride < 1:
        raise SystemExit("--stride must be >= 1")
    start = time.process_time()
    model, state, probe = savi_and_probe(args.checkpoint, args.episodes, args.data, "cpu", args.env)
    env_id = probe.env_id
    every = np.ones(len(probe.frames), bool)
    slots, masks = savi_slots(model, probe.frames, masks_for=every, mask_stride=args.stride)
    slots = slots[:, :: args.stride]  # (E, T', N, D), the decoded frames
    e, t = slots.shape[:2]
    masks = masks.flatten(0, 1)  # (F, N, H, W)
    seg = probe.segmentation[:, :: args.stride].reshape(e * t, *probe.segmentation.shape[2:])
    pixels = probe.pixels[:, :: args.stride].reshape(e * t, 6, 2).astype(np.float64)
    fitted = np.repeat(~probe.held_out, t)
    kinds = np.repeat(probe.kinds, t)  # random, scripted, mixed per frame
    flat = slots.reshape(e * t, *slots.shape[2:])
    centroids = mask_features(masks)[..., :2].numpy()  # (F, N, 2)
    best = best_slots(torch.from_numpy(seg).long(), masks)
    ids = segment_ids()
    result = {"checkpoint": str(args.checkpoint), "step": state.get("step"), "env_id": env_id, "stride": args.stride}
    for name, (segment, row) in ENTITIES.items():
        held = ~fitted
        result[name] = {
            "segment_centroid_px": rmse(segment_centroids(seg[held], ids[segment]), pixels[held, row]),
            **split_scores(flat, centroids, best[segment]["slot"], pixels[:, row], fitted, args.seed),
            "best_slot_holds": composition(
                seg[held], masks[torch.from_numpy(held)], best[segment]["slot"][held], ids[segment]
            ),
            "best_slot_holds_by_kind": {
                str(kind): composition(
                    seg[mine], masks[torch.from_numpy(mine)], best[segment]["slot"][mine], ids[segment]
                )
                for kind in np.unique(probe.kinds)
                for mine in [held & (kinds == kind)]
            },
        }
        print(name, json.dumps(result[name]), flush=True)
    result["cpu_seconds"] = round(time.process_time() - start, 1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
