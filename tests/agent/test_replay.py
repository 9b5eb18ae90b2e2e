"""Replay buffer invariants (agent.md §11.2)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sold_agent.data.replay import ReplayBuffer


def add_episode(buffer: ReplayBuffer, episode: int, length: int) -> None:
    """Steps whose obs and reward encode (episode, step), so that windows can be checked."""
    for i in range(length):
        obs = np.full((2, 2, 3), episode, np.uint8)
        buffer.add(obs, np.full(1, i, np.float32), float(100 * episode + i), i == 0, i == length - 1)


def test_windows_stay_inside_one_episode_and_include_the_last():
    buffer = ReplayBuffer(capacity=40, obs_shape=(2, 2, 3), action_dim=1)
    for e, n in enumerate([6, 3, 8, 6]):
        add_episode(buffer, e, n)
    gen = torch.Generator().manual_seed(0)
    window = buffer.sample(2000, 5, gen)
    episodes = window.obs[:, :, 0, 0, 0]
    assert np.all(episodes == episodes[:, :1])  # one episode per window
    assert 1 not in set(episodes[:, 0].tolist())  # the 3-step episode is too short
    steps = window.action[:, :, 0]
    assert np.all(np.diff(steps, axis=1) == 1)  # consecutive steps
    starts = {(int(e), int(s)) for e, s in zip(episodes[:, 0], steps[:, 0], strict=True)}
    assert starts == {(0, 0), (0, 1), (2, 0), (2, 1), (2, 2), (2, 3), (3, 0), (3, 1)}  # last windows included
    counts = np.bincount(episodes[:, 0], minlength=4)
    assert all(abs(counts[e] / 2000 - 1 / 3) < 0.05 for e in (0, 2, 3))  # uniform over episodes, not steps
    assert window.is_first[episodes[:, 0] == 0][:, 0].any() and window.is_last.any()


def test_incomplete_episodes_are_not_sampled_and_eviction_is_fifo_with_wraparound():
    buffer = ReplayBuffer(capacity=10, obs_shape=(2, 2, 3), action_dim=1)
    add_episode(buffer, 1, 4)
    add_episode(buffer, 2, 4)
    for i in range(3):  # episode 3 still running
        buffer.add(np.full((2, 2, 3), 3, np.uint8), np.zeros(1, np.float32), 0.0, i == 0, False)
    gen = torch.Generator().manual_seed(0)
    assert 3 not in set(buffer.sample(200, 2, gen).obs[:, 0, 0, 0, 0].tolist())
    buffer.add(np.full((2, 2, 3), 3, np.uint8), np.zeros(1, np.float32), 0.0, False, True)  # ends: 4 steps
    assert [n for _, n in buffer.episodes] == [4, 4] and buffer.size == 8  # episode 1 evicted
    seen = set(buffer.sample(500, 4, gen).obs[:, 0, 0, 0, 0].tolist())
    assert seen == {2, 3}
    window = buffer.sample(50, 4, gen)
    for row in range(50):  # the wrapped episode 3 comes back whole and in order
        if window.obs[row, 0, 0, 0, 0] == 3:
            assert window.is_first[row].tolist() == [True, False, False, False]
            assert window.is_last[row].tolist() == [False, False, False, True]


@pytest.mark.parametrize("on_disk", [False, True])
def test_state_dict_round_trip_gives_the_same_next_batch(on_disk, tmp_path):
    buffer = ReplayBuffer(capacity=12, obs_shape=(2, 2, 3), action_dim=1, directory=tmp_path if on_disk else None)
    assert isinstance(buffer.arrays["obs"], np.memmap) == on_disk
    for e in range(4):
        add_episode(buffer, e, 5)
    buffer.add(np.zeros((2, 2, 3), np.uint8), np.zeros(1, np.float32), 0.0, True, False)
    copy = ReplayBuffer(capacity=12, obs_shape=(2, 2, 3), action_dim=1)
    copy.load_state_dict(buffer.state_dict())
    a = buffer.sample(16, 4, torch.Generator().manual_seed(3))
    b = copy.sample(16, 4, torch.Generator().manual_seed(3))
    for name in ("obs", "action", "reward", "is_first", "is_last"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert len(copy.pending) == 1


def test_bad_sequences_are_refused():
    buffer = ReplayBuffer(capacity=4, obs_shape=(2, 2, 3), action_dim=1)
    with pytest.raises(ValueError, match="is_first=True"):
        buffer.add(np.zeros((2, 2, 3), np.uint8), np.zeros(1, np.float32), 0.0, False, False)
    with pytest.raises(ValueError, match="does not fit"):
        add_episode(buffer, 0, 5)
    with pytest.raises(ValueError, match="no stored episode"):
        ReplayBuffer(4, (2, 2, 3), 1).sample(1, 2, torch.Generator())


def test_oracle_flags_are_stored_sampled_restored_and_required_exactly_when_kept():
    """R17: a buffer made with oracle_flags keeps one bool per step (the action was the oracle's), samples it
    with the window, and a checkpoint round trip keeps it, a pending episode's flags included (into a
    buffer of another capacity too); a buffer without flags refuses one, and one with flags needs it."""
    buffer = ReplayBuffer(capacity=20, obs_shape=(2, 2, 3), action_dim=1, oracle_flags=True)
    obs = np.zeros((2, 2, 3), np.uint8)
    with pytest.raises(ValueError, match="oracle must be given exactly"):
        buffer.add(obs, np.zeros(1, np.float32), 0.0, True, False)
    with pytest.raises(ValueError, match="oracle must be given exactly"):
        ReplayBuffer(4, (2, 2, 3), 1).add(obs, np.zeros(1, np.float32), 0.0, True, False, oracle=False)
    for e in range(3):  # step i of episode e is the oracle's when (e + i) is odd; the action encodes i
        for i in range(5):
            buffer.add(obs, np.full(1, i, np.float32), float(e), i == 0, i == 4, oracle=(e + i) % 2 == 1)
    buffer.add(obs, np.zeros(1, np.float32), 7.0, True, False, oracle=True)  # a pending episode
    window = buffer.sample(64, 4, torch.Generator().manual_seed(0))
    expected = (window.reward.astype(int) + window.action[:, :, 0].astype(int)) % 2 == 1
    assert window.oracle.dtype == bool and np.array_equal(window.oracle, expected)
    for capacity in (20, 30):
        copy = ReplayBuffer(capacity=capacity, obs_shape=(2, 2, 3), action_dim=1, oracle_flags=True)
        copy.load_state_dict(buffer.state_dict())
        again = copy.sample(64, 4, torch.Generator().manual_seed(0))
        assert np.array_equal(again.oracle, window.oracle) and copy.pending[0]["oracle"] is True
    with pytest.raises(ValueError, match="cannot load"):
        ReplayBuffer(20, (2, 2, 3), 1).load_state_dict(buffer.state_dict())
    assert ReplayBuffer(4, (2, 2, 3), 1).fields == ReplayBuffer.FIELDS  # no flags unless asked (R17 off)
