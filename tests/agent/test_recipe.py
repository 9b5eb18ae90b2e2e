"""The CPU recipe (R1-R10 of the sold-agent README), state slots, the slot cache and the behaviour losses."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch
from torch import nn
from torch.nn import functional as F

from sold_agent.agent import SOLDAgent, imagination_starts
from sold_agent.behavior.imagination import imagine
from sold_agent.behavior.losses import actor_loss, critic_loss
from sold_agent.behavior.returns import discount_weights, lambda_returns
from sold_agent.config import LearnConfig, preset
from sold_agent.data.offline import to_float_images
from sold_agent.data.replay import ReplayBuffer, Window
from sold_agent.nn.distributions import TwoHot, symmetric_bins
from sold_agent.world_model.dynamics import OCVPSeq
from sold_agent.world_model.state_slots import FEATURES, StateSlots


def window(b: int, t: int, slots: tuple[int, int] | None = None, seed: int = 0) -> Window:
    rng = np.random.default_rng(seed)
    first = np.zeros((b, t), bool)
    first[:, 0] = True
    return Window(
        rng.integers(0, 256, (b, t, 64, 64, 3), dtype=np.uint8),
        rng.uniform(-1, 1, (b, t, 4)).astype(np.float32),
        rng.uniform(0, 1, (b, t)).astype(np.float32),
        first,
        np.zeros((b, t), bool),
        None if slots is None else rng.normal(size=(b, t, *slots)).astype(np.float32),
    )


# ---------------------------------------------------------------- R1: dynamics start as a copy


def test_zero_initialised_dynamics_copy_the_last_slots_for_every_imagined_step():
    torch.manual_seed(0)
    model = OCVPSeq(14, 4, 32, 2, 1, 64, max_length=4, zero_init_output=True).eval()
    slots = torch.randn(3, 3, 5, 14)
    predicted = model.rollout(slots, torch.randn(3, 17, 4), steps=15, num_context=3)
    assert torch.equal(predicted, slots[:, -1:].expand(-1, 15, -1, -1))
    default = OCVPSeq(14, 4, 32, 2, 1, 64, max_length=4).eval()  # paper init: not a copy
    assert not torch.allclose(default.rollout(slots, torch.randn(3, 17, 4), 1, 3), slots[:, -1:])


def test_paper_preset_keeps_the_paper_recipe_and_small_has_the_cpu_one():
    paper, small = preset("paper"), preset("small")
    assert not paper.dynamics.zero_init_output and paper.dynamics.max_length == 18
    assert (paper.learn.imagine_from, paper.learn.actor_window, paper.learn.behavior_after) == ("context", 0, 0)
    assert paper.learn.warmup_steps == 2_500 and paper.learn.finetune_autoencoder and not paper.learn.cached_slots
    assert not paper.learn.clamp_actions and paper.learn.imagine_starts == 0 and paper.dynamics.dim == 256
    lrs = [getattr(paper.learn, f"lr_{g}") for g in ("autoencoder", "dynamics", "reward", "actor", "critic")]
    assert lrs == [3e-5, 1e-4, 1e-4, 3e-5, 3e-5]  # agent.md §7.1
    assert not paper.pretrain.curriculum and paper.pretrain.seq_len == 8
    assert (paper.loop.train_every, paper.loop.updates, paper.loop.world_model_updates) == (25, 2, 0)
    assert small.dynamics.zero_init_output and small.learn.cached_slots and not small.learn.finetune_autoencoder
    assert small.learn.clamp_actions and small.learn.imagine_from == "all"
    assert small.loop.world_model_updates <= small.learn.behavior_after  # the burst trains the world model only
    state = preset("small", "state").learn
    assert not state.cached_slots and not state.finetune_autoencoder  # nothing to cache or fine-tune
    assert preset("small", "cnn").learn.finetune_autoencoder  # the CNN is always trained online
    with pytest.raises(ValueError, match="slot cache needs a frozen SAVi"):
        LearnConfig(autoencoder="cnn", cached_slots=True)
    # issue 20, item 2: the cache would silently freeze a SAVi that is meant to be fine-tuned
    with pytest.raises(ValueError, match=r"cached_slots=True.*finetune_autoencoder=True"):
        LearnConfig(cached_slots=True, finetune_autoencoder=True)


# ---------------------------------------------------------------- R3: imagination starts


def test_imagination_starts_cover_every_window_of_context_frames():
    slots = torch.arange(2 * 6, dtype=torch.float32).view(2, 6, 1, 1)  # value = 6·b + t
    actions = torch.arange(2 * 6, dtype=torch.float32).view(2, 6, 1) + 100
    context, acted = imagination_starts(slots, actions, 3, "context")
    assert context[:, :, 0, 0].tolist() == [[0, 1, 2], [6, 7, 8]]
    assert acted[:, :, 0].tolist() == [[101, 102], [107, 108]]
    context, acted = imagination_starts(slots, actions, 3, "all")
    assert context.shape == (2 * 4, 3, 1, 1) and acted.shape == (8, 2, 1)
    assert context[:, 0, 0, 0].tolist() == [0, 6, 1, 7, 2, 8, 3, 9]  # start-major
    assert torch.equal(acted[:, :, 0] - 100, context[:, 1:, 0, 0])  # the actions that led to frames 1, 2
    torch.manual_seed(0)
    sub, sub_acted = imagination_starts(slots, actions, 3, "all", count=3)
    assert sub.shape[0] == 3 and torch.equal(sub_acted[:, :, 0] - 100, sub[:, 1:, 0, 0])


def test_clamped_imagined_actions_stay_in_the_action_box():
    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)
    with torch.no_grad():
        agent.actor.head.outp.bias[4:] = 50.0  # σ → 1: samples far outside [−1, 1]
    free = imagine(agent.dynamics, agent.actor, torch.randn(64, 2, 3, FEATURES), torch.zeros(64, 1, 4), 3)
    held = imagine(
        agent.dynamics, agent.actor, torch.randn(64, 2, 3, FEATURES), torch.zeros(64, 1, 4), 3, clamp_actions=True
    )
    assert free.actions.abs().max() > 1.5 and held.actions.abs().max() <= 1.0


# ---------------------------------------------------------------- the behaviour losses by hand


def test_actor_loss_by_hand_with_per_step_entropy_weights():
    returns = torch.tensor([[3.0, 2.0, 1.0]])
    baseline = torch.tensor([[1.0, 1.5, 9.0]])
    entropies = torch.tensor([[0.5, 1.0, 2.0]])
    weights = torch.tensor([[1.0, 0.5, 0.25]])
    loss, metrics = actor_loss(returns, baseline, entropies, weights, scale=2.0, entropy_weight=0.1)
    # return term over k < H−1: −mean(w·(R − v)/S) = −(1·2/2 + 0.5·0.5/2)/2 = −0.5625
    # entropy term over all k, each with its own w_k: −mean(w·H) = −(0.5 + 0.5 + 0.5)/3 = −0.5
    assert metrics["train/actor_return_loss"] == pytest.approx(-0.5625)
    assert metrics["train/actor_entropy_loss"] == pytest.approx(-0.05)
    assert loss.item() == pytest.approx(-0.6125)


def test_reinforce_actor_loss_by_hand_weighs_log_probabilities_by_a_constant_advantage():
    """R14: L = −mean(w·sg((R − v)/S)·log π) over k < H − 1, plus the same entropy term."""
    returns = torch.tensor([[3.0, 2.0, 1.0]], requires_grad=True)
    baseline = torch.tensor([[1.0, 1.5, 9.0]])
    entropies = torch.tensor([[0.5, 1.0, 2.0]])
    weights = torch.tensor([[1.0, 0.5, 0.25]])
    log_probs = torch.tensor([[-1.0, 2.0, 5.0]], requires_grad=True)
    loss, metrics = actor_loss(returns, baseline, entropies, weights, 2.0, 0.1, log_probs)
    # advantages (R − v)/S = 1, 0.25 (k = 2 is not scored): −(1·1·(−1) + 0.5·0.25·2)/2 = 0.375
    assert metrics["train/actor_return_loss"] == pytest.approx(0.375)
    assert loss.item() == pytest.approx(0.375 - 0.05)
    loss.backward()
    # d/d log π_k = −w_k·A_k/2 for k < 2, nothing for the last; no gradient back into the returns
    assert log_probs.grad[0].tolist() == pytest.approx([-0.5, -0.0625, 0.0])
    assert returns.grad is None


def test_reinforce_imagination_keeps_the_dynamics_out_of_the_graph():
    """R14: without pathwise the imagined frames carry no gradient, the log-probabilities do, and they are
    log π of the samples the dynamics got; with it (paper) the frames carry the actions' gradient."""
    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)
    context, acted = torch.randn(8, 2, 3, FEATURES), torch.zeros(8, 1, 4)
    score = imagine(agent.dynamics, agent.actor, context, acted, 3, pathwise=False)
    assert not score.slots.requires_grad and not score.samples.requires_grad
    assert score.log_probs.shape == (8, 3) and score.log_probs.requires_grad
    first = agent.actor(context, start=1)
    assert torch.allclose(score.log_probs[:, 0], first.log_prob(score.samples[:, None, 0])[:, 0])
    path = imagine(agent.dynamics, agent.actor, context, acted, 3)
    assert path.slots.requires_grad and path.samples.requires_grad and path.log_probs is None


