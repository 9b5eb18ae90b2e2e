"""Actor, two-hot models and the EMA target."""

from __future__ import annotations

import torch

from sold_agent.behavior.actor import Actor, gaussian
from sold_agent.behavior.critic import EMATarget, TwoHotModel

SMALL = {"slot_dim": 8, "dim": 16, "heads": 2, "layers": 1, "ffn": 32, "registers": 2, "head_hidden": 32}


def test_actor_means_use_the_whole_open_interval():
    m = torch.tensor([[-10.0, -1.5, 0.0, 1.5, 10.0]])
    dist = gaussian(torch.cat([m, torch.zeros_like(m)], dim=-1))
    assert torch.allclose(dist.mean, torch.tanh(m))
    assert dist.mean.abs().max() <= 1 and dist.mean[0, 3] > 0.9  # no tanh(clamp(m, -1, 1)) cap at 0.7616
    m2 = torch.tensor([[2.0]], requires_grad=True)
    gaussian(torch.cat([m2, torch.zeros_like(m2)], -1)).mean.sum().backward()
    assert m2.grad.item() > 0.05  # no dead zone beyond |m| > 1
    std = gaussian(torch.tensor([[0.0, -50.0], [0.0, 50.0]])).stddev
    assert torch.allclose(std.flatten(), torch.tensor([0.1, 1.0]), atol=1e-4)


def test_actor_act_modes_and_shapes():
    torch.manual_seed(0)
    actor = Actor(action_dim=4, **SMALL)
    slots = torch.randn(1, 6, 3, 8)
    assert actor(slots).batch_shape == (1, 1) and actor(slots, start=0).batch_shape == (1, 6)
    for mode in ("train", "eval"):
        action = actor.act(slots, mode)
        assert action.shape == (1, 4) and action.abs().max() <= 1
    assert torch.equal(actor.act(slots, "eval"), actor.act(slots, "eval"))


def test_two_hot_model_and_ema_target():
    torch.manual_seed(0)
    critic = TwoHotModel(**SMALL)
    dist = critic(torch.randn(2, 5, 3, 8), start=1)
    assert dist.logits.shape == (2, 4, 255) and dist.mean.shape == (2, 4, 1)
    target = EMATarget(critic, decay=0.98)
    assert all(not p.requires_grad for p in target.model.parameters())
    before = [p.clone() for p in target.model.parameters()]
    with torch.no_grad():
        for p in critic.parameters():
            p.add_(1.0)
    target.update(critic)
    for old, new, online in zip(before, target.model.parameters(), critic.parameters(), strict=True):
        assert torch.allclose(new, 0.98 * old + 0.02 * online, atol=1e-6)
