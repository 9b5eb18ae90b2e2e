"""Episode datasets for autoencoder pre-training (agent.md §13.2), held in memory as uint8."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from sold_agent.data.episodes import DatasetError, Manifest, existing_shards, read_manifest, read_shard, shard_path


def to_float_images(frames: torch.Tensor) -> torch.Tensor:
    """uint8 (..., H, W, 3) -> float (..., 3, H, W) in [0, 1]. The one place where images are converted."""
    return frames.movedim(-1, -3).float().div_(255.0)


class EpisodeDataset:
    """All episodes of one split: frames (E, L, H, W, 3) uint8 and, if collected, segmentation (E, L, H, W)."""

    def __init__(self, manifest: Manifest, frames: np.ndarray, segmentation: np.ndarray | None) -> None:
        self.manifest = manifest
        self.frames = torch.from_numpy(frames)
        self.segmentation = None if segmentation is None else torch.from_numpy(segmentation)

    @classmethod
    def load(cls, root: Path | str, split: str) -> EpisodeDataset:
        root = Path(root)
        manifest = read_manifest(root)
        indices = existing_shards(root, manifest, split)
        if len(indices) < manifest.num_shards(split):
            missing = manifest.num_shards(split) - len(indices)
            raise DatasetError(
                f"{root}: {missing} {split} shard(s) are missing (an interrupted collection?); "
                "rerun the same `sold-agent collect` command to finish it"
            )
        shards = [read_shard(shard_path(root, split, i), manifest, manifest.shard_episodes(split, i)) for i in indices]
        frames = np.concatenate([s["frames"] for s in shards])
        segmentation = np.concatenate([s["segmentation"] for s in shards]) if manifest.segmentation else None
        return cls(manifest, frames, segmentation)

    def __len__(self) -> int:
        return self.frames.shape[0]

    @property
    def episode_length(self) -> int:
        return self.frames.shape[1]

    @property
    def image_size(self) -> int:
        return self.frames.shape[2]

    def check_window(self, seq_len: int) -> None:
        if seq_len > self.episode_length:
            raise DatasetError(f"sequences of {seq_len} frames do not fit episodes of {self.episode_length} frames")

    def sample(self, batch: int, seq_len: int, generator: torch.Generator) -> torch.Tensor:
        """Random windows: episodes uniform, start uniform over all L - T + 1 windows (the last included).

        -> uint8 (batch, seq_len, H, W, 3).
        """
        self.check_window(seq_len)
        episodes = torch.randint(len(self), (batch,), generator=generator)
        starts = torch.randint(self.episode_length - seq_len + 1, (batch,), generator=generator)
        steps = starts[:, None] + torch.arange(seq_len)[None, :]
        return self.frames[episodes[:, None], steps]

    def first_windows(self, count: int, seq_len: int) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The first ``seq_len`` frames of the first ``count`` episodes (the fixed validation set)."""
        self.check_window(seq_len)
        frames = self.frames[:count, :seq_len]
        segmentation = None if self.segmentation is None else self.segmentation[:count, :seq_len]
        return frames, segmentation
