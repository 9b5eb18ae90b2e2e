"""S7: the foreground-weighted reconstruction loss of SAVi pre-training (train/foreground.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from test_pretrain import assert_same_state, debug_run

from sold_agent.config import PretrainConfig, preset
from sold_agent.data.offline import EpisodeDataset, to_float_images
from sold_agent.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from sold_agent.train.foreground import background_frame, foreground_weights, weighted_mse
from sold_agent.train.pretrain import pretrain, train_step
from sold_agent.world_model.savi.model import SAVi


def test_weights_by_hand():
    background = torch.zeros(3, 1, 3)
    image = torch.zeros(3, 1, 3)
    image[:, 0, 1] = torch.tensor([0.03, 0.04, 0.0])  # 0.05 from the background: half of tau
    image[:, 0, 2] = torch.tensor([0.3, 0.4, 0.0])  # 0.5: past tau, the full weight
    weights = foreground_weights(image, background, weight=4.0, tau=0.1)
    assert weights.shape == (1, 1, 3)
    assert torch.allclose(weights[0, 0], torch.tensor([1.0, 3.0, 5.0]))
    assert torch.equal(foreground_weights(image, background, 0.0, 0.1), torch.ones(1, 1, 3))
    with pytest.raises(ValueError, match="weight >= 0 and tau > 0"):
        foreground_weights(image, background, -1.0, 0.1)


def test_weighted_mse_by_hand_and_equal_to_the_mse_without_weights():
    images = torch.zeros(1, 2, 1, 2)  # two channels, two pixels
    reconstruction = torch.tensor([[[[1.0, 2.0]], [[0.0, 1.0]]]])  # squared errors 1, 4 (ch 0); 0, 1 (ch 1)
    weights = torch.tensor([[[[3.0, 1.0]]]])
    # (3·1 + 1·4 + 3·0 + 1·1) / 4 elements
    assert weighted_mse(reconstruction, images, weights).item() == pytest.approx(8.0 / 4)
    x, y = torch.rand(2, 3, 3, 8, 8), torch.rand(2, 3, 3, 8, 8)
    assert weighted_mse(x, y, torch.ones(2, 3, 1, 8, 8)).item() == pytest.approx(F.mse_loss(x, y).item(), rel=1e-6)


def test_the_background_is_the_median_frame_and_leaves_out_what_moves(tiny_data):
    dataset = EpisodeDataset.load(tiny_data, "train")
    background = background_frame(dataset)
    assert background.shape == (3, 64, 64) and 0.0 <= background.min() and background.max() <= 1.0
    assert torch.equal(background, background_frame(dataset))  # no random draw
    frames = to_float_images(dataset.frames)  # (E, L, 3, H, W)
    weights = foreground_weights(frames, background, 1.0, 0.1) - 1.0  # the foreground share of each pixel
    # the scene is mostly static: most pixels are background, and what differs is a small part of a frame
    share = weights.mean().item()
    assert 0.0 < share < 0.3, share
    # by segment (ids of envs.md: 1 table, 3+ the spheres, which move between episodes): the table is
    # background, the spheres are foreground
    segmentation = dataset.segmentation.unsqueeze(2)  # (E, L, 1, H, W)
    assert weights[segmentation == 1].mean().item() < 0.05
    assert weights[segmentation >= 3].mean().item() > 0.8
    # the background itself weighs 1 everywhere
    assert foreground_weights(background, background, 1.0, 0.1).eq(1.0).all()
    with pytest.raises(IndexError, match="episode indices"):
        dataset.frames_at(np.array([len(dataset)]), np.zeros((1, 1), dtype=np.int64))
    with pytest.raises(IndexError, match="frame indices"):
        dataset.frames_at(np.array([0]), np.array([[-1]]))


def test_a_step_with_s7_weighs_the_foreground_and_micro_batches_agree():
    torch.manual_seed(0)
    chosen = preset("debug")
    images = torch.rand(4, 2, 3, 64, 64)
    background = torch.rand(3, 64, 64)
    results = {}
    for name, foreground, micro in (
        ("plain", None, 0),
        ("zero", (background, 0.0, 0.1), 0),
        ("s7", (background, 4.0, 0.1), 0),
        ("s7-micro", (background, 4.0, 0.1), 1),
    ):
        torch.manual_seed(1)
        model = SAVi(chosen.savi)
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
        loss, norm, _ = train_step(model, optimizer, images, 1e6, micro, foreground=foreground)
        results[name] = (loss, norm, [p.grad.clone() for p in model.parameters()])
    # the loss reported is the plain MSE in every case; weight 0 is the plain step exactly
    assert results["zero"][0] == pytest.approx(results["plain"][0], rel=1e-6)
    assert results["s7"][0] == pytest.approx(results["plain"][0], rel=1e-6)
    for a, b in zip(results["zero"][2], results["plain"][2], strict=True):
        assert torch.allclose(a, b, atol=1e-7, rtol=1e-5)
    # with a weight the gradient changes, and is larger (every weight is >= 1)
    assert results["s7"][1] > results["plain"][1]
    assert results["s7-micro"][1] == pytest.approx(results["s7"][1], rel=1e-4)
    for a, b in zip(results["s7-micro"][2], results["s7"][2], strict=True):
        assert torch.allclose(a, b, atol=1e-7, rtol=1e-4)


def test_pretraining_with_s7_records_its_background_and_resumes_exactly(tiny_data, tmp_path):
    straight = tmp_path / "straight"
    pretrain(debug_run(tiny_data, straight, foreground_weight=4.0))
    state = load_checkpoint(straight / "checkpoints" / "latest.pt")
    assert state["config"]["pretrain.foreground_weight"] == 4.0
    assert torch.equal(state["extra"]["background"], background_frame(EpisodeDataset.load(tiny_data, "train")))
    # the same run without S7 trains differently
    plain = tmp_path / "plain"
    pretrain(debug_run(tiny_data, plain))
    other = load_checkpoint(plain / "checkpoints" / "latest.pt")
    assert "background" not in other["extra"]
    assert any(not torch.equal(t, other["model"][k]) for k, t in state["model"].items())
    # in two segments: the same weights as in one
    parts = tmp_path / "parts"
    pretrain(debug_run(tiny_data, parts, foreground_weight=4.0, steps=3))
    pretrain(debug_run(tiny_data, parts, foreground_weight=4.0, resume=True))
    assert_same_state(state, load_checkpoint(parts / "checkpoints" / "latest.pt"))
    # a resume reads the checkpoint's background rather than recomputing it
    other_bg = tmp_path / "other-bg"
    pretrain(debug_run(tiny_data, other_bg, foreground_weight=4.0, steps=3))
    saved = load_checkpoint(other_bg / "checkpoints" / "latest.pt")
    saved["extra"]["background"] = torch.full_like(saved["extra"]["background"], 0.5)
    save_checkpoint(other_bg / "checkpoints" / "latest.pt", saved)
    pretrain(debug_run(tiny_data, other_bg, foreground_weight=4.0, resume=True))
    resumed = load_checkpoint(other_bg / "checkpoints" / "latest.pt")
    assert resumed["step"] == 6 and resumed["extra"]["background"].eq(0.5).all()
    assert any(not torch.equal(t, state["model"][k]) for k, t in resumed["model"].items())
    # a resume must keep the weight: the checkpoint's config pins it
    with pytest.raises(CheckpointError, match="foreground_weight"):
        pretrain(debug_run(tiny_data, parts, foreground_weight=2.0, resume=True, steps=9))


def test_s7_flags_are_checked(tiny_data, tmp_path):
    with pytest.raises(ValueError, match="foreground_weight must be >= 0"):
        PretrainConfig(foreground_weight=-1.0)
    with pytest.raises(ValueError, match="foreground_tau > 0"):
        PretrainConfig(foreground_weight=1.0, foreground_tau=0.0)
    with pytest.raises(ValueError, match="--foreground-weight weighs SAVi"):
        pretrain(debug_run(tiny_data, tmp_path / "cnn", autoencoder="cnn", foreground_weight=1.0))
    assert not (tmp_path / "cnn").exists()
