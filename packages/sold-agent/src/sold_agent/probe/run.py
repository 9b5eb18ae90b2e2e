"""``sold-agent probe CHECKPOINT``: how well one frame's slots of a pre-trained SAVi locate each scene entity
(issue 18). Writes ``probe.json`` and ``probe.png`` into ``--out``.

The episodes (``sold_agent.probe.episodes``): ``--episodes`` of the checkpoint's task on the probe's own
seeds, a third each random, scripted and mixed, two thirds fitted and one third held out by episode. Scores,
all on the held-out episodes only: the set probe's RMSE in pixels (grip site, target, distractors), FG-ARI
with and without the robot, and each segment's best-slot share and purity (``sold_agent.probe.segments``).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import tyro

from sold_agent.config import resolve_device
from sold_agent.probe.episodes import PROBE_SEED_BASE, ProbeEpisodes, overlap_with_pretraining, probe_episodes
from sold_agent.probe.report import probe_picture
from sold_agent.probe.segments import segment_scores
from sold_agent.probe.set_probe import ProbeFit, fit_probe
from sold_agent.probe.slots import savi_mask_features, savi_slots
from sold_agent.world_model.savi.model import SAVi


def score_savi(
    model: SAVi,
    probe: ProbeEpisodes,
    device: torch.device | str = "cpu",
    mask_stride: int = 1,
    seed: int = 0,
    fit_steps: int = 1500,
    with_mask_features: bool = False,
) -> tuple[dict[str, Any], ProbeFit]:
    """Probe a SAVi on the probe's episodes -> (scores, the probe fit). Masks (for FG-ARI and the best-slot
    scores) are decoded for every ``mask_stride``-th frame of the held-out episodes. ``with_mask_features``
    also fits the same set probe to each slot's mask centroid and area (every frame decoded), alone and
    beside the slot vector: ``mask_feature_rmse_px``, scored on the same held-out episodes."""
    slots, masks = savi_slots(model, probe.frames, device, masks_for=probe.held_out, mask_stride=mask_stride)
    size = probe.frames.shape[2]
    fit = fit_probe(slots, probe.pixels, probe.held_out, size, seed=seed, steps=fit_steps)
    seg = torch.from_numpy(probe.segmentation[probe.held_out][:, ::mask_stride])
    scores = {**position_scores(fit), **segment_scores(seg, masks)}
    if with_mask_features:
        features = savi_mask_features(model, probe.frames, device)
        both = np.concatenate([slots, features], axis=-1)
        scores["mask_feature_rmse_px"] = {
            "centroids": fit_probe(features, probe.pixels, probe.held_out, size, seed=seed, steps=fit_steps).rmse,
            "slots_and_centroids": fit_probe(both, probe.pixels, probe.held_out, size, seed=seed, steps=fit_steps).rmse,
        }
    return scores, fit


def position_scores(fit: ProbeFit) -> dict[str, Any]:
    return {
        "rmse_px": fit.rmse,
        "rmse_px_per_axis": fit.rmse_axis,
        "spread_px": fit.spread,
        "probe_steps": fit.steps,
    }


def flat_metrics(scores: dict[str, Any], prefix: str = "probe/") -> dict[str, float]:
    """The headline numbers as flat scalars for metrics.jsonl."""
    out = {f"{prefix}{name}_rmse_px": value for name, value in scores["rmse_px"].items()}
    out[f"{prefix}fg_ari"] = scores["fg_ari"]
    out[f"{prefix}fg_ari_with_robot"] = scores["fg_ari_with_robot"]
    for kind, errors in scores.get("mask_feature_rmse_px", {}).items():
        out.update({f"{prefix}{name}_rmse_px_{kind}": value for name, value in errors.items()})
    for name in ("robot", "object0"):
        if name in scores:
            out[f"{prefix}{name}_share"] = scores[name]["share"]
            out[f"{prefix}{name}_purity"] = scores[name]["purity"]
    return out


@dataclass
class ProbeRun:
    """Probe a pre-trained SAVi: how well one frame's slots locate the grip site and the objects."""

    checkpoint: tyro.conf.Positional[Path]
    """a `sold-agent pretrain` checkpoint of SAVi (checkpoints/latest.pt, best.pt or an exported savi.pt)"""
    out: Path | None = None
    """folder for probe.json and probe.png (default: <checkpoint folder>/probe-<checkpoint name>)"""
    env: str | None = None
    """the task of the probe's episodes (default: the checkpoint's pre-training task)"""
    episodes: int = 300
    """probe episodes (seeds 5,000,000 on; a third random, scripted, mixed; a third held out)"""
    data: Path = Path("data/probe")
    """where the probe's episodes are kept once collected (regenerated from their seeds when missing)"""
    mask_stride: int = 1
    """decode masks for every k-th frame of the held-out episodes (FG-ARI, share, purity)"""
    seed: int = 0
    """the probe's initialisation and batches"""
    fit_steps: int = 1500
    """gradient steps of the probe fit"""
    mask_features: bool = False
    """also probe each slot's decoded mask centroid and area, alone and beside the slot vector (every frame of
    every probe episode decoded: about as much CPU again as the slots)"""
    device: str = "auto"