def test_r15_replay_advantages_and_loss_by_hand():
    from sold_agent.behavior.replay_advantage import replay_actor_loss, replay_advantages

    # γ = λ = 0.5, rewards 1, 2 on reaching frames c, c + 1; values 3, 4, 5 at frames c − 1 .. c + 1:
    # R_1 = 2 + 0.5·(0.5·5 + 0.5·5) = 4.5; R_0 = 1 + 0.5·(0.5·4 + 0.5·4.5) = 3.125; A = R − v = 0.125, 0.5
    advantages = replay_advantages(torch.tensor([[1.0, 2.0]]), torch.tensor([[3.0, 4.0, 5.0]]), 0.5, 0.5)
    assert advantages[0].tolist() == pytest.approx([0.125, 0.5])
    with pytest.raises(ValueError, match="one value more"):
        replay_advantages(torch.ones(1, 2), torch.ones(1, 2), 0.5, 0.5)
    log_probs = torch.tensor([[-1.0, -2.0], [-3.0, -4.0]], requires_grad=True)
    loss, metrics = replay_actor_loss(log_probs, torch.tensor([[1.0, -1.0], [0.0, 2.0]]))
    assert loss.item() == pytest.approx(1.25)  # −(−1 − 4)/4: only the two positive advantages count
    assert metrics["actor/replay_better_share"] == 0.5
    loss.backward()
    assert log_probs.grad.flatten().tolist() == pytest.approx([-0.25, 0.0, 0.0, -0.25])


@pytest.mark.parametrize("window", [0, 2])
def test_r15_replay_log_probs_are_the_actor_s_as_it_acts(window):
    """Frame t's log-probability of the recorded action is the actor's on the history up to t (its last
    ``window`` frames under R6), so no later frame leaks in."""
    from sold_agent.behavior.replay_advantage import replay_log_probs

    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)
    slots, actions = torch.randn(3, 6, 3, FEATURES), torch.rand(3, 6, 4) * 2 - 1
    got = replay_log_probs(agent.actor, slots, actions, 2, window)  # frames 1 .. 4
    assert got.shape == (3, 4)
    for k, t in enumerate(range(1, 5)):
        seen = slots[:, : t + 1] if window == 0 else slots[:, max(0, t - window + 1) : t + 1]
        expected = agent.actor(seen).log_prob(actions[:, t + 1, None])[:, 0]
        assert torch.allclose(got[:, k], expected, atol=1e-5)


def test_r15_the_replay_term_pulls_the_actor_towards_recorded_actions_that_beat_its_value():
    """Windows whose recorded rewards are high (so every advantage is positive) and whose actions are one
    fixed vector: with R15 the actor's mean moves to it; without, it does not."""
    import dataclasses as dc

    target = torch.tensor([0.6, -0.6, 0.4, 0.0])
    distances = {}
    for weight in (0.0, 1.0):
        torch.manual_seed(0)
        chosen = preset("debug", "state")
        learn = dc.replace(chosen.learn, warmup_steps=0, lr_actor=3e-3, replay_actor_weight=weight)
        agent = SOLDAgent(dc.replace(chosen, learn=learn), action_dim=4)
        slots = torch.randn(8, 5, 3, FEATURES)
        actions, rewards = target.expand(8, 5, 4).clone(), torch.full((8, 5), 5.0)
        for _ in range(60):
            metrics: dict[str, float] = {}
            agent._train_behavior(slots, actions, metrics, rewards)
        with torch.no_grad():
            mean = agent.actor(slots, start=1).mean  # (8, 4, 4)
        distances[weight] = float((mean - target).norm(dim=-1).mean())
        if weight:
            assert metrics["actor/replay_better_share"] == 1.0
    # measured: 0.08 with R15, 1.77 without (the imagined loss alone takes the mean elsewhere)
    assert distances[1.0] < 0.3 < 0.6 < distances[0.0], distances
    with pytest.raises(ValueError, match="needs the window's rewards"):
        agent._train_behavior(slots, actions, {})


# ---------------------------------------------------------------- R17: imitating the oracle's steps


def test_r17_bc_loss_by_hand_and_zero_without_oracle_steps():
    from sold_agent.behavior.imitation import oracle_bc_loss

    means = torch.tensor([[[0.5, 0.0], [0.2, 0.2]], [[-1.0, 1.0], [0.0, 0.0]]])  # (B=2, K=2, A=2)
    actions = torch.tensor([[[0.0, 0.0], [0.2, 0.2]], [[1.0, 1.0], [0.3, -0.4]]])
    oracle = torch.tensor([[True, True], [True, False]])
    loss, metrics = oracle_bc_loss(means, actions, oracle)
    # by hand: squared errors 0.25, 0, 4 at the three oracle steps (the fourth, 0.25, is the actor's): 4.25 / 3
    assert loss.item() == pytest.approx(4.25 / 3) and metrics["actor/bc_share"] == 0.75
    none, _ = oracle_bc_loss(means, actions, torch.zeros(2, 2, dtype=torch.bool))
    assert none.item() == 0.0


def test_r19_moving_steps_weigh_more_by_hand_and_weight_one_is_r17():
    from sold_agent.behavior.imitation import oracle_bc_loss
    from sold_agent.config import LearnConfig

    # (B=1, K=3, A=4): a moving oracle step (‖xyz‖ = 0.5 ≥ 0.2), a holding one (0.1), an actor step (moving)
    actions = torch.tensor([[[0.3, 0.4, 0.0, 0.0], [0.1, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]]])
    means = torch.zeros(1, 3, 4)
    oracle = torch.tensor([[True, True, False]])
    # squared errors 0.25, 1.01 (the gripper entry counts in the error, not in "moving"), 1 (not the oracle's)
    plain, _ = oracle_bc_loss(means, actions, oracle)
    assert plain.item() == pytest.approx((0.25 + 1.01) / 2)
    weighted, metrics = oracle_bc_loss(means, actions, oracle, moving_weight=10.0)
    assert weighted.item() == pytest.approx((10 * 0.25 + 1.01) / 11)  # by hand: w = 10, 1, 0
    assert metrics["actor/bc_share"] == pytest.approx(2 / 3)  # the share of oracle steps, unweighted
    assert torch.equal(oracle_bc_loss(means, actions, oracle, moving_weight=1.0)[0], plain)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="moving_weight must be > 0"):
            oracle_bc_loss(means, actions, oracle, moving_weight=bad)
        with pytest.raises(ValueError, match="oracle_bc_moving_weight must be > 0"):
            LearnConfig(oracle_bc_moving_weight=bad)


