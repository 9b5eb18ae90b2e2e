"""The paper recipe as behaviour (issue 20, item 4): one update of a tiny model with every switch of the `paper`
preset (fine-tuned SAVi, warm-up, per-group clips, EMA target critic, H, λ, context), pinned by what it does.

The models are the debug preset's sizes, so an update takes a second; everything else is `paper`'s. Each test
names the one-line change of the code that it catches (tried by hand, see the closing note of issue 20).
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import pytest
import torch
from test_recipe import window
from torch import nn

from sold_agent import agent as agent_module
from sold_agent.agent import SOLDAgent
from sold_agent.config import preset

GROUPS = ("autoencoder", "dynamics", "reward", "actor", "critic")  # the order of one update's optimiser steps
PAPER_CLIPS = {"autoencoder": 0.05, "dynamics": 3.0, "reward": 10.0, "actor": 10.0, "critic": 10.0}
PAPER_RATES = {"autoencoder": 3e-5, "dynamics": 1e-4, "reward": 1e-4, "actor": 3e-5, "critic": 3e-5}


def tiny_paper():
    """`paper`'s learning recipe on the debug preset's model sizes, batch 2."""
    paper, debug = preset("paper"), preset("debug")
    dynamics = dataclasses.replace(debug.dynamics, max_length=paper.learn.seq_len)
    return dataclasses.replace(
        paper, savi=debug.savi, dynamics=dynamics, sat=debug.sat, learn=dataclasses.replace(paper.learn, batch_size=2)
    )


def paper_window(chosen, seed: int = 0):
    """A random replay window of the preset's batch and window length (test_recipe's ``window``)."""
    return window(chosen.learn.batch_size, chosen.learn.seq_len, seed=seed)


@pytest.fixture
def paper_agent():
    torch.manual_seed(0)
    chosen = tiny_paper()
    return SOLDAgent(chosen, action_dim=4), chosen


def test_the_tiny_model_keeps_every_paper_switch(paper_agent):
    _, chosen = paper_agent
    learn = chosen.learn
    assert learn.finetune_autoencoder and not learn.cached_slots and learn.behavior_after == 0
    assert (learn.context, learn.horizon, learn.lam, learn.ema_decay, learn.warmup_steps) == (3, 15, 0.95, 0.98, 2_500)


def test_one_update_fine_tunes_savi_and_clips_each_group_at_the_papers_norm(paper_agent, monkeypatch):
    """Catches: SAVi's update under no_grad (fine-tuning a no-op), or another clip for any group."""
    agent, chosen = paper_agent
    calls = []
    real_clip = torch.nn.utils.clip_grad_norm_

    def spy(parameters, max_norm, *args, **kwargs):
        parameters = list(parameters)
        before = real_clip(parameters, max_norm, *args, **kwargs)
        after = torch.linalg.vector_norm(torch.stack([p.grad.norm() for p in parameters]))
        calls.append((max_norm, float(before), float(after)))
        return before

    monkeypatch.setattr(torch.nn.utils, "clip_grad_norm_", spy)
    savi = [p.detach().clone() for p in agent.autoencoder.parameters()]
    agent.train_step(paper_window(chosen))
    assert [max_norm for max_norm, _, _ in calls] == [PAPER_CLIPS[g] for g in GROUPS]
    for (max_norm, before, after), group in zip(calls, GROUPS, strict=True):
        assert after <= max_norm * (1 + 1e-4) + 1e-7, group
        if before > max_norm:
            assert after == pytest.approx(max_norm, rel=1e-4), group  # clipped to the norm, not below it
    assert calls[0][1] > PAPER_CLIPS["autoencoder"]  # SAVi's clip is active on this update
    changed = [not torch.equal(a, b) for a, b in zip(savi, agent.autoencoder.parameters(), strict=True)]
    assert sum(changed) > 0.5 * len(changed)


def test_learning_rates_warm_up_linearly_over_2500_steps_to_the_papers_rates(paper_agent):
    """Catches: a warm-up that starts at 0 ((steps) / warmup), another length, or another base rate."""
    agent, chosen = paper_agent
    agent.train_step(paper_window(chosen))
    for group in GROUPS:
        assert agent.optimizers[group].param_groups[0]["lr"] == pytest.approx(PAPER_RATES[group] / 2500)
    for group in GROUPS:
        agent.steps[group] = 1249
    agent.train_step(paper_window(chosen, 1))
    for group in GROUPS:
        assert agent.optimizers[group].param_groups[0]["lr"] == pytest.approx(PAPER_RATES[group] / 2)
    for group in GROUPS:
        agent.steps[group] = 2499
    agent.train_step(paper_window(chosen, 2))
    for group in GROUPS:
        assert agent.optimizers[group].param_groups[0]["lr"] == pytest.approx(PAPER_RATES[group])
    agent.train_step(paper_window(chosen, 3))  # and it stays there
    assert agent.optimizers["dynamics"].param_groups[0]["lr"] == pytest.approx(1e-4)