def savi_and_probe(
    checkpoint: Path, count: int, root: Path, device: torch.device | str, env: str | None = None
) -> tuple[SAVi, dict[str, Any], ProbeEpisodes]:
    """A pre-trained SAVi (a checkpoint, whole or in parts), its checkpoint state, and ``count`` probe episodes
    (collected once into ``root``) of the task it was pre-trained on, or of ``env``, as long as its
    pre-training episodes. Shared by ``sold-agent probe`` and the diagnostics of results/savi_pretrain/."""
    from sold_agent.train.checkpoint import checkpoint_exists  # one-way: the probe reads pre-training checkpoints
    from sold_agent.train.pretrained import load_savi

    path = Path(checkpoint)
    if not checkpoint_exists(path):
        raise FileNotFoundError(f"--checkpoint {path} does not exist")
    model, state = load_savi(path, device)
    data = state.get("extra", {}).get("data") or {}
    env_id = env or data.get("env_id")
    if env_id is None:
        raise ValueError(f"{path} does not record its pre-training task; pass --env")
    steps = int(data.get("episode_steps", 25))  # the pre-training episodes' length (25 agent steps, §13.1)
    probe = probe_episodes(env_id, count, root, steps, env_kwargs=data.get("env_kwargs") or {})
    return model, state, probe


def run_probe(run: ProbeRun) -> dict[str, Any]:
    if run.mask_stride < 1:
        raise ValueError(f"--mask-stride must be >= 1, got {run.mask_stride}")
    path = Path(run.checkpoint)
    device = resolve_device(run.device)
    out = Path(run.out) if run.out is not None else path.parent / f"probe-{path.stem}"
    start = time.process_time()
    model, state, probe = savi_and_probe(path, run.episodes, run.data, device, run.env)
    env_id, data = probe.env_id, state.get("extra", {}).get("data") or {}
    scores, fit = score_savi(model, probe, device, run.mask_stride, run.seed, run.fit_steps, run.mask_features)
    result = {
        "checkpoint": str(path),
        "step": state.get("step"),
        "env_id": env_id,
        "episodes": {
            "count": run.episodes,
            "seeds": [PROBE_SEED_BASE, PROBE_SEED_BASE + run.episodes - 1],
            "held_out": int(probe.held_out.sum()),
            "kinds": "random, scripted, mixed by episode index mod 3; held out: (index // 3) % 3 == 2",
            "overlap_with_pretraining_seeds": overlap_with_pretraining(probe, data),
        },
        "mask_stride": run.mask_stride,
        **scores,
        "cpu_seconds": round(time.process_time() - start, 1),
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "probe.json").write_text(json.dumps(result, indent=2) + "\n")
    title = f"{env_id}, step {state.get('step')}: set probe on {int(probe.held_out.sum())} held-out episodes"
    probe_picture(probe.frames[probe.held_out], fit, scores, title, out / "probe.png")
    return {"out": str(out), **flat_metrics(scores, "")}


__all__ = ["ProbeRun", "flat_metrics", "np", "run_probe", "score_savi"]
