"""`sold-agent collect`: replay layout, splits, determinism, resuming and refusals."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import torch

from sold_agent.data.collect import collect
from sold_agent.data.episodes import DatasetError, read_manifest, read_shard, shard_path
from sold_agent.data.offline import EpisodeDataset, to_float_images

SMALL = {"episodes": 3, "val_episodes": 1, "shard_size": 2, "episode_steps": 4, "seed": 5, "progress": False}


def load_all(root, split):
    manifest = read_manifest(root)
    return [
        read_shard(shard_path(root, split, i), manifest, manifest.shard_episodes(split, i))
        for i in range(manifest.num_shards(split))
    ]


def test_layout_splits_and_segmentation(tiny_data):
    manifest = read_manifest(tiny_data)
    assert manifest.episodes == {"train": 6, "val": 2} and manifest.num_shards("train") == 2
    train = EpisodeDataset.load(tiny_data, "train")
    assert train.frames.shape == (6, 9, 64, 64, 3) and train.frames.dtype == torch.uint8
    assert train.segmentation.shape == (6, 9, 64, 64)
    shards = load_all(tiny_data, "train")
    actions = np.concatenate([s["actions"] for s in shards])
    rewards = np.concatenate([s["rewards"] for s in shards])
    assert actions.shape == (6, 9, 4) and np.all(actions[:, 0] == 0) and np.all(rewards[:, 0] == 0)
    assert np.all(np.abs(actions[:, 1:]) <= 1) and np.any(actions[:, 1:] != 0)
    assert np.all(rewards[:, 1:] != 0)  # dense rewards arrive with every later frame
    seg = train.segmentation.numpy()
    assert {3}.issubset(set(np.unique(seg)))  # the target object is visible
    # the episodes differ from each other (their own seeds)
    assert not np.array_equal(train.frames[0, 0].numpy(), train.frames[1, 0].numpy())


def test_same_data_with_one_or_two_workers_and_resume_keeps_shards(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    collect("SOLD/ReachSpecific-v0", out=one, workers=1, **SMALL)
    collect("SOLD/ReachSpecific-v0", out=two, workers=2, **SMALL)
    for split in ("train", "val"):
        for a, b in zip(load_all(one, split), load_all(two, split), strict=True):
            for name in a:
                assert np.array_equal(a[name], b[name]), (split, name)
    # an interrupted collection: one shard missing, a half-written temporary file left over
    kept = shard_path(one, "train", 0)
    stamp = kept.stat().st_mtime_ns
    missing = shard_path(one, "train", 1)
    before = load_all(one, "train")[1]
    missing.unlink()
    missing.with_name(missing.name + ".tmp").write_bytes(b"half a shard")
    with pytest.raises(DatasetError, match="missing"):
        EpisodeDataset.load(one, "train")
    collect("SOLD/ReachSpecific-v0", out=one, workers=1, **SMALL)
    assert kept.stat().st_mtime_ns == stamp  # kept, not rewritten
    after = load_all(one, "train")[1]
    for name in before:
        assert np.array_equal(before[name], after[name])


def test_other_settings_or_a_damaged_shard_are_refused(tmp_path):
    root = tmp_path / "data"
    collect("SOLD/ReachSpecific-v0", out=root, **SMALL)
    with pytest.raises(DatasetError, match="other settings"):
        collect("SOLD/ReachSpecific-v0", out=root, **{**SMALL, "seed": 6})
    shard_path(root, "val", 0).write_bytes(b"not a zip file")
    with pytest.raises(DatasetError, match="damaged"):
        collect("SOLD/ReachSpecific-v0", out=root, **SMALL)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(DatasetError, match="not a dataset"):
        collect("SOLD/ReachSpecific-v0", out=other, **SMALL)
    assert (other / "notes.txt").read_text() == "mine"


def test_bad_requests(tmp_path):
    with pytest.raises(DatasetError, match="episodes last 25"):
        collect("SOLD/ReachSpecific-v0", out=tmp_path / "a", **{**SMALL, "episode_steps": 26})
    with pytest.raises(KeyError, match="SOLD/ReachSpecific-v0"):  # the unknown-id error lists the valid ids
        collect("SOLD/ReachSpecifc-v0", out=tmp_path / "b", **SMALL)
    with pytest.raises(ValueError, match=">= 1"):
        collect("SOLD/ReachSpecific-v0", out=tmp_path / "c", **{**SMALL, "episodes": 0})


def require(module: str, extra: str) -> None:
    """In tox's agent environment a missing extra is an error; elsewhere the test is skipped."""
    if extra in os.environ.get("SOLD_REQUIRE_EXTRAS", "").split(","):
        __import__(module)
    else:
        pytest.importorskip(module)