def test_the_target_critic_moves_by_ema_once_per_update_before_imagination(paper_agent):
    """Catches: the EMA after behaviour learning (it would track the critic after its step), another decay,
    or two EMA steps per update."""
    agent, chosen = paper_agent
    with torch.no_grad():  # a target apart from the critic, so that the decay shows
        for p in agent.critic_target.model.parameters():
            p.add_(0.1 * torch.randn_like(p))
    agent.steps["critic"], agent.base_lr["critic"] = 2_500, 1e-2  # a critic step large enough to show
    for seed in range(2):
        online = [p.detach().clone() for p in agent.critic.parameters()]
        target = [p.detach().clone() for p in agent.critic_target.model.parameters()]
        agent.train_step(paper_window(chosen, seed))
        after_online = list(agent.critic.parameters())
        assert any(not torch.equal(a, b) for a, b in zip(online, after_online, strict=True))  # the critic learnt
        for t0, c0, t1 in zip(target, online, agent.critic_target.model.parameters(), strict=True):
            torch.testing.assert_close(t1, 0.98 * t0 + 0.02 * c0, rtol=1e-5, atol=1e-6)


class FrameIndexModel(nn.Module):
    """A stand-in reward model or critic: for slots whose every entry is the frame index t it 'predicts'
    scale·t for each frame from ``start`` on (a .mean of shape (B, T − start, 1), like TwoHot's)."""

    def __init__(self, scale: float) -> None:
        super().__init__()
        self.scale = scale
        self.unused = nn.Parameter(torch.zeros(1))  # so that EMA and optimisers have a parameter

    def forward(self, slots: torch.Tensor, start: int = 0):
        mean = (slots[:, start:, 0, 0] * self.scale + 0.0 * self.unused)[..., None]
        return SimpleNamespace(mean=mean, log_prob=lambda x: -((mean.squeeze(-1) - x) ** 2))


def test_the_critic_learns_the_lambda_return_of_the_state_it_is_given_by_hand(paper_agent, monkeypatch):
    """Critic input frame C−1+k gets the return R_k that starts with the reward of frame C+k; H = 15, λ = 0.95.
    Catches: the critic fed imagined[:, 1:] (or start=c), returns built from the wrong frames, another λ or H."""
    agent, chosen = paper_agent
    c, h, gamma = chosen.learn.context, chosen.learn.horizon, chosen.learn.gamma
    seen = {}

    def fake_imagine(dynamics, actor, context, actions, horizon, *args, **kwargs):
        seen["horizon"], seen["context"] = horizon, context.shape[1]
        b, _, n, d = context.shape
        frames = torch.arange(c + horizon, dtype=torch.float32)[None, :, None, None].expand(b, -1, n, d)
        zeros = torch.zeros(b, horizon, agent.action_dim)
        entropies = torch.zeros(b, horizon, requires_grad=True)
        return SimpleNamespace(slots=frames.clone(), actions=zeros, entropies=entropies, samples=zeros)

    def fake_critic_loss(values, returns, target_values, weights, regularizer):
        seen["values"], seen["returns"], seen["targets"] = values.mean.squeeze(-1), returns, target_values
        return values.mean.sum() * 0.0, {}

    monkeypatch.setattr(agent_module, "imagine", fake_imagine)
    monkeypatch.setattr(agent_module, "critic_loss", fake_critic_loss)
    agent.reward, agent.critic = FrameIndexModel(1.0), FrameIndexModel(10.0)
    agent.critic_target.model = FrameIndexModel(10.0)
    agent.train_step(paper_window(chosen))
    assert seen["horizon"] == 15 and seen["context"] == c == 3
    frames_of_values = torch.arange(c - 1, c + h - 1, dtype=torch.float32)  # C−1 .. C+H−2
    torch.testing.assert_close(seen["values"][0], 10.0 * frames_of_values)
    torch.testing.assert_close(seen["targets"][0], 10.0 * frames_of_values)
    # by hand: r̂_k = C + k, v̂_k = 10 (C + k); R_H = v̂_{H−1}; R_k = r̂_k + γ((1 − λ) v̂_k + λ R_{k+1})
    expected, following = [], 10.0 * (c + h - 1)
    for k in reversed(range(h)):
        following = (c + k) + gamma * ((1 - 0.95) * 10.0 * (c + k) + 0.95 * following)
        expected.append(following)
    torch.testing.assert_close(seen["returns"][0], torch.tensor(expected[::-1]), rtol=1e-5, atol=1e-4)
