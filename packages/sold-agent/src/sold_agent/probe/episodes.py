"""The probe's own episodes (issue 18): a seed range of their own, a third each of random, scripted and mixed
play, entity positions and segmentation with every frame, split by episode into a fitted and a held-out part.

Seeds: episode ``i`` is reset with ``PROBE_SEED_BASE + i``. That range lies above every protocol evaluation
seed (``10_000 + 1_000 k + i`` for the at most 335 evaluations of a 1M-step budget, and ``sold-agent
evaluate``'s 123 + i) and is checked against a pre-training dataset's hashed seeds where the checkpoint
records them (``overlap_with_pretraining``).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sold_agent import envs
from sold_agent.data.collect import KINDS, episode_seed, play_episode
from sold_agent.data.episodes import SPLITS, DatasetError

PROBE_SEED_BASE = 5_000_000
FORMAT = "sold-agent/probe-episodes-v1"


def probe_seed(index: int) -> int:
    return PROBE_SEED_BASE + index


def kind_of(index: int) -> str:
    """random, scripted, mixed, random, ... by episode index."""
    return KINDS[index % 3]


def held_out(index: int) -> bool:
    """Every third triple of episodes is held out, so each kind is held out in the same share (1/3)."""
    return (index // 3) % 3 == 2


@dataclass
class ProbeEpisodes:
    """frames uint8 (E, T, H, W, 3), segmentation uint8 (E, T, H, W), pixels float32 (E, T, 6, 2) (grip site,
    objects 0..4; NaN where absent), positions float32 (E, T, 6, 3), kinds (E,) and the held-out flags (E,)."""

    env_id: str
    frames: np.ndarray
    segmentation: np.ndarray
    pixels: np.ndarray
    positions: np.ndarray
    kinds: np.ndarray
    held_out: np.ndarray

    @property
    def seeds(self) -> list[int]:
        return [probe_seed(i) for i in range(len(self.frames))]


def _cache_path(root: Path, env_id: str, count: int, steps: int) -> Path:
    return Path(root) / f"{env_id.replace('/', '-')}_{count}x{steps + 1}.npz"


def probe_episodes(
    env_id: str,
    count: int = 300,
    root: Path | str = "data/probe",
    steps: int = 25,
    env_kwargs: dict[str, Any] | None = None,
    progress: bool | None = None,
) -> ProbeEpisodes:
    """The probe's ``count`` episodes of ``env_id`` (``steps`` agent steps each), collected once into
    ``root`` and read from there afterwards (the same seeds give the same file; it is never committed)."""
    if count < 9:
        raise ValueError(f"the probe needs at least 9 episodes (three of each kind, one triple held out), got {count}")
    path = _cache_path(Path(root), env_id, count, steps)
    if path.exists():
        try:
            with np.load(path) as data:
                arrays = {name: data[name] for name in data.files}
            meta = json.loads(str(arrays.pop("meta")))
        except (OSError, ValueError, KeyError) as error:
            raise DatasetError(
                f"probe episodes {path} are damaged ({error}); delete the file to collect them again"
            ) from error
        if meta.get("format") != FORMAT or meta.get("env_kwargs") != (env_kwargs or {}):
            raise DatasetError(
                f"{path} holds probe episodes of other settings {meta}; delete it or choose another root"
            )
    else:
        env = envs.make_env(env_id, **(env_kwargs or {}))
        try:
            if not (envs.has_segmentation(env) and envs.has_scene_state(env)):
                raise ValueError(f"{env_id}: the slot probe needs one of the eight SOLD tasks (entities, segmentation)")
            episodes = [
                play_episode(env, probe_seed(i), steps, True, kind_of(i), entities=True)
                for i in tqdm(
                    range(count),
                    desc=f"probe episodes {env_id}",
                    unit="episode",
                    disable=None if progress is None else not progress,
                )
            ]
        finally:
            env.close()
        arrays = {
            name: np.stack([e[name] for e in episodes]) for name in ("frames", "segmentation", "pixels", "positions")
        }
        meta = {"format": FORMAT, "env_id": env_id, "env_kwargs": env_kwargs or {}, "seed_base": PROBE_SEED_BASE}
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, meta=json.dumps(meta), **arrays)
        os.replace(tmp, path)
    indices = range(len(arrays["frames"]))
    return ProbeEpisodes(
        env_id=env_id,
        frames=arrays["frames"],
        segmentation=arrays["segmentation"],
        pixels=arrays["pixels"],
        positions=arrays["positions"],
        kinds=np.array([kind_of(i) for i in indices]),
        held_out=np.array([held_out(i) for i in indices]),
    )


def overlap_with_pretraining(probe: ProbeEpisodes, data: dict[str, Any] | None) -> bool | None:
    """Whether any probe seed is also a seed of the pre-training dataset a checkpoint records (``extra.data``
    with its ``seed``, ``shard_size`` and per-split ``episodes``); None where the record does not say."""
    if not data or "seed" not in data or "shard_size" not in data or "episodes" not in data:
        return None
    seeds = set(probe.seeds)
    size = int(data["shard_size"])
    for split in SPLITS:
        total = int(data["episodes"].get(split, 0))
        for k in range(total):
            if episode_seed(int(data["seed"]), split, k // size, k % size) in seeds:
                return True
    return False