def test_r21_oracle_windows_end_at_oracle_steps_by_hand_and_refuse_what_they_cannot_draw():
    """R21: every candidate is an oracle step (never the reset entry, never the actor's), its window ends at
    it or starts at its episode's first entry, windows stay inside one episode across the ring's end, and
    candidates are drawn in proportion to draw_weight (moving steps) and 1 (the others)."""
    from sold_agent.behavior.imitation import OracleWindows, oracle_window_length
    from sold_agent.data.replay import ReplayBuffer

    replay = ReplayBuffer(20, (1, 1, 3), 4, slot_shape=(1, 2), oracle_flags=True)

    def episode(length: int, oracle: bool, moving: int) -> None:
        for i in range(length):  # entry i's action is [0.5, 0, 0, 0] (moving) for 1 <= i <= moving, else still
            action = np.array([0.5 if 1 <= i <= moving else 0.0, 0, 0, 0], np.float32)
            slots = np.full((1, 2), i, np.float32)  # the entry's index, to read windows back
            # an oracle episode flags its reset entry too: it must still never be a candidate
            replay.add(np.zeros((1, 1, 3), np.uint8), action, 0.0, i == 0, i == length - 1, slots, oracle)

    episode(6, oracle=False, moving=2)  # ring 0-5: the actor's, never a candidate
    episode(8, oracle=True, moving=2)  # ring 6-13
    episode(10, oracle=True, moving=0)  # evicts the first: ring 14-19 and 0-3 (wraps)
    windows = OracleWindows(replay, 3, draw_weight=10.0)
    assert len(windows) == 7 + 9  # entries 1..7 and 1..9
    # by hand, episode of 8: entries 1 and 2 start at 0, entry k >= 2 ends its window: [k - 2, k - 1, k]
    expected = [[0, 1, 2], [0, 1, 2], [1, 2, 3], [2, 3, 4], [3, 4, 5], [4, 5, 6], [5, 6, 7]]
    expected += [[0, 1, 2], [0, 1, 2], *([k - 2, k - 1, k] for k in range(3, 10))]
    offsets = [(row - row[0]) % 20 for row in windows.rows]
    assert all(list(o) == [0, 1, 2] for o in offsets)  # consecutive ring entries, the wrap included
    starts = [6] * 7 + [14] * 9
    assert [list((row - s) % 20) for row, s in zip(windows.rows, starts, strict=True)] == expected
    assert windows.weights.tolist() == [10.0, 10.0, *[1.0] * 5, *[1.0] * 9]  # draw_weight on the moving steps
    generator = torch.Generator().manual_seed(0)
    window = windows.sample(4000, generator)
    assert window.slots.shape == (4000, 3, 1, 2) and window.oracle[:, -1].all()
    starts_at_zero = (window.slots[:, 0, 0, 0] == 0) & (window.slots[:, 1, 0, 0] == 1)
    first_two = window.is_first[:, 0] & (np.abs(window.action[:, 1:, 0]).max(1) > 0)  # the 8-episode's start
    assert first_two.mean() == pytest.approx(20 / 34, abs=0.03)  # 2·10 of 2·10 + 14·1
    assert (first_two <= starts_at_zero).all()
    assert not window.is_first[:, 1:].any()  # no window runs into the next episode
    assert oracle_window_length(preset("small", "state").learn) == 5  # R6's 4 frames + the imitated entry
    debug = preset("debug", "state").learn
    assert debug.actor_window == 0 and oracle_window_length(debug) == debug.seq_len
    for make, message in (
        (lambda: OracleWindows(replay, 1), "needs >= 2 entries"),
        (lambda: OracleWindows(replay, 11), "no oracle step in an episode of >= 11"),
        (lambda: OracleWindows(replay, 3, draw_weight=0.0), "draw_weight must be finite and > 0"),
        (lambda: OracleWindows(replay, 3, draw_weight=math.inf), "draw_weight must be finite and > 0"),
        (lambda: OracleWindows(ReplayBuffer(5, (1,), 4), 2), "needs a replay with oracle flags"),
    ):
        with pytest.raises(ValueError, match=message):
            make()


def test_r23_advice_labels_every_step_for_the_windows_and_the_imitation_loss_by_hand():
    """R23: with the oracle's answers in the replay every entry 1.. of every episode is a cloning candidate,
    the actor's included, its answer deciding whether it moves; R17's loss then fits the actor's mean to the
    answers at every step, whatever was done there and whoever did it, by hand."""
    from sold_agent.behavior.actor import replay_policy
    from sold_agent.behavior.imitation import OracleWindows

    replay = ReplayBuffer(20, (1, 1, 3), 4, slot_shape=(1, 2), oracle_flags=True, advice=True)
    with pytest.raises(ValueError, match="advice must be given exactly"):
        replay.add(np.zeros((1, 1, 3), np.uint8), np.zeros(4, np.float32), 0.0, True, False, np.zeros((1, 2)), False)
    for length, oracle in ((6, False), (8, True)):  # the actor's episode, then the oracle's
        for i in range(length):  # the actions never move; the answers move at entries 1 and 2
            advice = np.array([0.5 if 1 <= i <= 2 else 0.0, 0, 0, 0], np.float32)
            slots = np.full((1, 2), i, np.float32)
            replay.add(
                np.zeros((1, 1, 3), np.uint8),
                np.zeros(4, np.float32),
                0.0,
                i == 0,
                i == length - 1,
                slots,
                oracle,
                advice,
            )
    windows = OracleWindows(replay, 3, draw_weight=10.0)
    assert len(windows) == 5 + 7  # entries 1..5 of the actor's episode, 1..7 of the oracle's
    assert windows.weights.tolist() == [10.0, 10.0, 1.0, 1.0, 1.0, 10.0, 10.0, *[1.0] * 5]

    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)
    slots = torch.randn(2, 4, 3, FEATURES)
    actions, advice = torch.randn(2, 4, 4), torch.rand(2, 4, 4) * 2 - 1
    oracle = torch.tensor([[False, True, False, False], [False, False, False, False]])
    with torch.no_grad():
        means = replay_policy(agent.actor, slots, 0, agent.preset.learn.actor_window).mean  # (2, 3, 4)
        expected = ((means - advice[:, 1:]) ** 2).sum(-1).mean()  # every step, equal weights (R19 off)
        got, metrics = agent._imitation_loss(slots, actions, oracle, advice)
        torch.testing.assert_close(got, expected)
        assert metrics["actor/bc_share"] == 1.0
        other, _ = agent._imitation_loss(slots, torch.randn(2, 4, 4), ~oracle, advice)  # not what was done
        torch.testing.assert_close(other, expected)
        flagged, _ = agent._imitation_loss(slots, actions, oracle)  # without: only the flagged step, R17
        torch.testing.assert_close(flagged, ((means[0, 0] - actions[0, 1]) ** 2).sum())

    # a training update hands the window's answers to the loss (R17 inside behaviour learning)
    seen = []
    agent._imitation_loss = lambda *args: (seen.append(args[3]), (torch.zeros(()), {}))[1]
    learn = dataclasses.replace(agent.preset.learn, oracle_bc_weight=1.0, behavior_after=0)
    agent.preset = dataclasses.replace(agent.preset, learn=learn)
    b, t = 2, learn.context + learn.horizon
    window = Window(
        obs=np.zeros((b, t, 1, 1, 3), np.uint8),
        action=np.zeros((b, t, 4), np.float32),
        reward=np.zeros((b, t), np.float32),
        is_first=np.eye(1, t, dtype=bool).repeat(b, 0),
        is_last=np.zeros((b, t), bool),
        slots=np.random.default_rng(0).normal(size=(b, t, 3, FEATURES)).astype(np.float32),
        oracle=np.zeros((b, t), bool),
        advice=np.full((b, t, 4), 0.25, np.float32),
    )
    agent.train_step(window)
    assert len(seen) == 1 and torch.equal(seen[0], torch.as_tensor(window.advice))


