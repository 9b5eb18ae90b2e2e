"""Episode-aware replay buffer (agent.md §11.2): a numpy ring of steps in the layout of agent.md §1.

Steps accumulate per episode and enter the ring when the episode ends, so incomplete episodes are never
sampled. When the ring is full, whole oldest episodes are evicted; an episode may wrap around the end.
``sample`` picks episodes uniformly (among those with at least T steps) and a window start uniformly in
[0, len − T], the last window included; windows never cross episode boundaries.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch


@dataclass
class Window:
    """A sampled batch of windows. obs uint8 (B, T, H, W, 3); action (B, T, A); reward (B, T); flags (B, T)."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    is_first: np.ndarray
    is_last: np.ndarray
    slots: np.ndarray | None = None  # float32 (B, T, N, D): the slots seen while acting (slot cache, R2)
    oracle: np.ndarray | None = None  # bool (B, T): the step's action was the env's oracle's (R17)
    advice: np.ndarray | None = None  # float32 (B, T, A): the oracle's action for the step's state (R23)


class ReplayBuffer:
    FIELDS = ("obs", "action", "reward", "is_first", "is_last")

    def __init__(
        self,
        capacity: int,
        obs_shape: tuple[int, ...],
        action_dim: int,
        directory: Path | None = None,
        slot_shape: tuple[int, int] | None = None,
        oracle_flags: bool = False,
        advice: bool = False,
    ) -> None:
        """With ``directory`` the observations live in a disk-backed memmap (``obs.npy``) instead of RAM:
        12,288 B per 64×64 step, 15.4 GB at the paper's capacity. Checkpoints still copy the occupied steps.
        With ``slot_shape`` (N, D) every step also stores its slots (the slot cache, R2); with
        ``oracle_flags`` whether its action was the env's oracle's (R17); with ``advice`` the action the oracle
        would have taken there, whoever acted (R23; zeros at a reset)."""
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self.capacity = capacity
        self.fields = (
            self.FIELDS
            + (("slots",) if slot_shape is not None else ())
            + (("oracle",) if oracle_flags else ())
            + (("advice",) if advice else ())
        )
        if directory is not None:
            Path(directory).mkdir(parents=True, exist_ok=True)
            obs = np.lib.format.open_memmap(
                Path(directory) / "obs.npy", mode="w+", dtype=np.uint8, shape=(capacity, *obs_shape)
            )
        else:
            obs = np.zeros((capacity, *obs_shape), np.uint8)
        self.arrays = {
            "obs": obs,
            "action": np.zeros((capacity, action_dim), np.float32),
            "reward": np.zeros(capacity, np.float32),
            "is_first": np.zeros(capacity, bool),
            "is_last": np.zeros(capacity, bool),
        }
        if slot_shape is not None:
            self.arrays["slots"] = np.zeros((capacity, *slot_shape), np.float32)
        if oracle_flags:
            self.arrays["oracle"] = np.zeros(capacity, bool)
        if advice:
            self.arrays["advice"] = np.zeros((capacity, action_dim), np.float32)
        self.episodes: deque[tuple[int, int]] = deque()  # (start index in the ring, length), oldest first
        self.next = 0  # where the next episode starts
        self.size = 0  # steps held by complete episodes
        self.pending: list[dict[str, np.ndarray]] = []

    def add(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: float,
        is_first: bool,
        is_last: bool,
        slots: np.ndarray | None = None,
        oracle: bool | None = None,
        advice: np.ndarray | None = None,
    ) -> None:
        """One step (agent.md §1): at is_first the action and reward are the unused zeros of the reset step.
        ``slots`` (N, D) is required exactly when the buffer stores slots, ``oracle`` exactly when it stores
        the oracle flags, ``advice`` (A,) exactly when it stores the oracle's answers."""
        if (slots is None) == ("slots" in self.arrays):
            raise ValueError("slots must be given exactly when the buffer was made with slot_shape")
        if (oracle is None) == ("oracle" in self.arrays):
            raise ValueError("oracle must be given exactly when the buffer was made with oracle_flags")
        if (advice is None) == ("advice" in self.arrays):
            raise ValueError("advice must be given exactly when the buffer was made with advice")
        if is_first and self.pending:
            raise ValueError("a new episode started before the previous one ended (is_last was never set)")
        if not is_first and not self.pending:
            raise ValueError("the first step of an episode must have is_first=True")
        step = {"obs": obs, "action": action, "reward": reward, "is_first": is_first, "is_last": is_last}
        if slots is not None:
            step["slots"] = slots
        if oracle is not None:
            step["oracle"] = bool(oracle)
        if advice is not None:
            step["advice"] = advice
        self.pending.append(step)
        if is_last:
            self._store(self.pending)
            self.pending = []

    def _store(self, steps: list[dict]) -> None:
        length = len(steps)
        if length > self.capacity:
            raise ValueError(f"an episode of {length} steps does not fit a buffer of {self.capacity}")
        while self.size + length > self.capacity:
            _, evicted = self.episodes.popleft()
            self.size -= evicted
        index = (self.next + np.arange(length)) % self.capacity
        for name in self.fields:
            self.arrays[name][index] = np.stack([np.asarray(s[name]) for s in steps])
        self.episodes.append((self.next, length))
        self.next = (self.next + length) % self.capacity
        self.size += length

    @property
    def num_episodes(self) -> int:
        return len(self.episodes)

    def can_sample(self, length: int) -> bool:
        return any(n >= length for _, n in self.episodes)

    def sample(self, batch: int, length: int, generator: torch.Generator) -> Window:
        eligible = [(s, n) for s, n in self.episodes if n >= length]
        if not eligible:
            raise ValueError(f"no stored episode has {length} steps yet")
        picks = torch.randint(len(eligible), (batch,), generator=generator).tolist()
        rows = []
        for pick in picks:
            start, n = eligible[pick]
            offset = int(torch.randint(n - length + 1, (1,), generator=generator))
            rows.append((start + offset + np.arange(length)) % self.capacity)
        return self.window(np.stack(rows))

    def window(self, index: np.ndarray) -> Window:
        """The steps at ring indices ``index`` (B, T), as a Window; the caller keeps each row inside one
        stored episode."""
        return Window(**{name: self.arrays[name][index] for name in self.fields})

    def state_dict(self) -> dict:
        """Everything needed to restore the buffer exactly (the pending episode included), as tensors and
        plain types so that a checkpoint loads with ``weights_only=True``. Only occupied steps are stored."""
        used = np.zeros(self.capacity, bool)
        for start, n in self.episodes:
            used[(start + np.arange(n)) % self.capacity] = True
        pending = (
            {name: torch.from_numpy(np.stack([np.asarray(s[name]) for s in self.pending])) for name in self.fields}
            if self.pending
            else {}
        )
        return {
            "capacity": self.capacity,
            "episodes": [list(e) for e in self.episodes],
            "next": self.next,
            "size": self.size,
            "used": torch.from_numpy(used),
            "arrays": {name: torch.from_numpy(array[used]) for name, array in self.arrays.items()},
            "pending": pending,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore a buffer saved by ``state_dict``. Another capacity is fine (a resumed run given more
        --steps) as long as the held steps fit: the stored episodes are then laid out again from index 0,
        oldest first, so sampling sees the same episodes in the same order."""
        if set(state["arrays"]) != set(self.arrays):
            raise ValueError(f"a buffer with fields {sorted(state['arrays'])} cannot load into {sorted(self.arrays)}")
        if int(state["size"]) > self.capacity:
            raise ValueError(
                f"a buffer holding {state['size']} steps (capacity {state['capacity']}) cannot load into "
                f"one of capacity {self.capacity}"
            )
        used = state["used"].numpy()
        episodes = [(int(s), int(n)) for s, n in state["episodes"]]
        for array in self.arrays.values():
            array[:] = 0
        if state["capacity"] == self.capacity:
            for name, array in self.arrays.items():
                array[used] = state["arrays"][name].numpy()
            self.episodes = deque(episodes)
            self.next, self.size = int(state["next"]), int(state["size"])
        else:
            # position of each ring index among the saved (used) steps, which are stored in index order
            position = np.cumsum(used) - 1
            self.episodes, self.next, self.size = deque(), 0, 0
            for start, n in episodes:
                rows = position[(start + np.arange(n)) % state["capacity"]]
                self._store([{name: state["arrays"][name][i].numpy() for name in self.fields} for i in rows])
        pending = state["pending"]
        count = len(pending["obs"]) if pending else 0
        self.pending = [{name: pending[name][i].numpy() for name in self.fields} for i in range(count)]
        for step in self.pending:
            for name in ("reward", "is_first", "is_last", "oracle"):
                if name in step:
                    step[name] = step[name].item()
