"""S5 (privileged): SAVi's masks supervised by the ground-truth segmentation. The slot assignment and the
segment-balanced cross-entropy against hand-computed values, a fixed batch that the loss really teaches, and
the pre-training flag with its refusals."""

from __future__ import annotations

import json
import math

import pytest
import torch
from test_pretrain import debug_run

from sold_agent.config import preset
from sold_agent.data.episodes import DatasetError
from sold_agent.logging.metrics_log import read_metrics
from sold_agent.train.checkpoint import CheckpointError
from sold_agent.train.pretrain import pretrain, train_step
from sold_agent.world_model.savi.model import SAVi
from sold_agent.world_model.savi.supervision import check_slots, entity_classes, mask_cross_entropy, matched_slots


def test_segments_group_into_entities_and_too_few_slots_are_refused():
    # ids: background, table, robot, object 0, object 4, goal marker
    ids = torch.tensor([0, 1, 2, 3, 7, 8])
    assert entity_classes(ids).tolist() == [0, 0, 1, 2, 6, 0]
    check_slots(ids.view(1, 1, 1, 6), 4)  # scene, robot, object 0, object 4: four entities
    with pytest.raises(ValueError, match=r"a sequence shows 4 \(scene, robot and objects\), but SAVi has 3 slots"):
        check_slots(ids.view(1, 1, 1, 6), 3)


def test_entities_are_matched_to_the_slots_that_cover_them():
    # one frame of 4 pixels, 3 slots: two scene pixels, two robot pixels. Slot 2 covers the scene (0.7) and
    # slot 0 the robot (0.7); slot 1 covers nothing. Matched: scene -> 2, robot -> 0, loss -log 0.7 per
    # entity. A fixed slot per entity (scene -> 0, robot -> 1) would score -log 0.2 and -log 0.1 instead.
    masks = torch.tensor(
        [
            [0.2, 0.2, 0.7, 0.7],
            [0.1, 0.1, 0.1, 0.1],
            [0.7, 0.7, 0.2, 0.2],
        ]
    ).view(1, 1, 3, 1, 1, 4)
    segmentation = torch.tensor([1, 0, 2, 2]).view(1, 1, 1, 4)  # table and background are both the scene
    assert mask_cross_entropy(masks, segmentation).item() == pytest.approx(-math.log(0.7), rel=1e-5)
    assert matched_slots(masks[0], segmentation[0])[:2].tolist() == [2, 0]
    # an entity is averaged over its own pixels: three robot pixels at 0.25, one scene pixel at 0.5
    masks = torch.tensor([[0.5, 0.25, 0.25, 0.25], [0.5, 0.75, 0.75, 0.75]]).view(1, 1, 2, 1, 1, 4)
    segmentation = torch.tensor([0, 2, 2, 2]).view(1, 1, 1, 4)
    expected = (math.log(2) + math.log(4 / 3)) / 2  # scene -> slot 0 (0.5), robot -> slot 1 (0.75)
    assert mask_cross_entropy(masks, segmentation).item() == pytest.approx(expected, rel=1e-5)  # EPS in the log
    uniform = torch.full((2, 3, 4, 1, 8, 8), 0.25)
    assert mask_cross_entropy(uniform, torch.randint(0, 5, (2, 3, 8, 8))).item() == pytest.approx(math.log(4), rel=1e-5)


def test_the_supervised_masks_learn_the_segments_of_a_fixed_batch():
    """Two coloured squares on grey; with the mask loss the decoder's masks come to follow the segmentation."""
    torch.manual_seed(0)
    images = torch.full((2, 2, 3, 64, 64), 0.5)
    segmentation = torch.zeros(2, 2, 64, 64, dtype=torch.uint8)
    for b in range(2):
        for t in range(2):
            r, c = 8 + 20 * b + 4 * t, 10 + 16 * t
            images[b, t, :, r : r + 12, c : c + 12] = torch.tensor([0.9, 0.1, 0.1])[:, None, None]
            segmentation[b, t, r : r + 12, c : c + 12] = 2  # the robot
            images[b, t, :, 40:52, 40:52] = torch.tensor([0.1, 0.2, 0.9])[:, None, None]
            segmentation[b, t, 40:52, 40:52] = 3  # object 0
    model = SAVi(preset("debug").savi)
    optimizer = torch.optim.Adam(model.parameters(), lr=3e-3)

    def agreement() -> float:
        """Per entity, the share of its pixels whose most probable slot is its matched one, averaged."""
        with torch.no_grad():
            masks = model(images).decoded.masks
        shares = []
        for b in range(2):
            matched = matched_slots(masks[b], segmentation[b])
            owner = masks[b].squeeze(2).argmax(dim=1)  # (T, H, W)
            classes = entity_classes(segmentation[b])
            shares += [float((owner[classes == e] == matched[e]).float().mean()) for e in range(3)]
        return sum(shares) / len(shares)

    before = agreement()
    first = None
    for _ in range(80):
        _, _, mask_loss = train_step(model, optimizer, images, 1.0, 0, segmentation, 1.0)
        first = mask_loss if first is None else first
    assert mask_loss < 0.5 * first, f"mask loss {first:.3f} -> {mask_loss:.3f}"
    assert agreement() > max(0.8, before + 0.2), f"agreement {before:.2f} -> {agreement():.2f}"


