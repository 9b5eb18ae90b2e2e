"""Pre-training data at the paper's size (issue 20, item 1): the paper preset's default count, `collect
--preset`, and a dataset that is memory-mapped shard by shard instead of concatenated in RAM."""

from __future__ import annotations

import json
import tracemalloc

import numpy as np
import pytest
import torch

from sold_agent.cli import main
from sold_agent.config import preset, pretrain_episodes_of
from sold_agent.data.collect import collect
from sold_agent.data.offline import UNPACKED, EpisodeDataset
from sold_agent.train.autoencoder_init import pretrain_episodes
from sold_agent.train.run import TrainRun


def test_the_paper_preset_pretrains_on_a_million_frames_and_a_smaller_count_is_the_users():
    assert pretrain_episodes_of(preset("paper").loop) == 38_462  # ceil(1,000,000 / 26)
    assert pretrain_episodes_of(preset("small").loop) == 400 and pretrain_episodes_of(preset("debug").loop) == 16
    assert pretrain_episodes(TrainRun(env="SOLD/ReachSpecific-v0", preset="paper")) == 38_462
    assert pretrain_episodes(TrainRun(env="SOLD/ReachSpecific-v0", preset="paper", pretrain_episodes=400)) == 400


def test_collect_takes_the_presets_count_without_episodes(tmp_path, monkeypatch):
    seen = {}

    def fake_collect(env_id, episodes, out, **kwargs):
        seen["episodes"] = episodes
        raise SystemExit(0)  # stop before collecting 38,462 episodes

    monkeypatch.setattr("sold_agent.data.collect.collect", fake_collect)
    with pytest.raises(SystemExit):
        main(["collect", "--env", "SOLD/ReachSpecific-v0", "--out", str(tmp_path / "d"), "--preset", "paper"])
    assert seen["episodes"] == 38_462
    with pytest.raises(SystemExit) as refused:
        main(["collect", "--env", "SOLD/ReachSpecific-v0", "--out", str(tmp_path / "e")])
    assert refused.value.code == 2


def test_a_train_run_records_how_many_episodes_its_savi_pretrains_on(tmp_path):
    from sold_agent.train.loop import _config

    chosen = preset("debug")
    given = _config(TrainRun(env="SOLD/ReachSpecific-v0", preset="debug", pretrain_episodes=8), chosen)
    assert given["pretrain_data"] == {"episodes": 8, "frames": 208, "chosen_by": "--pretrain-episodes"}
    default = _config(TrainRun(env="SOLD/ReachSpecific-v0", preset="debug"), chosen)
    assert default["pretrain_data"]["chosen_by"] == "preset" and default["pretrain_data"]["episodes"] == 16
    assert "pretrain_data" not in _config(TrainRun(env="SOLD/ReachSpecific-v0", savi=tmp_path / "s.pt"), chosen)
    json.dumps(default)


def _load_peak(root) -> int:
    tracemalloc.start()
    dataset = EpisodeDataset.load(root, "train")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert len(dataset) > 0
    return peak


def test_loading_memory_maps_the_shards_and_does_not_grow_with_the_data(tmp_path):
    small, large = tmp_path / "small", tmp_path / "large"
    settings = {"val_episodes": 1, "episode_steps": 6, "shard_size": 1, "segmentation": True, "progress": False}
    collect("SOLD/ReachSpecific-v0", 2, small, **settings)
    collect("SOLD/ReachSpecific-v0", 12, large, **settings)
    EpisodeDataset.load(small, "train"), EpisodeDataset.load(large, "train")  # unpack the shards once
    assert len(list((large / "train" / UNPACKED).glob("*.npy"))) == 24  # frames and segmentation per shard
    pixels = 12 * 7 * (64 * 64 * 4)  # what concatenating frames + segmentation would allocate
    peak_small, peak_large = _load_peak(small), _load_peak(large)
    assert peak_large < 0.25 * pixels, (peak_small, peak_large)
    assert peak_large < peak_small + 0.1 * pixels  # six times the data, (almost) the same memory
    dataset = EpisodeDataset.load(large, "train")
    assert isinstance(dataset.shard_frames[0], np.memmap)
    window = dataset.sample(4, 3, torch.Generator().manual_seed(0))
    assert window.shape == (4, 3, 64, 64, 3) and window.dtype == torch.uint8


def test_sampling_equals_indexing_the_concatenated_episodes(tiny_data):
    """The same generator draws, the same windows as when the split was one array in RAM."""
    dataset = EpisodeDataset.load(tiny_data, "train")
    everything = dataset.frames  # (E, L, H, W, 3), a copy
    for seq_len in (2, 5, 9):
        generator, replay = torch.Generator().manual_seed(seq_len), torch.Generator().manual_seed(seq_len)
        window = dataset.sample(8, seq_len, generator)
        episodes = torch.randint(len(dataset), (8,), generator=replay)
        starts = torch.randint(dataset.episode_length - seq_len + 1, (8,), generator=replay)
        expected = everything[episodes[:, None], starts[:, None] + torch.arange(seq_len)[None]]
        assert torch.equal(window, expected)
    frames, segmentation = dataset.first_windows(3, 4)
    assert torch.equal(frames, everything[:3, :4]) and torch.equal(segmentation, dataset.segmentation[:3, :4])


def test_a_damaged_unpacked_copy_is_made_again(tiny_data):
    EpisodeDataset.load(tiny_data, "train")  # unpacked, whatever ran before
    copy = next((tiny_data / "train" / UNPACKED).glob("*.frames.npy"))
    copy.write_bytes(b"broken")
    dataset = EpisodeDataset.load(tiny_data, "train")
    assert dataset.frames.shape[0] == 6


def test_an_empty_unpacked_copy_is_made_again(tiny_data):
    """What a crash (or an older loader racing another) leaves: a copy of 0 bytes, which numpy reads as
    EOFError rather than a damaged file."""
    EpisodeDataset.load(tiny_data, "train")
    copy = next((tiny_data / "train" / UNPACKED).glob("*.frames.npy"))
    copy.write_bytes(b"")
    assert EpisodeDataset.load(tiny_data, "train").frames.shape[0] == 6


def test_two_unpackings_of_one_shard_at_once_each_leave_a_complete_copy(tiny_data, monkeypatch):
    """Two runs started together on fresh data unpack the same shard at the same time. Simulated here by a
    second unpacking that runs, start to end, while the first is writing: with a shared temporary name the
    first rename failed (the second had moved the file) and a reader could map a truncated copy."""
    from sold_agent.data import offline

    unpacked = tiny_data / "train" / UNPACKED
    for copy in unpacked.glob("*.npy"):
        copy.unlink()
    manifest = offline.read_manifest(tiny_data)
    real_save, inner, writes = np.save, [], []

    def save_while_another_unpacks(handle, array):
        writes.append(handle)
        if len(writes) == 1:  # the first write only: the other run unpacks the same shard to the end meanwhile
            inner.append(offline._unpacked(tiny_data, "train", 0, manifest, "frames"))
        real_save(handle, array)

    monkeypatch.setattr(offline.np, "save", save_while_another_unpacks)
    outer = offline._unpacked(tiny_data, "train", 0, manifest, "frames")
    monkeypatch.undo()
    assert len(writes) == 2 and np.array_equal(outer, inner[0]) and outer.shape[0] > 0
    assert not list(unpacked.glob("*.tmp"))  # each temporary file was renamed into place
    assert EpisodeDataset.load(tiny_data, "train").frames.shape[0] == 6
