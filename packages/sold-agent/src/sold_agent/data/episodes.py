"""Episode shards on disk: compressed .npz files in the replay layout (agent.md §1), with a manifest.

A dataset directory::

    manifest.json            what was collected (env id, kwargs, steps, seed, shard size, split sizes)
    train/shard-00000.npz    frames (E, T+1, H, W, 3) uint8, actions (E, T+1, A) float32, rewards (E, T+1)
    val/shard-00000.npz      float32, and optionally segmentation (E, T+1, H, W) uint8 and the entities'
                             positions (E, T+1, 6, 3) and pixels (E, T+1, 6, 2) float32 (grip site, objects 0-4)

Step i of an episode holds frame o_i, the action a_{i-1} that produced it and the reward r_i returned with
it; step 0 has a zero action and reward (the episode start). Shards are written to a temporary file and
renamed, so a shard either exists whole or not at all.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "sold-agent/episodes-v1"
SPLITS = ("train", "val")
ARRAYS = ("frames", "actions", "rewards")
ENTITIES = 6  # grip site + objects 0..4 (sold_agent.envs.ENTITIES)


class DatasetError(RuntimeError):
    """A dataset directory or shard that cannot be used as it is."""


@dataclass(frozen=True)
class Manifest:
    env_id: str
    env_kwargs: dict[str, Any]
    episode_steps: int  # agent steps per episode; episodes hold episode_steps + 1 frames
    seed: int
    shard_size: int
    episodes: dict[str, int]  # per split
    segmentation: bool
    image_shape: tuple[int, int, int]
    action_dim: int
    format: str = FORMAT
    # what played the training episodes (sold_agent.data.collect.POLICIES; validation is always random) and
    # whether entity positions were recorded; manifests written before these existed read as the defaults
    policy: str = "random"
    entities: bool = False

    def num_shards(self, split: str) -> int:
        return -(-self.episodes[split] // self.shard_size)

    def shard_episodes(self, split: str, index: int) -> int:
        return min(self.shard_size, self.episodes[split] - index * self.shard_size)

    def to_json(self) -> dict[str, Any]:
        data = self.__dict__.copy()
        data["image_shape"] = list(self.image_shape)
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Manifest:
        if data.get("format") != FORMAT:
            raise DatasetError(f"not a {FORMAT} manifest (format {data.get('format')!r})")
        data = dict(data)
        data["image_shape"] = tuple(data["image_shape"])
        return cls(**data)


def shard_path(root: Path, split: str, index: int) -> Path:
    return Path(root) / split / f"shard-{index:05d}.npz"


def read_manifest(root: Path) -> Manifest:
    path = Path(root) / "manifest.json"
    if not path.exists():
        raise DatasetError(f"{root} has no manifest.json: not a dataset made by `sold-agent collect`")
    try:
        return Manifest.from_json(json.loads(path.read_text()))
    except (json.JSONDecodeError, TypeError, KeyError) as error:
        raise DatasetError(f"{path} is unreadable: {error}") from error


def write_manifest(root: Path, manifest: Manifest) -> None:
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / "manifest.json.tmp"
    tmp.write_text(json.dumps(manifest.to_json(), indent=2) + "\n")
    os.replace(tmp, root / "manifest.json")


def write_shard(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write a compressed shard atomically (temporary file in the same folder, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        np.savez_compressed(handle, **arrays)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def read_shard(path: Path, manifest: Manifest, episodes: int) -> dict[str, np.ndarray]:
    """Load and check one shard against the manifest; a damaged shard raises DatasetError naming the file."""
    try:
        with np.load(path) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
        raise DatasetError(f"shard {path} is damaged ({error}); delete it and rerun `sold-agent collect`") from error
    steps = manifest.episode_steps + 1
    expected = {
        "frames": ((episodes, steps, *manifest.image_shape), np.uint8),
        "actions": ((episodes, steps, manifest.action_dim), np.float32),
        "rewards": ((episodes, steps), np.float32),
    }
    if manifest.segmentation:
        expected["segmentation"] = ((episodes, steps, *manifest.image_shape[:2]), np.uint8)
    if manifest.entities:
        expected["positions"] = ((episodes, steps, ENTITIES, 3), np.float32)
        expected["pixels"] = ((episodes, steps, ENTITIES, 2), np.float32)
    for name, (shape, dtype) in expected.items():
        if name not in arrays:
            raise DatasetError(f"shard {path} lacks the array {name!r}")
        if arrays[name].shape != shape or arrays[name].dtype != dtype:
            raise DatasetError(
                f"shard {path}: {name} is {arrays[name].dtype}{arrays[name].shape}, "
                f"the manifest says {dtype.__name__}{shape}"
            )
    return arrays


def existing_shards(root: Path, manifest: Manifest, split: str) -> list[int]:
    """Indices of the shards of ``split`` already on disk."""
    return [i for i in range(manifest.num_shards(split)) if shard_path(root, split, i).exists()]
