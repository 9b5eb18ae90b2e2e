"""SAVi modules at 64×64: shapes, the paper's parameter count and init, equivariance and normalisation."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch
import torch.nn.functional as F

from sold_agent.config import preset
from sold_agent.world_model.savi.decoder import BroadcastConv, composite
from sold_agent.world_model.savi.model import SAVi


def model(name: str, dtype=torch.float32, **changes) -> SAVi:
    torch.manual_seed(0)
    config = dataclasses.replace(preset(name).savi, **changes)
    return SAVi(config).to(dtype)


@pytest.mark.parametrize("name", ["paper", "small", "debug"])
def test_shapes_of_every_module(name):
    savi = model(name)
    c = savi.config
    b, t, n, d = 2, 3, c.num_slots, c.slot_dim
    images = torch.rand(b, t, 3, 64, 64)
    locations = c.feature_size**2
    features = savi.encoder(images[:, 0])
    assert features.shape == (b, locations, c.feature_dim)
    keys, values = savi.corrector.keys_values(features)
    assert keys.shape == values.shape == (b, locations, d)
    init = savi.initializer(b)
    assert init.shape == (b, n, d)
    slots, attention = savi.corrector(keys, values, init, iterations=3)
    assert slots.shape == (b, n, d) and attention.shape == (b, n, locations)
    assert savi.predictor(slots).shape == (b, n, d)
    assert savi.decoder(slots.reshape(-1, d)).shape == (b * n, 4, 64, 64)
    out = savi(images)
    assert out.slots.shape == (b, t, n, d)
    assert out.attention.shape == (b, t, n, locations)
    assert out.decoded.reconstruction.shape == (b, t, 3, 64, 64)
    assert out.decoded.rgbs.shape == (b, t, n, 3, 64, 64)
    assert out.decoded.masks.shape == (b, t, n, 1, 64, 64)
    assert out.loss.shape == () and torch.isfinite(out.loss)


def test_paper_parameter_count_matches_the_spec():
    """agent.md §2.9: 565,700 in total, per part as listed."""
    savi = model("paper")
    parts = {
        name: sum(p.numel() for p in getattr(savi, name).parameters())
        for name in ("encoder", "corrector", "predictor", "decoder", "initializer")
    }
    assert parts == {
        "encoder": 85_824,
        "corrector": 165_888,
        "predictor": 131_968,
        "decoder": 181_124,
        "initializer": 896,
    }
    assert sum(p.numel() for p in savi.parameters()) == 565_700


def test_initialisation_follows_the_reference():
    """agent.md §2.6 / §2.2: zero biases, initial slots within sqrt(6/((N+1)·D)), orthogonal GRU weight_hh."""
    savi = model("paper")
    gru = savi.corrector.gru
    # named explicitly: a filter on names ending in "bias" missed the GRU's bias_ih and bias_hh
    assert torch.count_nonzero(gru.bias_ih) == 0 and torch.count_nonzero(gru.bias_hh) == 0
    biases = [name for name, _ in savi.named_parameters() if "bias" in name.rsplit(".", 1)[-1]]
    assert "corrector.gru.bias_ih" in biases and "corrector.gru.bias_hh" in biases
    for name, param in savi.named_parameters():
        if name in biases:
            assert torch.count_nonzero(param) == 0, name
    bound = math.sqrt(6 / (8 * 128))
    assert abs(bound - 0.0765) < 1e-4
    slots = savi.initializer.slots
    assert slots.abs().max() <= bound and slots.abs().max() > 0.9 * bound
    w = savi.corrector.gru.weight_hh  # (384, 128): orthonormal columns
    assert torch.allclose(w.T @ w, torch.eye(128), atol=1e-5)


def test_slot_attention_scale_is_one_over_sqrt_of_the_slot_dim():
    assert model("paper").corrector.scale == pytest.approx(1 / math.sqrt(128))  # A6, paper eq. 1


@pytest.mark.parametrize("name", ["paper", "debug"])
def test_attention_sums_to_one_over_slots_and_masks_sum_to_one(name):
    savi = model(name)
    out = savi(torch.rand(2, 2, 3, 64, 64))
    assert torch.allclose(out.attention.sum(dim=2), torch.ones(()), atol=1e-5)
    assert torch.allclose(out.decoded.masks.sum(dim=2), torch.ones(()), atol=1e-5)
    assert out.decoded.rgbs.min() >= 0 and out.decoded.rgbs.max() <= 1
    assert out.decoded.reconstruction.min() >= 0 and out.decoded.reconstruction.max() <= 1


@pytest.mark.parametrize("name", ["small", "debug"])
def test_permuting_the_initial_slots_permutes_slots_and_masks(name):
    savi = model(name, dtype=torch.float64, channels_last=False)
    c = savi.config
    images = torch.rand(2, 3, 3, 64, 64, dtype=torch.float64)
    initial = torch.randn(2, c.num_slots, c.slot_dim, dtype=torch.float64)
    perm = torch.randperm(c.num_slots, generator=torch.Generator().manual_seed(1))
    assert not torch.equal(perm, torch.arange(c.num_slots))
    a = savi(images, initial_slots=initial)
    b = savi(images, initial_slots=initial[:, perm])
    assert torch.allclose(b.slots, a.slots[:, :, perm], atol=1e-9)
    assert torch.allclose(b.attention, a.attention[:, :, perm], atol=1e-9)
    assert torch.allclose(b.decoded.masks, a.decoded.masks[:, :, perm], atol=1e-9)
    assert torch.allclose(b.decoded.reconstruction, a.decoded.reconstruction, atol=1e-9)
    # and the learned initial slots are not all the same (otherwise the test above would be vacuous)
    assert not torch.allclose(a.slots[:, :, 0], a.slots[:, :, 1])


def test_broadcast_conv_equals_the_materialised_broadcast():
    """The paper decoder's first conv (decision A9) against conv(broadcast(z) + P), values and gradients."""
    torch.manual_seed(0)
    layer = BroadcastConv(slot_dim=16, channels=8, kernel=5, size=64).double()
    z = torch.randn(3, 16, dtype=torch.float64, requires_grad=True)
    fast = layer(z)
    grid = layer.position(layer.grid).permute(2, 0, 1)[None]
    slow = F.conv2d(z[:, :, None, None].expand(-1, -1, 64, 64) + grid, layer.conv.weight, layer.conv.bias, padding=2)
    assert torch.allclose(fast, slow, atol=1e-10)
    weights = torch.randn_like(slow)
    g_fast = torch.autograd.grad((fast * weights).sum(), [z, layer.conv.weight, layer.position.weight])
    g_slow = torch.autograd.grad((slow * weights).sum(), [z, layer.conv.weight, layer.position.weight])
    for f, s in zip(g_fast, g_slow, strict=True):
        assert torch.allclose(f, s, atol=1e-8)