@pytest.mark.parametrize(
    ("env_id", "module", "extra", "action_dim"),
    [
        ("SOLD/DMC-CartpoleBalance-v0", "dm_control", "dmc", 1),
        ("SOLD/MW-ButtonPress-v0", "metaworld", "metaworld", 4),
    ],
)
def test_wrapper_envs_collect_without_segmentation(tmp_path, env_id, module, extra, action_dim):
    require(module, extra)
    with pytest.raises(DatasetError, match="no ground-truth segmentation"):
        collect(env_id, out=tmp_path / "a", segmentation=True, **SMALL)
    collect(env_id, out=tmp_path / "b", **SMALL)
    manifest = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert manifest["action_dim"] == action_dim and manifest["segmentation"] is False
    frames = EpisodeDataset.load(tmp_path / "b", "train").frames
    assert frames.shape == (3, 5, 64, 64, 3) and frames.float().std() > 0


def test_windows_cover_every_start_including_the_last(tiny_data):
    data = EpisodeDataset.load(tiny_data, "train")
    gen = torch.Generator().manual_seed(0)
    batch = data.sample(400, 3, gen)
    assert batch.shape == (400, 3, 64, 64, 3)
    # find each window's start by matching its first frame against the episodes
    starts = set()
    for window in batch[:200]:
        hits = (data.frames[:, :7] == window[0]).flatten(2).all(-1).nonzero()
        starts.add(int(hits[0, 1]))
    assert starts == set(range(9 - 3 + 1))
    with pytest.raises(DatasetError, match="do not fit"):
        data.sample(1, 10, gen)


def test_images_become_chw_floats_in_one_place():
    frames = torch.tensor([[[[0, 128, 255]]]], dtype=torch.uint8)  # (1, 1, 1, 3) HWC
    images = to_float_images(frames)
    assert images.shape == (1, 3, 1, 1) and images.dtype == torch.float32
    assert images.flatten().tolist() == pytest.approx([0.0, 128 / 255, 1.0])


def test_scripted_action_draws_as_s3_describes():
    """'mixed': one uniform per step, the oracle's action plus N(0, 0.3) noise below 0.5, else None (a uniform
    action from the caller); 'scripted': the oracle's, no draw; 'random': None, no draw. The draws by hand."""
    import numpy as np

    from sold_agent.data.collect import scripted_action

    low, high = -np.ones(4), np.ones(4)

    def oracle(info):
        return np.array([0.2, -0.4, 2.0, 0.0])  # 2.0: clipped to the box

    rng, hand = np.random.default_rng(11), np.random.default_rng(11)
    for _ in range(20):
        got = scripted_action("mixed", oracle, {}, rng, low, high)
        if hand.random() < 0.5:
            want = np.clip(oracle({}) + hand.normal(0.0, 0.3, 4), low, high).astype(np.float32)
            assert got is not None and got.dtype == np.float32
            np.testing.assert_array_equal(got, want)
        else:
            assert got is None
    state = rng.bit_generator.state
    scripted = scripted_action("scripted", oracle, {}, rng, low, high)
    np.testing.assert_array_equal(scripted, np.float32([0.2, -0.4, 1.0, 0.0]))
    assert scripted_action("random", oracle, {}, rng, low, high) is None
    assert rng.bit_generator.state == state
