"""Pure building blocks of behaviour learning (agent.md §5.2, §6.1, §8): hand-computed values."""

from __future__ import annotations

import math

import pytest
import torch

from sold_agent.behavior.returns import discount_weights, lambda_returns
from sold_agent.nn.distributions import TwoHot, symexp, symlog, symmetric_bins
from sold_agent.nn.masks import alibi_slopes, sat_mask
from sold_agent.nn.normalize import ReturnNormalizer

INF = float("-inf")


def test_symlog_symexp():
    x = torch.tensor([-100.0, -1.0, 0.0, 0.5, 1e4])
    assert torch.allclose(symexp(symlog(x)), x, rtol=1e-5)
    assert symlog(torch.tensor(math.e - 1)).item() == pytest.approx(1.0)


def test_bins_match_linspace_and_are_mirrored():
    bins = symmetric_bins()
    assert bins.shape == (255,) and bins[127] == 0
    assert torch.equal(bins, -bins.flip(0))
    assert torch.allclose(bins, torch.linspace(-20, 20, 255), atol=1e-5)
    assert (bins[1] - bins[0]).item() == pytest.approx(40 / 254, rel=1e-5)  # spacing 0.15748


def test_uniform_logits_read_exactly_zero_and_two_hot_targets_round_trip():
    bins = symmetric_bins()
    assert TwoHot(torch.zeros(3, 255), bins).mean.abs().max().item() < 1e-6
    values = torch.tensor([0.0, 0.3, -2.5, 17.0, -300.0, 1e3])
    dist = TwoHot(torch.zeros(6, 255), bins)
    target = dist.target(values)
    assert torch.allclose(target.sum(-1), torch.ones(6))
    assert (target > 0).sum(-1).max() <= 2
    read = TwoHot(torch.log(target.clamp_min(1e-30)), bins).mean.squeeze(-1)
    assert torch.allclose(read, values, rtol=1e-4, atol=1e-5)
    # hand value: symlog(0.3) = ln 1.3 = 0.26236 lies between bins 128 (0.15748) and 129 (0.31496)
    y = math.log(1.3)
    w_upper = (y - 40 / 254) / (40 / 254)
    assert target[1, 129].item() == pytest.approx(w_upper, rel=1e-4)
    assert target[1, 128].item() == pytest.approx(1 - w_upper, rel=1e-4)


def test_out_of_range_values_put_all_mass_on_the_edge_bin():
    target = TwoHot(torch.zeros(2, 255), symmetric_bins()).target(torch.tensor([1e12, -1e12]))
    assert target[0, 254] == 1 and target[1, 0] == 1


def test_log_prob_is_highest_when_the_distribution_is_the_two_hot_target():
    bins = symmetric_bins()
    dist = TwoHot(torch.zeros(255), bins)
    best = torch.log(dist.target(torch.tensor(4.0)).clamp_min(1e-12))
    at_best = TwoHot(best, bins).log_prob(torch.tensor(4.0))
    gen = torch.Generator().manual_seed(0)
    for _ in range(20):
        other = best + 0.1 * torch.randn(255, generator=gen)
        assert TwoHot(other, bins).log_prob(torch.tensor(4.0)) < at_best
    # and the gradient of the cross-entropy vanishes there
    logits = best.clone().requires_grad_()
    TwoHot(logits, bins).log_prob(torch.tensor(4.0)).backward()
    assert logits.grad.abs().max() < 1e-6


def test_lambda_returns_by_hand():
    r = torch.tensor([[1.0, 2.0, 3.0]])
    v = torch.tensor([[10.0, 20.0, 30.0]])
    g, lam = 0.5, 0.8
    r2 = 3 + g * 30  # 18
    r1 = 2 + g * ((1 - lam) * 20 + lam * r2)  # 2 + 0.5·(4 + 14.4) = 11.2
    r0 = 1 + g * ((1 - lam) * 10 + lam * r1)  # 1 + 0.5·(2 + 8.96) = 6.48
    assert torch.allclose(lambda_returns(r, v, g, lam), torch.tensor([[r0, r1, r2]]))
    assert torch.allclose(lambda_returns(r, v, g, lam), torch.tensor([[6.48, 11.2, 18.0]]))
    assert torch.allclose(discount_weights(3, 0.96), torch.tensor([[1.0, 0.96, 0.9216]]))
    with pytest.raises(ValueError):
        lambda_returns(r, v[:, :2], g, lam)


def test_return_normaliser():
    norm = ReturnNormalizer()
    norm.update(torch.arange(101.0))  # q5 = 5, q95 = 95
    assert norm.low.item() == pytest.approx(0.05) and norm.high.item() == pytest.approx(0.95)
    assert norm.scale == 1.0  # max(1, 0.9)
    for _ in range(500):
        norm.update(torch.arange(101.0))
    assert norm.scale == pytest.approx(90.0, rel=1e-2)
    copy = ReturnNormalizer()
    copy.load_state_dict(norm.state_dict())
    assert copy.scale == norm.scale


def test_alibi_slopes():
    assert alibi_slopes(8) == pytest.approx([2 ** (-0.5 * (h + 1)) for h in range(8)])
    assert alibi_slopes(8)[:3] == pytest.approx([0.7071, 0.5, 0.3536], abs=1e-4)
    assert alibi_slopes(6) == pytest.approx(alibi_slopes(4) + alibi_slopes(8)[0::2][:2])


def test_sat_mask_written_out_by_hand():
    """2 steps, 1 slot + 1 extra ([out]) token per step, one head with slope 0.5. Tokens: s0 o0 s1 o1."""
    mask = sat_mask(steps=2, num_slots=1, extra=1, slopes=[0.5])
    expected = torch.tensor(
        [
            [0.0, 0.0, INF, INF],  # s0 sees step 0
            [0.0, 0.0, INF, INF],  # o0 sees step 0
            [0.0, INF, 0.5, 0.5],  # s1 sees s0 (not o0) and step 1 (bias 0.5·τ = 0.5)
            [0.0, INF, 0.5, 0.5],  # o1 likewise
        ]
    )
    assert mask.shape == (1, 4, 4)
    assert torch.equal(mask[0], expected)