def test_decoding_in_checkpointed_chunks_gives_the_same_loss_and_gradients():
    full = model("paper", decode_chunk=0)
    chunked = model("paper", decode_chunk=1)
    images = torch.rand(1, 3, 3, 64, 64)
    grads = []
    for savi in (full, chunked):
        loss = savi(images).loss
        loss.backward()
        grads.append((loss.detach(), [p.grad.clone() for p in savi.parameters()]))
    assert torch.allclose(grads[0][0], grads[1][0], atol=1e-7)
    for a, b in zip(grads[0][1], grads[1][1], strict=True):
        assert torch.allclose(a, b, atol=1e-6, rtol=1e-4)


def test_composite_clamps_rgb_and_normalises_masks_over_slots():
    decoded = torch.tensor([[2.0, -1.0, 0.5, 0.0], [0.2, 0.4, 0.6, math.log(3.0)]])[None, :, :, None, None]
    recon, rgbs, masks = composite(decoded)  # 1 frame, 2 slots, 1×1 pixel
    assert rgbs[0, 0, :, 0, 0].tolist() == [1.0, 0.0, 0.5]  # hard clamp
    assert masks[0, :, 0, 0, 0].tolist() == pytest.approx([0.25, 0.75])
    assert recon[0, :, 0, 0].tolist() == pytest.approx([0.25 + 0.15, 0.3, 0.125 + 0.45])
