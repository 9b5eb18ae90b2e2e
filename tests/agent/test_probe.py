"""The slot probe (issue 18): its episodes, the set probe's scores, the best-slot scores and the command."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from sold_agent import envs
from sold_agent.cli import main
from sold_agent.config import preset
from sold_agent.data import episodes as episode_files
from sold_agent.data.collect import collect, episode_kind, play_episode
from sold_agent.data.offline import EpisodeDataset
from sold_agent.probe.episodes import PROBE_SEED_BASE, held_out, kind_of, overlap_with_pretraining, probe_episodes
from sold_agent.probe.segments import best_slots, segment_scores
from sold_agent.probe.set_probe import fit_probe, probe_targets
from sold_agent.probe.slots import savi_slots, state_slots
from sold_agent.train.checkpoint import save_checkpoint
from sold_agent.world_model.savi.model import SAVi


@pytest.fixture(scope="module")
def probe_data(tmp_path_factory):
    """60 probe episodes of 9 frames of Reach-Specific (about 12 s to collect)."""
    return probe_episodes("SOLD/ReachSpecific-v0", 60, tmp_path_factory.mktemp("probe"), steps=8, progress=False)


def test_the_probe_episodes_are_thirds_on_their_own_seeds_and_a_third_is_held_out(probe_data, tmp_path):
    assert [kind_of(i) for i in range(6)] == ["random", "scripted", "mixed"] * 2
    assert list(probe_data.kinds[:3]) == ["random", "scripted", "mixed"]
    assert probe_data.held_out.sum() == 18 and not probe_data.held_out[:6].any() and probe_data.held_out[6:9].all()
    for kind in ("random", "scripted", "mixed"):  # each kind held out in the same share
        assert probe_data.held_out[probe_data.kinds == kind].sum() == 6
    assert probe_data.seeds[0] == PROBE_SEED_BASE and held_out(8) and not held_out(9)
    assert probe_data.frames.shape == (60, 9, 64, 64, 3) and probe_data.pixels.shape == (60, 9, 6, 2)
    # the scripted episodes get near their target: their grip-to-target pixel distance shrinks
    distance = np.linalg.norm(probe_data.pixels[:, :, 0] - probe_data.pixels[:, :, 1], axis=-1)
    scripted = probe_data.kinds == "scripted"
    assert distance[scripted, -1].mean() < 0.5 * distance[scripted, 0].mean()
    assert distance[~scripted, -1].mean() > distance[scripted, -1].mean()
    # read back from the file, the same arrays
    again = probe_episodes("SOLD/ReachSpecific-v0", 60, tmp_path / "none", steps=8, progress=False)
    np.testing.assert_array_equal(again.frames, probe_data.frames)
    np.testing.assert_array_equal(again.pixels, probe_data.pixels)


def test_probe_seeds_are_checked_against_the_pretraining_data():
    probe = type("P", (), {"seeds": [PROBE_SEED_BASE + i for i in range(300)]})()
    record = {"seed": 0, "shard_size": 50, "episodes": {"train": 600, "val": 60}}
    assert overlap_with_pretraining(probe, record) is False
    assert overlap_with_pretraining(probe, {"env_id": "x"}) is None  # an old record cannot be checked
    from sold_agent.data.collect import episode_seed

    clash = type("P", (), {"seeds": [episode_seed(0, "train", 1, 3)]})()
    assert overlap_with_pretraining(clash, record) is True


def test_on_state_slots_the_probe_locates_grip_and_target_and_on_random_slots_it_only_knows_the_spread(probe_data):
    fit = fit_probe(state_slots(probe_data), probe_data.pixels, probe_data.held_out, 64, steps=800)
    assert fit.rmse["grip"] < 0.2 * fit.spread["grip"]  # measured: 1.0 px against a spread of 8.9
    assert fit.rmse["target"] < 0.3 * fit.spread["target"]  # measured: 2.1 against 10.5 (0.8 px on 300 episodes)
    noise = np.random.default_rng(0).normal(size=(60, 9, 7, 16)).astype(np.float32)
    fit = fit_probe(noise, probe_data.pixels, probe_data.held_out, 64, steps=800)
    for name in ("grip", "target"):
        assert 0.85 * fit.spread[name] < fit.rmse[name] < 1.3 * fit.spread[name]


def test_the_probe_is_never_scored_on_the_episodes_it_was_fitted_on(probe_data):
    """Slots that hold the answer on the fitted episodes only: a probe scored there would be exact."""
    slots = state_slots(probe_data)
    slots[probe_data.held_out] = np.random.default_rng(1).normal(size=slots[probe_data.held_out].shape)
    fit = fit_probe(slots, probe_data.pixels, probe_data.held_out, 64, steps=800)
    assert set(fit.fit_episodes).isdisjoint(fit.scored_episodes)
    assert sorted(fit.scored_episodes) == np.flatnonzero(probe_data.held_out).tolist()
    assert fit.predictions.shape == (18, 9, 6, 2)
    assert fit.rmse["grip"] > 0.8 * fit.spread["grip"]
    with pytest.raises(ValueError, match="both fitted and held-out"):
        fit_probe(slots, probe_data.pixels, np.zeros(60, bool), 64, steps=10)


def test_distractors_are_targets_sorted_by_x_and_absent_ones_last():
    nan = np.nan
    pixels = np.array([[1, 1], [2, 2], [30, 5], [nan, nan], [10, 7], [20, 9]], float)
    out = probe_targets(pixels)
    np.testing.assert_array_equal(out[:2], pixels[:2])
    np.testing.assert_array_equal(out[2:5], [[10, 7], [20, 9], [30, 5]])
    assert np.isnan(out[5]).all()


def test_best_slot_share_and_purity_by_hand():
    from sold_envs.core.segmentation import FIRST_OBJECT, ROBOT, TABLE

    seg = torch.full((1, 4, 4), TABLE)
    seg[0, 0, :] = ROBOT  # 4 robot pixels
    seg[0, 3, 3] = FIRST_OBJECT  # 1 pixel of object 0
    masks = torch.zeros(1, 3, 4, 4)
    masks[0, 0] = 1.0  # slot 0 takes everything by default
    masks[0, 1, 0, :3] = 2.0  # slot 1: 3 of the 4 robot pixels and 2 table pixels
    masks[0, 1, 1, :2] = 2.0
    masks[0, 2, 3, 3] = 2.0  # slot 2: the object exactly
    scores = best_slots(seg, masks)
    assert scores["robot"]["slot"][0] == 1
    assert scores["robot"]["share"][0] == pytest.approx(3 / 4) and scores["robot"]["purity"][0] == pytest.approx(3 / 5)
    assert scores["object0"]["share"][0] == 1.0 and scores["object0"]["purity"][0] == 1.0
    assert scores["object1"]["slot"][0] == -1 and np.isnan(scores["object1"]["share"][0])
    summary = segment_scores(seg[None].expand(1, 2, 4, 4), masks[None].expand(1, 2, 3, 4, 4))
    assert summary["robot"]["best_slot_changes"] == 0.0 and summary["robot"]["frames"] == 2
    assert "object1" not in summary


def test_play_episode_kinds_are_seeded_and_record_entities():
    env = envs.make_env("SOLD/ReachSpecific-v0")
    try:
        a = play_episode(env, 7, 6, segmentation=False, kind="mixed", entities=True)
        b = play_episode(env, 7, 6, segmentation=False, kind="mixed", entities=True)
        for name in a:
            np.testing.assert_array_equal(a[name], b[name])
        scripted = play_episode(env, 7, 6, segmentation=False, kind="scripted", entities=True)
        assert not np.array_equal(scripted["actions"], a["actions"])
        assert scripted["rewards"][-1] > play_episode(env, 7, 6, False)["rewards"][-1]
        _, info = env.reset(seed=7)
        world, pixels = envs.entity_positions(env, info)
        np.testing.assert_allclose(a["positions"][0], world.astype(np.float32), equal_nan=True)
        np.testing.assert_allclose(a["pixels"][0], pixels.astype(np.float32), equal_nan=True)
        n = info["num_objects"]
        assert np.isnan(a["pixels"][0, 1 + n :]).all() and not np.isnan(a["pixels"][0, : 1 + n]).any()
        with pytest.raises(ValueError, match="episode kind"):
            play_episode(env, 7, 2, False, kind="greedy")
    finally:
        env.close()
    assert envs.ENTITIES == episode_files.ENTITIES == 6
    assert [episode_kind("thirds", i) for i in range(4)] == ["random", "scripted", "mixed", "random"]
    assert episode_kind("random", 1) == "random"


def test_a_thirds_dataset_keeps_validation_random_and_loads_with_entities(tmp_path):
    root = tmp_path / "d"
    collect(
        "SOLD/ReachSpecific-v0",
        3,
        root,
        val_episodes=1,
        episode_steps=4,
        policy="thirds",
        entities=True,
        progress=False,
    )
    manifest = episode_files.read_manifest(root)
    assert manifest.policy == "thirds" and manifest.entities
    shard = episode_files.read_shard(episode_files.shard_path(root, "train", 0), manifest, 3)
    assert shard["pixels"].shape == (3, 5, 6, 2) and shard["positions"].shape == (3, 5, 6, 3)
    env = envs.make_env("SOLD/ReachSpecific-v0")
    try:
        from sold_agent.data.collect import episode_seed

        val = play_episode(env, episode_seed(0, "val", 0, 0), 4, False)
    finally:
        env.close()
    val_shard = episode_files.read_shard(episode_files.shard_path(root, "val", 0), manifest, 1)
    np.testing.assert_array_equal(val_shard["actions"][0], val["actions"])  # validation stays random
    assert len(EpisodeDataset.load(root, "train")) == 3
    with pytest.raises(ValueError, match="policy must be one of"):
        collect("SOLD/ReachSpecific-v0", 2, tmp_path / "p", policy="greedy", progress=False)


def test_thirds_and_entities_are_refused_where_the_env_has_neither(tmp_path):
    from test_collect import require

    require("dm_control", "dmc")
    with pytest.raises(episode_files.DatasetError, match="scripted policy"):
        collect("SOLD/DMC-CartpoleBalance-v0", 2, tmp_path / "c", policy="thirds", progress=False)
    with pytest.raises(episode_files.DatasetError, match="no scene entities"):
        collect("SOLD/DMC-CartpoleBalance-v0", 2, tmp_path / "e", entities=True, progress=False)


def test_sold_agent_probe_writes_json_and_png(tmp_path, capsys):
    savi = SAVi(preset("debug").savi)
    config = {f"savi.{k}": v for k, v in savi.config.__dict__.items() if k not in ("decode_chunk", "channels_last")}
    record = {"env_id": "SOLD/ReachSpecific-v0", "env_kwargs": {}, "episode_steps": 4}
    state = {"kind": "pretrain", "preset": "debug", "config": json.loads(json.dumps(config)), "step": 0}
    save_checkpoint(tmp_path / "savi.pt", {**state, "model": savi.state_dict(), "extra": {"data": record}})
    data, out = tmp_path / "probe-data", tmp_path / "o"
    main(
        [
            "probe",
            str(tmp_path / "savi.pt"),
            "--episodes",
            "9",
            "--data",
            str(data),
            "--out",
            str(out),
            "--fit-steps",
            "60",
            "--mask-features",
        ]
    )
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    result = json.loads((out / "probe.json").read_text())
    assert (out / "probe.png").stat().st_size > 1000
    assert result["episodes"]["held_out"] == 3 and result["episodes"]["seeds"] == [PROBE_SEED_BASE, PROBE_SEED_BASE + 8]
    assert result["episodes"]["overlap_with_pretraining_seeds"] is None  # the record names no seeds
    assert set(result["rmse_px"]) == {"grip", "target", "distractors"} and "robot" in result
    assert printed["grip_rmse_px"] == result["rmse_px"]["grip"]
    assert set(result["mask_feature_rmse_px"]) == {"centroids", "slots_and_centroids"}
    assert printed["target_rmse_px_centroids"] == result["mask_feature_rmse_px"]["centroids"]["target"]
    assert list(data.glob("*.npz"))  # the episodes were collected once, 5 frames each
    slots, _ = savi_slots(savi, np.zeros((2, 3, 64, 64, 3), np.uint8))
    assert slots.shape == (2, 3, preset("debug").savi.num_slots, preset("debug").savi.slot_dim)
    with pytest.raises(SystemExit) as refused:
        main(["probe", str(tmp_path / "nope.pt")])
    assert refused.value.code == 2 and "does not exist" in capsys.readouterr().err


def test_mask_features_by_hand():
    """A slot whose mask is one pixel [r=2, c=5] of a 4 × 8 image: centroid (5.5, 2.5), area 1/32; a slot
    sharing two pixels half and half: their mean weighted by the shares; an empty slot: the image centre."""
    from sold_agent.probe.slots import mask_features

    masks = torch.zeros(3, 4, 8)
    masks[0, 2, 5] = 1.0
    masks[1, 0, 0], masks[1, 3, 7] = 0.5, 0.5
    got = mask_features(masks)
    torch.testing.assert_close(got[0], torch.tensor([5.5, 2.5, 1 / 32]))
    torch.testing.assert_close(got[1], torch.tensor([(0.5 + 7.5) / 2, (0.5 + 3.5) / 2, 1 / 32]))
    torch.testing.assert_close(got[2], torch.tensor([4.0, 2.0, 0.0]))
    assert mask_features(torch.rand(2, 5, 3, 4, 8)).shape == (2, 5, 3, 3)