def test_replay_policy_sees_what_acting_shows_at_every_frame():
    """behavior.actor.replay_policy from frame 0: with an R6 window, each frame's distribution is the actor's
    on the last ``window`` frames up to it; without, on all of them."""
    from sold_agent.behavior.actor import replay_policy

    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)
    slots = torch.randn(3, 6, 3, FEATURES)
    for window_ in (0, 2):
        with torch.no_grad():
            got = replay_policy(agent.actor, slots, 0, window_)
            assert got.batch_shape == (3, 5)
            for t in range(5):
                seen = slots[:, : t + 1] if window_ == 0 else slots[:, max(0, t - window_ + 1) : t + 1]
                expected = agent.actor(seen)
                torch.testing.assert_close(got.mean[:, t], expected.mean[:, 0], atol=1e-5, rtol=1e-5)
                torch.testing.assert_close(got.stddev[:, t], expected.stddev[:, 0], atol=1e-5, rtol=1e-5)


def test_r17_pulls_the_actor_mean_to_the_oracle_actions_only_where_flagged():
    """Windows whose actions are one fixed vector: with R17 and every step flagged the oracle's, the actor's
    mean moves to it; with R17 and no step flagged, or without R17, it does not."""
    import dataclasses as dc

    from sold_agent.behavior.actor import replay_policy

    target = torch.tensor([0.6, -0.6, 0.4, 0.0])
    distances = {}
    for weight, flagged in ((0.0, True), (1.0, False), (1.0, True)):
        torch.manual_seed(0)
        chosen = preset("debug", "state")
        learn = dc.replace(chosen.learn, warmup_steps=0, lr_actor=3e-3, oracle_bc_weight=weight, actor_window=2)
        agent = SOLDAgent(dc.replace(chosen, learn=learn), action_dim=4)
        slots = torch.randn(8, 5, 3, FEATURES)
        actions, rewards = target.expand(8, 5, 4).clone(), torch.zeros(8, 5)
        oracle = torch.full((8, 5), flagged)
        for _ in range(60):
            metrics: dict[str, float] = {}
            agent._train_behavior(slots, actions, metrics, rewards, oracle)
        with torch.no_grad():
            mean = replay_policy(agent.actor, slots, 0, 2).mean  # (8, 4, 4): what the term trained
        distances[weight, flagged] = float((mean - target).norm(dim=-1).mean())
        if weight:
            assert metrics["actor/bc_share"] == float(flagged)
        else:
            assert "train/actor_bc_loss" not in metrics
    assert distances[1.0, True] < 0.3 < 0.6 < min(distances[0.0, True], distances[1.0, False]), distances
    with pytest.raises(ValueError, match="needs the window's oracle flags"):
        agent._train_behavior(slots, actions, {}, rewards)
    with pytest.raises(ValueError, match="oracle_bc_weight must be >= 0"):
        LearnConfig(oracle_bc_weight=-1.0)


def test_r17_is_wired_to_the_action_after_each_frame_and_its_own_flag(monkeypatch):
    """The term compares the actor's mean at frame t (frames 0 .. T − 2, R6's window) with actions[:, t + 1]
    under oracle[:, t + 1]: actions and flags that differ per frame pin the offsets."""
    import sold_agent.agent as agent_module
    from sold_agent.behavior.actor import replay_policy

    torch.manual_seed(0)
    chosen = preset("debug", "state")  # T = 5
    learn = dataclasses.replace(chosen.learn, oracle_bc_weight=1.0, actor_window=2, oracle_bc_moving_weight=7.0)
    agent = SOLDAgent(dataclasses.replace(chosen, learn=learn), action_dim=4)
    slots = torch.randn(2, 5, 3, FEATURES)
    actions = torch.linspace(-0.9, 0.9, 5)[None, :, None].expand(2, 5, 4).clone()  # actions[:, j] = j's
    oracle = torch.tensor([[False, True, False, True, True], [True, False, True, False, False]])
    seen = {}

    def capture(means, taken, flags, moving_weight):
        seen["means"], seen["taken"], seen["flags"], seen["weight"] = means, taken, flags, moving_weight
        return means.sum() * 0.0, {}

    monkeypatch.setattr(agent_module, "oracle_bc_loss", capture)
    with torch.no_grad():  # before the update changes the actor
        expected = replay_policy(agent.actor, slots, 0, 2).mean
    agent._train_behavior(slots, actions, {}, torch.zeros(2, 5), oracle)
    torch.testing.assert_close(seen["means"].detach(), expected)
    torch.testing.assert_close(seen["taken"], actions[:, 1:])
    assert torch.equal(seen["flags"], oracle[:, 1:]) and seen["weight"] == 7.0  # R19's weight: the preset's


def test_a_train_step_with_r17_reads_the_window_flags():
    torch.manual_seed(0)
    chosen = preset("debug", "state")
    learn = dataclasses.replace(chosen.learn, imagine_from="all", actor_window=2, oracle_bc_weight=1.0)
    agent = SOLDAgent(dataclasses.replace(chosen, learn=learn), action_dim=4)
    data = window(2, 5, (3, FEATURES))
    data.oracle = np.zeros((2, 5), bool)
    data.oracle[0, 2:] = True
    metrics = agent.train_step(data)
    assert all(math.isfinite(v) for v in metrics.values())
    assert metrics["actor/bc_share"] == pytest.approx(3 / 8) and metrics["train/actor_bc_loss"] > 0


def test_critic_loss_by_hand():
    bins = symmetric_bins()  # bins[127] = 0; neighbours 20/127 apart (symlog space)
    logits = torch.zeros(1, 2, 255)
    logits[0, :, 127] = math.log(3.0)  # both steps: p(bin 127) = 3/257, every other bin 1/257
    values = TwoHot(logits, bins)
    weights = torch.tensor([[1.0, 0.5]])
    returns, targets = torch.tensor([[0.0, 1.0]]), torch.tensor([[0.0, 0.0]])
    loss, metrics = critic_loss(values, returns, targets, weights, 0.1)
    peak = -math.log(3 / 257)  # −log p of a target at 0: all its two-hot mass on bin 127
    off = math.log(257)  # a target of 1 (symlog ln 2) splits between bins 131 and 132, each at 1/257
    assert metrics["train/critic_return_loss"] == pytest.approx((peak + 0.5 * off) / 2, rel=1e-5)
    assert metrics["train/critic_target_regularization_loss"] == pytest.approx(0.1 * 1.5 * peak / 2, rel=1e-5)
    assert loss.item() == pytest.approx((peak + 0.5 * off) / 2 + 0.1 * 1.5 * peak / 2, rel=1e-5)
    swapped, _ = critic_loss(values, targets, returns, weights, 0.1)  # returns and targets in the wrong terms
    assert swapped.item() == pytest.approx(1.5 * peak / 2 + 0.1 * (peak + 0.5 * off) / 2, rel=1e-5)
    assert metrics["train/return_mse_loss"] == pytest.approx(0.5, abs=1e-6)  # both read 0; returns 0 and 1


# ---------------------------------------------------------------- behaviour learning by itself


class KnownDynamics(nn.Module):
    """A differentiable world with no parameters: the gripper slot's position (features 4:7) moves by
    0.5·action each step; everything else stays."""

    def rollout(self, slots: torch.Tensor, actions: torch.Tensor, steps: int, num_context: int) -> torch.Tensor:
        last = slots[:, num_context - 1 : num_context]
        move = torch.zeros_like(last)
        move[:, 0, 0, 4:7] = 0.5 * actions[:, num_context - 1, :3]
        return last + move


