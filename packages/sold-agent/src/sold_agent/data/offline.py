"""Episode datasets for autoencoder pre-training (agent.md §13.2), read memory-mapped shard by shard.

The paper pre-trains on about a million frames: 12 GB of uint8 pixels plus 4 GB of segmentation, too much to
concatenate in RAM. Each compressed shard is unpacked once into plain ``.npy`` files beside it
(``<split>/.unpacked/shard-00000.frames.npy``, and ``.segmentation.npy``), written to a temporary file of
its own and renamed, and then opened with ``mmap_mode='r'``: loading holds no pixels, and a sample reads only
the windows it draws (the page cache keeps what is used often). Sampling draws exactly what it drew when the data was
one array in RAM (the same generator calls, the same episode order), so runs and resumes are unchanged.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import torch

from sold_agent.data.episodes import DatasetError, Manifest, existing_shards, read_manifest, read_shard, shard_path

UNPACKED = ".unpacked"


def to_float_images(frames: torch.Tensor) -> torch.Tensor:
    """uint8 (..., H, W, 3) -> float (..., 3, H, W) in [0, 1]. The one place where images are converted."""
    return frames.movedim(-1, -3).float().div_(255.0)


def _unpacked(root: Path, split: str, index: int, manifest: Manifest, name: str) -> np.ndarray:
    """The ``name`` array of one shard, memory-mapped from its unpacked copy (made first if missing)."""
    shard = shard_path(root, split, index)
    path = shard.parent / UNPACKED / f"{shard.stem}.{name}.npy"
    if path.exists() and path.stat().st_mtime >= shard.stat().st_mtime:
        try:
            return np.load(path, mmap_mode="r")
        except (OSError, ValueError, EOFError):
            pass  # a damaged copy is made again from the shard below
    arrays = read_shard(shard, manifest, manifest.shard_episodes(split, index))
    path.parent.mkdir(parents=True, exist_ok=True)
    # a temporary file of its own, so that two runs unpacking the same shard at once (two pre-trainings
    # started together on fresh data) never write into one file: each renames a complete copy into place
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as out:
            np.save(out, arrays[name])
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return np.load(path, mmap_mode="r")


class EpisodeDataset:
    """All episodes of one split: per shard, frames (E_s, L, H, W, 3) uint8 and, if collected, segmentation
    (E_s, L, H, W), memory-mapped; episodes are numbered across shards in shard order."""

    def __init__(self, manifest: Manifest, frames: list[np.ndarray], segmentation: list[np.ndarray] | None) -> None:
        if not frames:
            raise DatasetError("a dataset split without episodes")
        self.manifest = manifest
        self.shard_frames = frames
        self.shard_segmentation = segmentation
        self.offsets = np.cumsum([0, *(len(f) for f in frames)])  # first episode index of each shard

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
        frames = [_unpacked(root, split, i, manifest, "frames") for i in indices]
        segmentation = (
            [_unpacked(root, split, i, manifest, "segmentation") for i in indices] if manifest.segmentation else None
        )
        return cls(manifest, frames, segmentation)

    def __len__(self) -> int:
        return int(self.offsets[-1])

    @property
    def episode_length(self) -> int:
        return self.shard_frames[0].shape[1]

    @property
    def image_size(self) -> int:
        return self.shard_frames[0].shape[2]

    @property
    def frames(self) -> torch.Tensor:
        """Every episode's frames as one tensor (E, L, H, W, 3): a copy in RAM, for small datasets only."""
        return torch.from_numpy(np.concatenate(self.shard_frames))

    @property
    def segmentation(self) -> torch.Tensor | None:
        """Every episode's segmentation (E, L, H, W), a copy in RAM like ``frames``; None if not collected."""
        if self.shard_segmentation is None:
            return None
        return torch.from_numpy(np.concatenate(self.shard_segmentation))

    def _gather(self, arrays: list[np.ndarray], episodes: np.ndarray, steps: np.ndarray) -> torch.Tensor:
        """arrays[shard][episode, steps[k]] for each drawn episode k -> (K, T, ...)."""
        shards = np.searchsorted(self.offsets, episodes, side="right") - 1
        rows = [arrays[s][e - self.offsets[s], t] for s, e, t in zip(shards, episodes, steps, strict=True)]
        return torch.from_numpy(np.stack(rows))

    def frames_at(self, episodes: np.ndarray, steps: np.ndarray) -> torch.Tensor:
        """The frames of episodes (K,) at frame indices steps (K, T) -> uint8 (K, T, H, W, 3)."""
        episodes = np.asarray(episodes, dtype=np.int64)
        if episodes.size and (episodes.min() < 0 or episodes.max() >= len(self)):
            raise IndexError(f"episode indices must lie in [0, {len(self)})")
        steps = np.asarray(steps, dtype=np.int64)
        if steps.size and (steps.min() < 0 or steps.max() >= self.episode_length):
            raise IndexError(f"frame indices must lie in [0, {self.episode_length})")
        return self._gather(self.shard_frames, episodes, steps)

    def check_window(self, seq_len: int) -> None:
        if seq_len > self.episode_length:
            raise DatasetError(f"sequences of {seq_len} frames do not fit episodes of {self.episode_length} frames")

    def sample(self, batch: int, seq_len: int, generator: torch.Generator) -> torch.Tensor:
        """Random windows: episodes uniform, start uniform over all L - T + 1 windows (the last included).

        -> uint8 (batch, seq_len, H, W, 3).
        """
        return self.sample_with_segmentation(batch, seq_len, generator, segmentation=False)[0]

    def sample_with_segmentation(
        self, batch: int, seq_len: int, generator: torch.Generator, segmentation: bool = True
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The windows of ``sample`` (the same draws from ``generator``) and, if asked, their ground-truth
        segmentation. -> uint8 (batch, seq_len, H, W, 3), uint8 (batch, seq_len, H, W) or None."""
        self.check_window(seq_len)
        if segmentation and self.shard_segmentation is None:
            raise DatasetError("this dataset has no segmentation: collect it with --segmentation")
        episodes = torch.randint(len(self), (batch,), generator=generator)
        starts = torch.randint(self.episode_length - seq_len + 1, (batch,), generator=generator)
        steps = (starts[:, None] + torch.arange(seq_len)[None, :]).numpy()
        frames = self._gather(self.shard_frames, episodes.numpy(), steps)
        if not segmentation:
            return frames, None
        return frames, self._gather(self.shard_segmentation, episodes.numpy(), steps)

    def first_windows(self, count: int, seq_len: int) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The first ``seq_len`` frames of the first ``count`` episodes (the fixed validation set)."""
        self.check_window(seq_len)
        count = min(count, len(self))
        episodes = np.arange(count)
        steps = np.broadcast_to(np.arange(seq_len), (count, seq_len))
        frames = self._gather(self.shard_frames, episodes, steps)
        segmentation = None
        if self.shard_segmentation is not None:
            segmentation = self._gather(self.shard_segmentation, episodes, steps)
        return frames, segmentation
