"""A permutation-invariant read-out of one frame's slots (issue 18): which pixel holds each scene entity?

``SetProbe`` applies one MLP to every slot, pools over the slots (mean and max, concatenated: both are
symmetric in the slots), then an MLP to the targets. Targets of one frame: the grip site (x, y), the target
object 0 (x, y), then the distractors' (x, y) sorted by x (the distractors are exchangeable, so only their
set has a position; sorting gives it a fixed order), NaN where an object is absent. Pixels are divided by the
image size for fitting; errors are reported in pixels.

The probe is fitted on the fitted episodes only (a tenth of them, by episode, chooses the stopping step) and
scored on the held-out episodes only.
"""

from __future__ import annotations

import copy
import warnings
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn


def probe_targets(pixels: np.ndarray) -> np.ndarray:
    """pixels (..., 6, 2) of grip site and objects 0..4 -> targets (..., 6, 2): grip, object 0, then the
    distractors sorted by x (absent ones, NaN, last)."""
    pixels = np.asarray(pixels, np.float64)
    out = pixels.copy()
    distractors = pixels[..., 2:, :]
    key = np.where(np.isnan(distractors[..., 0]), np.inf, distractors[..., 0])
    order = np.argsort(key, axis=-1, kind="stable")
    out[..., 2:, :] = np.take_along_axis(distractors, order[..., None], axis=-2)
    return out


class SetProbe(nn.Module):
    def __init__(self, slot_dim: int, outputs: int, hidden: int = 128) -> None:
        super().__init__()
        self.per_slot = nn.Sequential(
            nn.Linear(slot_dim, hidden), nn.SiLU(), nn.Linear(hidden, hidden), nn.SiLU(), nn.Linear(hidden, hidden)
        )
        self.head = nn.Sequential(nn.Linear(2 * hidden, hidden), nn.SiLU(), nn.Linear(hidden, outputs))

    def forward(self, slots: torch.Tensor) -> torch.Tensor:
        """slots (B, N, D) -> (B, outputs)."""
        h = self.per_slot(slots)
        return self.head(torch.cat([h.mean(dim=1), h.amax(dim=1)], dim=-1))


@dataclass
class ProbeFit:
    """RMSE in pixels on the held-out frames: Euclidean (sqrt of the mean squared distance) per entity
    (grip, target, distractors pooled) and per axis; the fitted and scored episode indices; predictions."""

    rmse: dict[str, float]
    rmse_axis: dict[str, list[float]]
    spread: dict[str, float]
    fit_episodes: list[int]
    scored_episodes: list[int]
    predictions: np.ndarray  # (E_held, T, 6, 2) pixels
    targets: np.ndarray  # (E_held, T, 6, 2) pixels, NaN where absent
    steps: int


ENTITY_GROUPS = {"grip": [0], "target": [1], "distractors": [2, 3, 4, 5]}


def _errors(pred: np.ndarray, true: np.ndarray) -> tuple[dict[str, float], dict[str, list[float]]]:
    """pred, true (F, 6, 2) pixels -> Euclidean RMSE and per-axis RMSE per entity group (NaN rows skipped)."""
    rmse, axis = {}, {}
    for name, rows in ENTITY_GROUPS.items():
        diff = (pred[:, rows] - true[:, rows]).reshape(-1, 2)
        diff = diff[~np.isnan(diff).any(axis=1)]
        if len(diff) == 0:
            rmse[name], axis[name] = float("nan"), [float("nan")] * 2
            continue
        rmse[name] = float(np.sqrt((diff**2).sum(axis=1).mean()))
        axis[name] = [float(v) for v in np.sqrt((diff**2).mean(axis=0))]
    return rmse, axis


def fit_probe(
    slots: np.ndarray,
    pixels: np.ndarray,
    held: np.ndarray,
    image_size: int,
    seed: int = 0,
    steps: int = 1500,
    batch: int = 128,
    lr: float = 3e-3,
    hidden: int = 128,
) -> ProbeFit:
    """Fit a SetProbe from one frame's slots to the entity pixels and score it on the held-out episodes.

    slots (E, T, N, D), pixels (E, T, 6, 2), held (E,) bool. The fitted episodes are split once more by
    episode (every tenth) to pick the step with the lowest error; held-out episodes are only predicted.
    """
    slots = np.asarray(slots, np.float32)
    held = np.asarray(held, bool)
    if slots.shape[:2] != pixels.shape[:2] or len(held) != len(slots):
        raise ValueError(f"slots {slots.shape}, pixels {pixels.shape} and held {held.shape} do not match")
    if held.all() or not held.any():
        raise ValueError("the probe needs both fitted and held-out episodes")
    fit_ids = np.flatnonzero(~held)
    scored_ids = np.flatnonzero(held)
    stop_ids, train_ids = fit_ids[::10], np.setdiff1d(fit_ids, fit_ids[::10])
    targets = probe_targets(pixels)
    d = slots.shape[-1]
    flat = torch.from_numpy(slots[train_ids].reshape(-1, *slots.shape[2:]))
    mean = flat.mean(dim=(0, 1))
    std = flat.std(dim=(0, 1)).clamp_min(1e-6)

    def inputs(ids: np.ndarray) -> torch.Tensor:
        return (torch.from_numpy(slots[ids].reshape(-1, *slots.shape[2:])) - mean) / std

    def labels(ids: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(targets[ids].reshape(len(ids) * slots.shape[1], -1).astype(np.float32)) / image_size

    x_train, y_train = inputs(train_ids), labels(train_ids)
    x_stop, y_stop = inputs(stop_ids), labels(stop_ids)
    generator = torch.Generator().manual_seed(seed)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = SetProbe(d, y_train.shape[1], hidden)
    optimizer = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, steps)

    def loss_of(pred: torch.Tensor, true: torch.Tensor) -> torch.Tensor:
        present = ~torch.isnan(true)
        return ((pred - true.nan_to_num()) ** 2 * present).sum() / present.sum().clamp_min(1)

    best, best_state, best_step = float("inf"), copy.deepcopy(model.state_dict()), 0
    check_every = max(1, steps // 30)
    for step in range(steps):
        index = torch.randint(len(x_train), (batch,), generator=generator)
        loss = loss_of(model(x_train[index]), y_train[index])
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        schedule.step()
        if (step + 1) % check_every == 0 or step + 1 == steps:
            with torch.no_grad():
                stop_loss = float(loss_of(model(x_stop), y_stop))
            if stop_loss < best:
                best, best_state, best_step = stop_loss, copy.deepcopy(model.state_dict()), step + 1
    model.load_state_dict(best_state)
    with torch.no_grad():
        pred = model(inputs(scored_ids)).numpy() * image_size
    shape = (len(scored_ids), slots.shape[1], 6, 2)
    pred = pred.reshape(shape)
    true = targets[scored_ids].reshape(shape)
    rmse, axis = _errors(pred.reshape(-1, 6, 2), true.reshape(-1, 6, 2))
    # the error of always predicting the fitted frames' mean: what a probe that read nothing would score
    with warnings.catch_warnings():  # an entity absent from every fitted frame has no mean (NaN, not scored)
        warnings.simplefilter("ignore", RuntimeWarning)
        fit_mean = np.nanmean(targets[fit_ids].reshape(-1, 6, 2), axis=0)
    spread, _ = _errors(np.broadcast_to(fit_mean, true.reshape(-1, 6, 2).shape), true.reshape(-1, 6, 2))
    return ProbeFit(rmse, axis, spread, fit_ids.tolist(), scored_ids.tolist(), pred, true, best_step)