class KnownReward(nn.Module):
    """r = exp(−‖p − g‖) for the gripper slot's position p and a fixed goal g; read through .mean."""

    goal = torch.tensor([1.0, -1.0, 0.5])

    def forward(self, slots: torch.Tensor, start: int = 0):
        distance = (slots[:, start:, 0, 4:7] - self.goal).norm(dim=-1, keepdim=True)
        return type("Dist", (), {"mean": torch.exp(-distance)})()


def test_actor_critic_raises_the_imagined_return_of_a_known_world_within_seconds():
    torch.manual_seed(0)
    chosen = preset("debug", "state")
    learn = dataclasses.replace(chosen.learn, horizon=5, warmup_steps=0, lr_actor=1e-3, lr_critic=1e-3)
    agent = SOLDAgent(dataclasses.replace(chosen, learn=learn), action_dim=4)
    agent.dynamics, agent.reward = KnownDynamics(), KnownReward()
    slots = torch.zeros(16, 7, 3, FEATURES)
    slots[:, :, 0, 4:7] = torch.randn(16, 1, 3)  # the gripper starts somewhere and stays for the context
    actions = torch.zeros(16, 7, 4)
    returns = []
    for _ in range(100):
        metrics: dict[str, float] = {}
        agent.critic_target.update(agent.critic)
        agent._train_behavior(slots, actions, metrics)
        returns.append(metrics["imagine/return"])
    # measured: mean of the first 10 updates 0.78, of the last 10 2.48 (a wrong sign or a cut gradient stays flat)
    assert np.mean(returns[-10:]) > np.mean(returns[:10]) + 0.8, (returns[:10], returns[-10:])


def test_reinforce_and_dynamics_gradients_point_the_same_way_in_a_known_world():
    """R14: over many imagined starts the score-function gradient of the actor's mean estimates the same
    direction as the gradient back through the (known, differentiable) dynamics: towards the goal."""
    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)  # horizon 3, context 2
    dynamics, reward = KnownDynamics(), KnownReward()
    context = torch.zeros(4096, 2, 3, FEATURES)
    context[:, :, 0, 4:7] = torch.randn(4096, 1, 3)
    gradients = {}
    for kind in ("dynamics", "reinforce"):
        rollout = imagine(dynamics, agent.actor, context, torch.zeros(4096, 1, 4), 3, pathwise=kind == "dynamics")
        rewards = reward(rollout.slots, start=2).mean.squeeze(-1)  # (B, 3)
        returns = lambda_returns(rewards, torch.zeros_like(rewards), 0.96, 0.95)
        weights = discount_weights(3, 0.96)
        log_probs = rollout.log_probs if kind == "reinforce" else None
        baseline = returns.detach().mean(0, keepdim=True)  # constant across starts: leaves both unbiased
        loss, _ = actor_loss(returns, baseline.expand_as(returns), rollout.entropies, weights, 1.0, 0.0, log_probs)
        agent.actor.zero_grad()
        loss.backward()
        gradients[kind] = agent.actor.head.outp.bias.grad[:3].clone()  # the means of the three moving axes
    cosine = F.cosine_similarity(gradients["dynamics"], gradients["reinforce"], dim=0).item()
    # measured: 0.997 (loss gradients −0.113, 0.017, −0.025 and −0.055, 0.013, −0.011: both raise the mean
    # of x, towards the goal's x = 1); a flipped sign gives about −1, a cut log-probability no gradient at all
    assert cosine > 0.8, (cosine, gradients)


# ---------------------------------------------------------------- full updates


@pytest.mark.parametrize("autoencoder", ["savi", "state"])
def test_train_step_at_batch_size_one(autoencoder):
    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", autoencoder), action_dim=4)
    slots = (3, FEATURES) if autoencoder == "state" else None
    metrics = agent.train_step(window(1, 5, slots))
    assert all(math.isfinite(v) for v in metrics.values())
    assert {"train/actor_loss", "train/critic_loss", "imagine/lambda_return", "actor/entropy"} <= set(metrics)


def test_r15_is_wired_to_the_window_s_own_frames_by_hand(monkeypatch):
    """In _train_behavior: the target critic reads the real window from frame C − 1, the recorded rewards of
    frames C .. T − 1 make the λ-returns, and the log-probabilities are of the actions taken at C − 1 .. T − 2.
    Catches a reward or value shifted by one frame, and the wrong actions."""
    from test_paper_recipe import FrameIndexModel

    import sold_agent.agent as agent_module
    from sold_agent.behavior.replay_advantage import replay_log_probs

    torch.manual_seed(0)
    chosen = preset("debug", "state")  # context 2, horizon 3: T = 5
    learn = dataclasses.replace(chosen.learn, replay_actor_weight=1.0, actor_window=2)
    agent = SOLDAgent(dataclasses.replace(chosen, learn=learn), action_dim=4)
    agent.critic_target.model = FrameIndexModel(10.0)  # v(frame t) = 10 t on slots whose entries are t
    c, t_len, gamma, lam = 2, 5, learn.gamma, learn.lam
    slots = torch.arange(t_len, dtype=torch.float32)[None, :, None, None].expand(2, t_len, 3, FEATURES).clone()
    actions = torch.linspace(-0.9, 0.9, t_len)[None, :, None].expand(2, t_len, 4).clone()  # actions[:, j] = j's
    rewards = 100.0 + torch.arange(t_len, dtype=torch.float32)[None].expand(2, -1)  # 100 + j on reaching j
    seen = {}

    def capture(log_probs, advantages):
        seen["log_probs"], seen["advantages"] = log_probs, advantages
        return log_probs.sum() * 0.0, {}

    monkeypatch.setattr(agent_module, "replay_actor_loss", capture)
    with torch.no_grad():  # before the update changes the actor
        right = replay_log_probs(agent.actor, slots, actions, c, 2)
        shifted = replay_log_probs(agent.actor, slots, torch.roll(actions, 1, dims=1), c, 2)
    agent._train_behavior(slots, actions, {}, rewards)
    # by hand: frames 2, 3, 4 carry rewards 102, 103, 104 and values 20, 30, 40; the actions at frames 1, 2, 3
    # (values 10, 20, 30) are scored, with R_H := v(4) = 40
    following, expected = 40.0, []
    for frame in (4, 3, 2):
        following = (100.0 + frame) + gamma * ((1 - lam) * 10.0 * frame + lam * following)
        expected.append(following - 10.0 * (frame - 1))
    torch.testing.assert_close(seen["advantages"][0], torch.tensor(expected[::-1]))
    torch.testing.assert_close(seen["log_probs"].detach(), right)
    assert not torch.allclose(seen["log_probs"].detach(), shifted, atol=1e-3)


def test_a_train_step_with_r14_and_r15_logs_both_and_stays_finite():
    """The small preset's imagination (every start, R3; a 2-frame actor window, R6) with REINFORCE (R14) and
    the replay term (R15) in one real update."""
    torch.manual_seed(0)
    chosen = preset("debug", "state")
    learn = dataclasses.replace(
        chosen.learn, imagine_from="all", actor_window=2, actor_gradient="reinforce", replay_actor_weight=1.0
    )
    agent = SOLDAgent(dataclasses.replace(chosen, learn=learn), action_dim=4)
    metrics = agent.train_step(window(2, 5, (3, FEATURES)))
    assert all(math.isfinite(v) for v in metrics.values())
    assert {"train/actor_replay_loss", "actor/replay_better_share", "train/actor_return_loss"} <= set(metrics)