def test_pretraining_with_mask_supervision_logs_records_and_pins_it(tiny_data, tmp_path):
    with pytest.raises(ValueError, match="but SAVi has 3 slots"):  # the debug SAVi: 3 slots for 7 entities
        pretrain(debug_run(tiny_data, tmp_path / "debug", steps=1, mask_supervision=1.0))
    out = tmp_path / "run"
    small = {"preset": "small", "batch_size": 2, "seq_len": 2, "val_episodes": 1, "eval_every": 2, "image_every": 2}
    pretrain(debug_run(tiny_data, out, steps=2, mask_supervision=0.5, **small))
    records = read_metrics(out)
    assert all(r["train/mask_loss"] > 0 for r in records if "train/reconstruction_loss" in r)
    assert json.loads((out / "config.json").read_text())["pretrain"]["mask_supervision"] == 0.5
    with pytest.raises(CheckpointError, match=r"pretrain.mask_supervision 0.5 \(this run: 0.0\)"):
        pretrain(debug_run(tiny_data, out, steps=4, resume=True, **small))
    with pytest.raises(ValueError, match="the CNN autoencoder has none"):
        pretrain(debug_run(tiny_data, tmp_path / "cnn", steps=1, autoencoder="cnn", mask_supervision=1.0))


def test_mask_supervision_needs_segmentation_and_a_sane_weight(tmp_path):
    from sold_agent.data.collect import collect

    data = tmp_path / "plain"
    collect("SOLD/ReachSpecific-v0", out=data, episodes=2, val_episodes=1, episode_steps=3, progress=False)
    with pytest.raises(DatasetError, match="collected without --segmentation"):
        pretrain(debug_run(data, tmp_path / "run", steps=1, mask_supervision=1.0, val_episodes=1))
    with pytest.raises(ValueError, match="mask_supervision must be >= 0"):
        debug_run(data, tmp_path / "run", steps=1, mask_supervision=-1.0).configs()


def test_windows_with_segmentation_are_the_plain_windows(tiny_data):
    from sold_agent.data.offline import EpisodeDataset

    data = EpisodeDataset.load(tiny_data, "train")
    plain = data.sample(3, 4, torch.Generator().manual_seed(5))
    frames, segmentation = data.sample_with_segmentation(3, 4, torch.Generator().manual_seed(5))
    assert torch.equal(plain, frames)
    # the same draws, made by hand: episodes, then starts; each window's segmentation is its frames'
    generator = torch.Generator().manual_seed(5)
    episodes = torch.randint(len(data), (3,), generator=generator)
    starts = torch.randint(data.episode_length - 4 + 1, (3,), generator=generator)
    for k in range(3):
        steps = slice(int(starts[k]), int(starts[k]) + 4)
        assert torch.equal(frames[k], data.frames[episodes[k], steps])
        assert torch.equal(segmentation[k], data.segmentation[episodes[k], steps])


def test_each_micro_batch_is_scored_against_its_own_segmentation(monkeypatch):
    from sold_agent.train import pretrain as pretrain_module

    seen = []
    real = pretrain_module.mask_cross_entropy

    def spy(masks, segmentation):
        seen.append(segmentation.clone())
        return real(masks, segmentation)

    monkeypatch.setattr(pretrain_module, "mask_cross_entropy", spy)
    images = torch.rand(5, 2, 3, 64, 64)
    segmentation = torch.arange(5, dtype=torch.uint8).view(5, 1, 1, 1).expand(5, 2, 64, 64) % 4  # id per sequence
    model = SAVi(preset("debug").savi)
    train_step(model, torch.optim.Adam(model.parameters()), images, 0.05, 2, segmentation, 1.0)
    assert [part[:, 0, 0, 0].tolist() for part in seen] == [[0, 1], [2, 3], [0]]


def test_sold_on_a_mask_supervised_savi_is_its_own_privileged_method(tiny_data, tmp_path):
    from sold_agent.train.checkpoint import load_checkpoint, save_checkpoint
    from sold_agent.train.loop import _config
    from sold_agent.train.run import MASK_SUPERVISED, TrainRun, method_name

    out = tmp_path / "savi"
    pretrain(debug_run(tiny_data, out, steps=1))
    plain = out / "checkpoints" / "latest.pt"
    state = load_checkpoint(plain)
    state["config"] = {**state["config"], "pretrain.mask_supervision": 0.25}
    supervised = tmp_path / "supervised.pt"
    save_checkpoint(supervised, {k: v for k, v in state.items() if k != "format"})

    def train_run(savi):
        return TrainRun(env="SOLD/ReachSpecific-v0", steps=10, preset="debug", device="cpu", savi=savi)

    assert method_name(train_run(plain)) == "sold"
    assert method_name(train_run(supervised)) == MASK_SUPERVISED
    assert method_name(train_run(None)) == "sold"  # pre-trains its own SAVi, unsupervised
    assert _config(train_run(supervised), preset("debug"))["savi_mask_supervision"] == 0.25
    assert "savi_mask_supervision" not in _config(train_run(plain), preset("debug"))
