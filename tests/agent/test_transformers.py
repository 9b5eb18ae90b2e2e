"""SAT and OCVP-Seq: the paper preset's parameter counts, causality and rollout shapes (agent.md §4, §5, §17.1)."""

from __future__ import annotations

import torch

from sold_agent.nn.slot_aggregation import SlotAggregationTransformer
from sold_agent.nn.transformer import MLPHead
from sold_agent.world_model.dynamics import OCVPSeq


def count(*modules) -> int:
    return sum(p.numel() for m in modules for p in m.parameters())


def paper_sat() -> SlotAggregationTransformer:
    return SlotAggregationTransformer(slot_dim=128, dim=256, heads=8, layers=4, ffn=512, registers=4)


def test_paper_parameter_counts():
    sat = paper_sat()
    assert count(sat) == 2_140_672
    assert count(sat, MLPHead(256, 512, 255)) == 2_403_583  # reward model / critic
    assert count(sat, MLPHead(256, 512, 8)) == 2_276_872  # actor
    assert count(OCVPSeq(128, 4, 256, 8, 4, 512)) == 4_284_032


def test_sat_outputs_do_not_depend_on_the_future():
    torch.manual_seed(0)
    sat = SlotAggregationTransformer(slot_dim=8, dim=16, heads=2, layers=2, ffn=32, registers=2)
    slots = torch.randn(2, 5, 3, 8)
    out, _ = sat(slots)
    assert out.shape == (2, 5, 16)
    changed = slots.clone()
    changed[:, 3:] = torch.randn(2, 2, 3, 8)
    out_changed, _ = sat(changed)
    assert torch.allclose(out[:, :3], out_changed[:, :3], atol=1e-6)
    assert not torch.allclose(out[:, 3:], out_changed[:, 3:])
    later, _ = sat(slots, start=2)
    assert torch.allclose(later, out[:, 2:])


def test_explicit_attention_weights_match_the_fused_path():
    torch.manual_seed(0)
    sat = SlotAggregationTransformer(slot_dim=8, dim=16, heads=2, layers=2, ffn=32, registers=2)
    slots = torch.randn(1, 4, 3, 8)
    fused, none = sat(slots)
    explicit, weights = sat(slots, need_weights=True)
    assert none == [] and len(weights) == 2
    assert torch.allclose(fused, explicit, atol=1e-6)
    step = 3 + 1 + 2
    w = weights[0][0, 0]  # (L, L), head 0
    assert torch.allclose(w.sum(-1), torch.ones(4 * step), atol=1e-6)
    assert w[0, step:].abs().max() == 0  # step 0 sees nothing later
    assert w[step + 3, 3:step].abs().max() == 0  # step 1's [out] does not see step 0's [out]/registers


def test_dynamics_rollout_shapes_and_batch_of_one():
    torch.manual_seed(0)
    dynamics = OCVPSeq(slot_dim=8, action_dim=4, dim=16, heads=2, layers=1, ffn=32).eval()
    for batch in (1, 3):
        slots = torch.randn(batch, 3, 5, 8)
        actions = torch.randn(batch, 17, 4)
        predicted = dynamics.rollout(slots, actions, steps=15, num_context=3)
        assert predicted.shape == (batch, 15, 5, 8)
    # the first prediction is the model's last output on the context window
    first = dynamics(slots, actions[:, :3])[:, -1]
    assert torch.allclose(predicted[:, 0], first, atol=1e-6)


def test_agent_parameter_totals():
    """agent.md §17.1: 11,933,770 trainable parameters for SOLD (paper preset), ≈ 59.4M for w/o OCE (A8)."""
    import dataclasses

    from sold_agent.agent import GROUPS, SOLDAgent
    from sold_agent.config import preset

    paper = preset("paper")
    agent = SOLDAgent(paper, action_dim=4)
    assert sum(count(getattr(agent, g)) for g in GROUPS) == 11_933_770
    cnn = dataclasses.replace(paper, learn=dataclasses.replace(paper.learn, autoencoder="cnn"))
    agent = SOLDAgent(cnn, action_dim=4)
    parts = {g: count(getattr(agent, g)) for g in GROUPS}
    assert parts == {
        "autoencoder": 13_912_707,
        "dynamics": 17_350_144,
        "reward": 9_459_967,
        "actor": 9_206_792,
        "critic": 9_459_967,
    }
    assert sum(parts.values()) == 59_389_577