@pytest.mark.parametrize(
    "flags", [{}, {"actor_gradient": "reinforce", "replay_actor_weight": 1.0}, {"oracle_bc_weight": 1.0}]
)
def test_actor_loss_gradients_reach_no_dynamics_reward_or_critic_parameter(flags):
    """In a real train_step: the actor's backward leaves every other model's gradients as they were (the
    paper's estimator, R14 with R15, and R17 on a window whose steps are all the oracle's)."""
    torch.manual_seed(0)
    chosen = preset("debug")
    agent = SOLDAgent(dataclasses.replace(chosen, learn=dataclasses.replace(chosen.learn, **flags)), action_dim=4)
    real = SOLDAgent._step
    checked = []

    def checking(self, group, loss, metrics, name):
        if group != "actor":
            return real(self, group, loss, metrics, name)
        others = [p for m in (self.dynamics, self.reward, self.critic) for p in m.parameters()]
        before = [None if p.grad is None else p.grad.clone() for p in others]
        real(self, group, loss, metrics, name)
        for p, g in zip(others, before, strict=True):
            assert (p.grad is None and g is None) or torch.equal(p.grad, g)
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in self.actor.parameters())
        checked.append(True)

    agent._step = checking.__get__(agent)
    data = window(2, 5)
    if flags.get("oracle_bc_weight"):
        data.oracle = np.ones((2, 5), bool)
    agent.train_step(data)
    assert checked == [True]


def cached_debug():
    """The debug preset with the slot cache (R2) and a frozen SAVi."""
    chosen = preset("debug")
    return dataclasses.replace(
        chosen, learn=dataclasses.replace(chosen.learn, cached_slots=True, finetune_autoencoder=False)
    )


def test_slot_cache_updates_never_run_the_autoencoder():
    torch.manual_seed(0)
    chosen = cached_debug()
    agent = SOLDAgent(chosen, action_dim=4)
    agent.autoencoder.forward = agent.autoencoder.decode = agent.autoencoder.encode = None  # would raise if called
    metrics = agent.train_step(window(2, 5, (3, 32)))
    assert "train/image_loss" not in metrics and "train/reconstruction_loss" not in metrics
    assert "gradients/dynamics_pre_clip" in metrics and "dynamics/open_loop_mse_03" in metrics
    with pytest.raises(ValueError, match="window has none"):
        agent.train_step(window(2, 5))


def test_with_the_slot_cache_the_report_draws_the_cached_slots():
    """Issue 20, item 3: the PNGs showed slots re-encoded from the window's first frame, not the cached ones."""
    torch.manual_seed(0)
    chosen = cached_debug()
    agent = SOLDAgent(chosen, action_dim=4)
    batch = window(1, chosen.learn.seq_len, (chosen.savi.num_slots, chosen.savi.slot_dim))
    images = to_float_images(torch.as_tensor(batch.obs[:1]))
    slots, decoded, which = agent.report_slots(batch, images)
    assert torch.equal(slots, torch.as_tensor(batch.slots[:1])) and which.startswith("cached slots")
    assert torch.equal(decoded.masks, agent.autoencoder.decode(slots).masks)
    assert not torch.allclose(slots, agent.autoencoder(images).slots)  # re-encoding would draw other slots
    pictures = agent.report(batch)
    assert "autoencoder_reconstruction" in pictures and "actor_attention" in pictures
    plain = SOLDAgent(preset("debug"), action_dim=4)
    assert plain.report_slots(batch, images)[2] == "slots encoded from the window's first frame"


def test_behaviour_waits_for_the_world_model():
    torch.manual_seed(0)
    chosen = preset("debug", "state")
    chosen = dataclasses.replace(chosen, learn=dataclasses.replace(chosen.learn, behavior_after=2))
    agent = SOLDAgent(chosen, action_dim=4)
    actor = [p.clone() for p in agent.actor.parameters()]
    seen = [set(agent.train_step(window(2, 5, (3, FEATURES)))) for _ in range(3)]
    assert "train/actor_loss" not in seen[0] | seen[1] and "train/actor_loss" in seen[2]
    assert agent.steps["actor"] == 1 and "autoencoder" not in agent.optimizers
    assert any(not torch.equal(a, b) for a, b in zip(actor, agent.actor.parameters(), strict=True))


# ---------------------------------------------------------------- state slots (R5)


