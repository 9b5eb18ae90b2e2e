"""S7 (ours, off in every preset): a foreground-weighted reconstruction loss for SAVi pre-training.

The sphere a Reach task is about covers about 1 % of a 64×64 frame, so the plain MSE barely charges a slot
for sharing it with the table or the gripper (issue 18, ``oracle_slot.py``). S7 weighs each pixel by how far
it lies from the data's background: the per-pixel median of training frames spread over episodes and time.
The camera is fixed, so that median is the table, the sky and the robot's base, and whatever moves (the
gripper, the spheres, the blocks) stands out. It is computed from the frames alone, never from the
segmentation, so S7 is unsupervised (unlike S5).

    w = 1 + weight · min(1, ‖x − b‖₂ / tau)          per pixel, ‖·‖₂ over RGB in [0, 1]
    loss = mean over pixels and channels of w · (x̂ − x)²    the plain MSE when weight = 0

The mean is over elements, not normalised by Σ w, so that micro-batches weighted by their share give the
same loss and gradient as one pass (decision A9); the loss grows by the mean weight (about 1 + weight times
the foreground's share of the frame).
"""

from __future__ import annotations

import numpy as np
import torch

from sold_agent.data.offline import EpisodeDataset, to_float_images


def background_frame(dataset: EpisodeDataset, count: int = 1024) -> torch.Tensor:
    """The per-pixel median of ``count`` training frames, episodes spread evenly over the split and frame
    indices cycling through the episode (so that no one robot pose dominates) -> float (3, H, W) in [0, 1].
    Deterministic: the same data gives the same background, with no random draw."""
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    count = min(count, len(dataset) * dataset.episode_length)
    episodes = np.linspace(0, len(dataset) - 1, count).round().astype(np.int64)
    # a stride coprime with most episode lengths walks through every frame index
    steps = (np.arange(count, dtype=np.int64) * 7) % dataset.episode_length
    frames = dataset.frames_at(episodes, steps[:, None])[:, 0]  # (K, H, W, 3) uint8
    median = torch.from_numpy(np.median(frames.numpy(), axis=0).astype(np.uint8))
    return to_float_images(median)


def foreground_weights(images: torch.Tensor, background: torch.Tensor, weight: float, tau: float) -> torch.Tensor:
    """images (..., 3, H, W) and background (3, H, W), both in [0, 1] -> weights (..., 1, H, W) in
    [1, 1 + weight]: 1 on the background, 1 + weight where a pixel is at least ``tau`` from it."""
    if weight < 0 or tau <= 0:
        raise ValueError(f"need weight >= 0 and tau > 0, got {weight} and {tau}")
    distance = (images - background).square().sum(dim=-3, keepdim=True).sqrt()
    return 1.0 + weight * (distance / tau).clamp(max=1.0)


def weighted_mse(reconstruction: torch.Tensor, images: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """reconstruction, images (..., C, H, W); weights (..., 1, H, W) -> mean of weights · squared error over
    every element (a scalar); ``F.mse_loss`` when every weight is 1."""
    return (weights * (reconstruction - images).square()).mean()
