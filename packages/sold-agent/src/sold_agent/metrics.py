"""Decomposition metrics. FG-ARI: the adjusted Rand index between predicted and true segments, counted
over foreground pixels only (Greff et al. 2019; Locatello et al. 2020 use it for Slot Attention)."""

from __future__ import annotations

from collections.abc import Sequence

import torch


def adjusted_rand_index(
    true_ids: torch.Tensor, pred_ids: torch.Tensor, valid: torch.Tensor | None = None
) -> torch.Tensor:
    """Per-item ARI of two labelings. true_ids, pred_ids (B, P) integer; valid (B, P) bool selects pixels.

    -> (B,) float64; NaN for an item without valid pixels. Defined through the pair-counting confusion
    matrix as scikit-learn's ``adjusted_rand_score`` is, including its convention that two labelings
    that agree on every pair (e.g. both a single cluster) score 1.
    """
    if true_ids.shape != pred_ids.shape or true_ids.dim() != 2:
        raise ValueError(
            f"need two (B, P) labelings of the same shape, got {tuple(true_ids.shape)} and {tuple(pred_ids.shape)}"
        )
    if valid is None:
        valid = torch.ones_like(true_ids, dtype=torch.bool)
    true_ids = true_ids.long()
    pred_ids = pred_ids.long()
    if (true_ids < 0).any() or (pred_ids < 0).any():
        raise ValueError("labels must be non-negative")
    kt = int(true_ids.max()) + 1 if true_ids.numel() else 1
    kp = int(pred_ids.max()) + 1 if pred_ids.numel() else 1
    # contingency table per item: counts[b, i, j] = #valid pixels with true i and predicted j
    flat = true_ids * kp + pred_ids
    counts = torch.zeros(true_ids.shape[0], kt * kp, dtype=torch.float64)
    counts.scatter_add_(1, flat, valid.double())
    counts = counts.view(-1, kt, kp)
    n = counts.sum(dim=(1, 2))
    sum_squares = (counts**2).sum(dim=(1, 2))
    true_sizes = counts.sum(dim=2)
    pred_sizes = counts.sum(dim=1)
    # pairs (ordered, i != j): tp together in both, fp together only in pred, fn only in true, tn in neither
    tp = sum_squares - n
    fp = (pred_sizes**2).sum(dim=1) - sum_squares
    fn = (true_sizes**2).sum(dim=1) - sum_squares
    tn = n**2 - tp - fp - fn - n
    denominator = (tp + fn) * (fn + tn) + (tp + fp) * (fp + tn)
    ari = 2.0 * (tp * tn - fn * fp) / denominator
    ari = torch.where((fn == 0) & (fp == 0), torch.ones_like(ari), ari)
    return torch.where(n > 0, ari, torch.full_like(ari, float("nan")))


def fg_ari(segmentation: torch.Tensor, masks: torch.Tensor, background: Sequence[int]) -> torch.Tensor:
    """FG-ARI per image. segmentation (B, H, W) true ids; masks (B, N, H, W) or (B, N, 1, H, W) soft slot masks.

    Each pixel goes to its most probable slot; pixels whose true id is in ``background`` are not counted.
    -> (B,) float64, NaN for an image without foreground pixels.
    """
    if masks.dim() == 5:
        masks = masks.squeeze(2)
    if masks.shape[0] != segmentation.shape[0] or masks.shape[-2:] != segmentation.shape[-2:]:
        raise ValueError(f"masks {tuple(masks.shape)} do not match segmentation {tuple(segmentation.shape)}")
    pred = masks.argmax(dim=1).flatten(1)
    true = segmentation.flatten(1).long()
    valid = torch.ones_like(true, dtype=torch.bool)
    for label in background:
        valid &= true != label
    return adjusted_rand_index(true, pred, valid)


def nanmean(values: torch.Tensor) -> float:
    """Mean over the non-NaN entries (NaN if there are none)."""
    finite = values[~torch.isnan(values)]
    return float(finite.mean()) if finite.numel() else float("nan")