def test_state_slots_by_hand_with_padding_velocity_and_goal():
    builder = StateSlots(max_objects=3, has_goal=True)
    entities = {
        "grip": np.array([1.4, 0.75, 0.55]),
        "opening": 0.025,
        "objects": np.array([[1.3, 0.85, 0.45], [1.2, 0.65, 0.55]]),
        "rgb": np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 1.0]]),
        "goal": np.array([1.3, 0.75, 0.75]),
    }
    slots, positions = builder(entities, None)
    assert slots.shape == (5, FEATURES) and slots.dtype == np.float32 and np.isfinite(slots).all()
    assert slots[:, :4].argmax(1).tolist() == [0, 1, 1, 3, 2]  # gripper, 2 objects, padding, goal
    np.testing.assert_allclose(slots[0, 4:7], [1.0, 0.0, 0.0], atol=1e-6)  # (1.4 − 1.3) / 0.1
    np.testing.assert_allclose(slots[1, 4:7], [0.0, 1.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(slots[4, 4:7], [0.0, 0.0, 2.0], atol=1e-6)
    assert slots[0, 13] == pytest.approx(0.5) and slots[1:, 13].tolist() == [0, 0, 0, 0]
    np.testing.assert_allclose(slots[2, 10:13], [0.0, 0.5, 1.0])
    assert not slots[:, 7:10].any()  # no velocity on the first frame
    assert slots[3].tolist() == [0, 0, 0, 1] + [0] * 10  # padding: the type flag and nothing else
    moved = {**entities, "grip": entities["grip"] + np.array([0.03, 0.0, -0.015])}
    later, _ = builder(moved, positions)
    np.testing.assert_allclose(later[0, 7:10], [1.0, 0.0, -0.5], atol=1e-6)  # per 0.03 m
    assert not later[1:, 7:10].any()
    with pytest.raises(ValueError, match="do not fit"):
        builder({**entities, "objects": np.zeros((4, 3)), "rgb": np.zeros((4, 3))}, None)


def test_a_block_off_the_table_stops_at_the_box_and_the_gripper_is_not_clamped():
    """R11: a block that falls (no floor) bottoms out 5 cm below the table top, with no velocity once there."""
    builder = StateSlots(max_objects=2, has_goal=True)
    entities = {
        "grip": np.array([1.3, 0.75, 0.0]),  # the gripper is never clamped: (0.0 − 0.55) / 0.1 = −5.5
        "opening": 0.0,
        "objects": np.array([[1.3, 0.75, 0.445], [1.3, 0.95, 0.37]]),
        "rgb": np.zeros((2, 3)),
        "goal": np.array([1.3, 0.75, 0.445]),
    }
    slots, positions = builder(entities, None)
    np.testing.assert_allclose(slots[:3, 6], [-5.5, -1.05, -1.8], atol=1e-5)  # both blocks inside the box
    fallen = {**entities, "objects": np.array([[1.3, 0.75, -0.2], [3.0, 0.95, -55.0]])}
    later, positions = builder(fallen, positions)
    np.testing.assert_allclose(later[1:3, 4:7], [[0.0, 0.0, -2.0], [6.0, 2.0, -2.0]], atol=1e-5)
    np.testing.assert_allclose(later[1:3, 9], [-0.95 * 0.1 / 0.03, -0.2 * 0.1 / 0.03], atol=1e-5)
    still, _ = builder({**fallen, "objects": fallen["objects"] - np.array([0.0, 0.0, 10.0])}, positions)
    assert not still[1:3, 7:10].any() and still[0, 6] == pytest.approx(-5.5)


def test_the_clamp_never_touches_reach_spheres():
    """R11 cannot change a Reach run: every sphere of 200 resets per Reach task lies inside the box (they are
    sites, which never move), so its slots are the unclamped ones."""
    from sold_agent import envs
    from sold_agent.world_model.state_slots import OBJECT_HIGH, OBJECT_LOW, POSITION_SCALE, WORKSPACE_CENTRE

    for name in ("ReachSpecific", "ReachSpecificRelative", "ReachDistinct", "ReachDistinctGroups"):
        env = envs.make_env(f"SOLD/{name}-v0")
        try:
            for seed in range(200):
                _, info = env.reset(seed=seed)
                units = (envs.scene_entities(info)["objects"] - WORKSPACE_CENTRE) / POSITION_SCALE
                assert (units > OBJECT_LOW + 0.5).all() and (units < OBJECT_HIGH - 0.5).all(), (name, seed)
        finally:
            env.close()


def test_state_slots_from_real_envs_and_wrappers_are_refused():
    from sold_agent import envs

    reach = envs.make_env("SOLD/ReachSpecific-v0")
    push = envs.make_env("SOLD/PushSpecific-v0")
    try:
        assert envs.scene_layout(reach) == (5, False)  # Reach's goal is its target: left out
        assert envs.scene_layout(push) == (5, True)
        agent = SOLDAgent(preset("debug", "state"), action_dim=4)
        agent.attach_env(reach)
        _, info = reach.reset(seed=1)
        state = agent.observe(None, None, True, info)
        first = state.history[-1][0].numpy()
        n = int(info["num_objects"])
        assert first.shape == (6, FEATURES) and np.isfinite(first).all()
        assert first[1 : 1 + n, 1].all() and first[1 + n :, 3].all()
        np.testing.assert_allclose(first[1 : 1 + n, 10:13], info["object_rgb"][:n], atol=1e-6)
        _, _, _, _, info = reach.step(np.array([1.0, 0.0, 0.0, 0.0], np.float32))
        state = agent.observe(state, None, False, info)
        assert state.history[-1][0, 0, 7] > 0.5  # the gripper moved along +x, about 0.03 m
    finally:
        reach.close()
        push.close()
    dmc = pytest.importorskip("dm_control")
    del dmc
    cartpole = envs.make_env("SOLD/DMC-CartpoleBalance-v0")
    try:
        with pytest.raises(ValueError, match="state slots need one of the eight SOLD tasks"):
            SOLDAgent(preset("debug", "state"), action_dim=1).attach_env(cartpole)
    finally:
        cartpole.close()


# ---------------------------------------------------------------- replay


def test_replay_with_slots_round_trips_and_loads_into_a_larger_buffer():
    buffer = ReplayBuffer(capacity=12, obs_shape=(2, 2, 3), action_dim=1, slot_shape=(2, 3))
    for e in range(4):  # 4 episodes of 5 steps in 12 places: the first two are evicted, one wraps
        for i in range(5):
            slots = np.full((2, 3), 10 * e + i, np.float32)
            buffer.add(np.full((2, 2, 3), e, np.uint8), np.full(1, i, np.float32), 0.0, i == 0, i == 4, slots)
    with pytest.raises(ValueError, match="slots must be given"):
        buffer.add(np.zeros((2, 2, 3), np.uint8), np.zeros(1, np.float32), 0.0, True, False)
    bigger = ReplayBuffer(capacity=40, obs_shape=(2, 2, 3), action_dim=1, slot_shape=(2, 3))
    bigger.load_state_dict(buffer.state_dict())
    assert [n for _, n in bigger.episodes] == [5, 5] and bigger.size == buffer.size
    a = buffer.sample(32, 4, torch.Generator().manual_seed(3))
    b = bigger.sample(32, 4, torch.Generator().manual_seed(3))
    for name in ("obs", "action", "slots", "is_first", "is_last"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.slots[:, :, 0, 0], 10 * a.obs[:, :, 0, 0, 0] + a.action[:, :, 0])
    small = ReplayBuffer(capacity=8, obs_shape=(2, 2, 3), action_dim=1, slot_shape=(2, 3))
    with pytest.raises(ValueError, match="holding 10 steps"):
        small.load_state_dict(buffer.state_dict())
    plain = ReplayBuffer(capacity=12, obs_shape=(2, 2, 3), action_dim=1)
    with pytest.raises(ValueError, match="fields"):
        plain.load_state_dict(buffer.state_dict())


def test_a_checkpoint_rebuilds_the_preset_it_was_trained_with():
    """`sold-agent evaluate` builds the agent from the run's config, not from today's named preset."""
    from sold_agent.config import DynamicsConfig, preset_from_config, to_dict

    small = preset("small", "state")
    config = {
        "preset": "small",
        **{k: to_dict(getattr(small, k)) for k in ("savi", "dynamics", "sat", "learn", "loop")},
    }
    assert preset_from_config(config).learn == small.learn and preset_from_config(config).dynamics == small.dynamics
    old = dict(config, dynamics={"dim": 128, "heads": 4, "layers": 2, "ffn": 256, "max_length": 18, "dropout": 0.1})
    assert preset_from_config(old).dynamics == DynamicsConfig(dim=128, heads=4, layers=2, ffn=256)  # older run
    with pytest.raises(ValueError, match="unknown LearnConfig fields"):
        preset_from_config(dict(config, learn={**config["learn"], "bogus": 1}))


# ---------------------------------------------------------------- results/state_diagnosis.py's action ranking


def played_episodes(count: int = 2, frames: int = 8) -> list[dict]:
    """Episodes as state_diagnosis.play returns them: slots (T, 3, F), actions (T, 4), rewards 1 (T,)."""
    rng = np.random.default_rng(0)
    return [
        {
            "slots": rng.normal(size=(frames, 3, FEATURES)).astype(np.float32),
            "actions": rng.uniform(-1, 1, (frames, 4)).astype(np.float32),
            "rewards": np.ones(frames, np.float32),
        }
        for _ in range(count)
    ]


def test_action_ranking_scores_every_oracle_window_and_repeats():
    """state_diagnosis.action_ranking: one entry per window of C + H frames, the oracle's true discounted
    reward by hand, shares in [0, 1], and the same numbers for the same seed."""
    from results.state_diagnosis import action_ranking

    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)  # context 2, horizon 3, γ 0.96
    episodes = played_episodes()
    first = action_ranking(agent, episodes, 2, 3, seed=5)
    assert first["windows"] == 2 * (8 - 5 + 1)
    assert first["oracle_true_discounted_reward"] == pytest.approx(1 + 0.96 + 0.96**2)
    assert all(0.0 <= first[k] <= 1.0 for k in first if k.startswith("share_"))
    torch.rand(3)  # the global stream elsewhere does not matter
    assert action_ranking(agent, episodes, 2, 3, seed=5) == first
    assert action_ranking(agent, episodes, 2, 3, seed=6) != first  # other random and actor actions


def test_imagined_vs_real_replays_recorded_episodes_exactly_and_scores_every_stride_th_window():
    """results/imagined_vs_real.py on real Reach-Specific episodes of the oracle: the recorded actions replayed
    from the seed give back the recorded rewards and slots; a wrong record is refused; one row per
    ``stride``-th window, the recorded actions' real value by hand, and the same numbers for the same seed."""
    from results.actor_variance import real_play
    from results.imagined_vs_real import imagined_vs_real, replay_then_play
    from results.state_diagnosis import play
    from sold_agent import envs

    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)  # context 2, horizon 3, γ 0.96
    env = envs.make_env("SOLD/ReachSpecific-v0")
    try:
        agent.attach_env(env)
        seeds = [9_000_001, 9_000_002]
        episodes = [play(agent, env, "oracle", seed) for seed in seeds]
        episode, frames = episodes[0], len(episodes[0]["slots"])
        real, slots = replay_then_play(
            agent, env, seeds[0], episode["actions"], episode["rewards"], 6, episode["actions"][7:10]
        )
        np.testing.assert_allclose(real, episode["rewards"][7:10], atol=1e-6)
        np.testing.assert_allclose(slots, episode["slots"][7:10], atol=1e-6)
        wrong = episode["rewards"].copy()
        wrong[3] += 0.5
        with pytest.raises(RuntimeError, match="diverged at step 3"):
            replay_then_play(agent, env, seeds[0], episode["actions"], wrong, 6, episode["actions"][7:10])
        first = imagined_vs_real(agent, env, episodes, seeds, stride=5, seed=3)
        again = imagined_vs_real(agent, env, episodes, seeds, stride=5, seed=3)
        own = real_play(agent, env, 2, 9_000_003)  # actor_variance --play: the actor's real episodes
        assert real_play(agent, env, 0, 9_000_003) == {} and 0.0 <= own["real_success"] <= 1.0
        assert own["real_return"] == pytest.approx(
            np.mean([play(agent, env, "policy", 9_000_003 + e)["rewards"].sum() for e in range(2)])
        )
    finally:
        env.close()
    starts = range(0, frames - 5 + 1, 5)
    assert first["reality_windows"] == 2 * len(starts)
    weights = 0.96 ** np.arange(3)
    by_hand = np.mean([(weights * e["rewards"][s + 2 : s + 5]).sum() for e in episodes for s in starts])
    assert first["recorded_real"] == pytest.approx(by_hand, rel=1e-5)
    assert first == again and all(np.isfinite(v) for v in first.values())
    assert 0.0 <= first["share_fooled"] <= 1.0 and first["actor_final_gripper_error_cm"] >= 0.0


def test_imagined_vs_real_scores_the_actor_s_side_on_the_same_frames_as_the_recorded_side(monkeypatch):
    """With an 'actor' that imagines exactly the recorded next actions, both sides of imagined_vs_real must
    agree: the same imagined value, the same real value, and no window where the actor fools the model.
    An off-by-one on the actor's side (its context actions, the frames its reward is read on, the frames it
    is replayed to) breaks the equality."""
    import results.imagined_vs_real as module
    from results.state_diagnosis import play
    from sold_agent import envs
    from sold_agent.behavior.imagination import Rollout

    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)
    c, h, stride = agent.preset.learn.context, agent.preset.learn.horizon, 4
    env = envs.make_env("SOLD/ReachSpecific-v0")
    try:
        agent.attach_env(env)
        seeds = [9_000_011, 9_000_012]
        episodes = [play(agent, env, "random", seed) for seed in seeds]
        calls = iter(episodes)

        def recorded_imagine(dynamics, actor, ctx, acts, horizon, *args, **kwargs):
            episode = next(calls)
            starts = range(0, len(episode["slots"]) - (c + h) + 1, stride)
            own = torch.as_tensor(np.stack([episode["actions"][s + c : s + c + h] for s in starts]))
            predicted = dynamics.rollout(ctx, torch.cat([acts, own], dim=1), steps=horizon, num_context=c)
            zeros = torch.zeros(own.shape[:2])
            return Rollout(torch.cat([ctx, predicted], dim=1), own, zeros, own, None)

        monkeypatch.setattr(module, "imagine", recorded_imagine)
        scores = module.imagined_vs_real(agent, env, episodes, seeds, stride=stride, seed=0)
    finally:
        env.close()
    assert scores["actor_real"] == pytest.approx(scores["recorded_real"], abs=1e-5)
    assert scores["actor_imagined"] == pytest.approx(scores["recorded_imagined"], abs=1e-5)
    assert scores["actor_gap"] == pytest.approx(scores["recorded_imagined"] - scores["recorded_real"], abs=1e-5)
    assert scores["share_fooled"] == 0.0


def test_ending_kinds_classify_and_compare_actions_by_hand():
    """results/ending_kinds.py: each of the seven kinds from distances made by hand (a decoy's ending before
    the drift, 5 and 10 cm as the edges), and the action table's lengths, cosines, bins and first step."""
    from results.ending_kinds import AFTER, KINDS, actions_by_distance, classify

    inf = float("inf")
    cases = {
        "success": ([9.0, 4.9], [inf, inf]),
        "left_to_decoy": ([4.0, 6.0], [8.0, 4.0]),
        "left_drifted": ([4.0, 5.0], [8.0, 9.0]),
        "left_away": ([4.0, 10.0], [8.0, 9.0]),
        "never_decoy": ([9.0, 12.0], [8.0, 2.0]),
        "never_near": ([9.0, 9.9], [8.0, 9.0]),
        "never_away": ([9.0, 30.0], [8.0, 9.0]),
    }
    assert sorted(cases) == sorted(KINDS)
    for kind, (target, decoy) in cases.items():
        assert classify(np.array(target), np.array(decoy)) == kind, kind
    x, y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    steps = [
        (AFTER - 1, 0.5, x, -x),  # before AFTER: left out
        (AFTER, 0.5, 0.1 * x, x),  # 0-1 cm: cosine 1
        (AFTER + 1, 0.7, 0.3 * x, -x),  # 0-1 cm: cosine -1
        (AFTER, 4.0, 0.2 * y, 0.6 * x),  # 3-5 cm: cosine 0
        (AFTER, 50.0, y, y),  # the open last bin
    ]
    rows = actions_by_distance(steps)
    assert [(r["from_cm"], r["to_cm"], r["steps"]) for r in rows] == [(0.0, 1.0, 2), (3.0, 5.0, 1), (10.0, None, 1)]
    assert (rows[0]["actor_length"], rows[0]["oracle_length"], rows[0]["cosine"]) == (0.2, 1.0, 0.0)
    assert (rows[1]["actor_length"], rows[1]["oracle_length"], rows[1]["cosine"]) == (0.2, 0.6, 0.0)
    assert rows[2]["cosine"] == 1.0


def test_handoff_eval_prefixes_by_hand():
    """results/handoff_eval.py: an episode whose prefix covers it all is the oracle's, whoever takes over;
    prefix 0 with random actions is a random episode, the same for the same seed; scores are shares."""
    from results.handoff_eval import handoff_episode, score
    from sold_agent import envs

    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)
    env = envs.make_env("SOLD/ReachSpecific-v0")
    try:
        agent.attach_env(env)
        length = int(env.unwrapped.max_episode_steps)
        oracle = handoff_episode(None, env, 0, "oracle", 9_000_021)
        assert handoff_episode(agent, env, length, "actor", 9_000_021) == oracle
        assert oracle[0] and oracle[2] > 30.0  # the oracle reaches the target (return ~47.6 on Reach)
        random_ = handoff_episode(None, env, 0, "random", 9_000_021)
        assert random_ == handoff_episode(None, env, 0, "random", 9_000_021) and random_[2] < oracle[2] / 2
        row = score(agent, env, "actor", 5, 2, 9_000_022)
    finally:
        env.close()
    assert (row["player"], row["prefix"], row["episodes"]) == ("actor", 5, 2)
    assert 0.0 <= row["success_final"] <= row["success_any"] <= 1.0


def test_actor_variance_arms_leave_the_run_s_agent_as_it_was_and_score_every_few_updates():
    """results/actor_variance.py: each arm trains a copy (the loaded agent is shared by the arms), sets its
    estimator and starts, and scores at update 0, every ``every`` and at the end."""
    from results.actor_variance import run_arm, windows_pool

    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug", "state"), action_dim=4)  # windows of context 2 + horizon 3
    episodes = played_episodes()
    pool = windows_pool(episodes, 5)
    assert pool[0].shape == (2 * 4, 5, 3, FEATURES) and pool[1].shape == (8, 5, 4)
    before = {k: v.clone() for k, v in agent.actor.state_dict().items()}
    rows = run_arm(agent, "reinforce-16", pool, episodes, updates=3, every=2, seed=1)
    assert [r["update"] for r in rows] == [0, 2, 3] and rows[0]["arm"] == "reinforce-16"
    assert all(torch.equal(v, agent.actor.state_dict()[k]) for k, v in before.items())
    assert agent.preset.learn.actor_gradient == "dynamics"
