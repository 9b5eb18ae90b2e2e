"""The measurement behind R11: how often a block leaves Push-Specific's floorless table under random actions,
how far it falls, and what that does to the state slots' one-step changes (the dynamics' regression targets).

    python results/sold_state_push/block_falls.py   # the agent's venv; about a minute on one core

Seeds 9,000,000 on (random actions from the env's own seeded action space), disjoint from training and from
the evaluation seeds 123-222. ``--raw`` turns R11's clamp off, which shows the slots the first Push run saw.
"""

from __future__ import annotations

import sys

import numpy as np

from sold_agent import envs
from sold_agent.world_model import state_slots
from sold_agent.world_model.state_slots import StateSlots

NAMES = ("px", "py", "pz", "vx", "vy", "vz")
DROP_M = 0.05  # a block more than 5 cm below its start has left the table


def main(raw: bool = False, episodes: int = 100, shown: int = 12) -> None:
    if raw:  # the slots before R11: an unbounded box
        state_slots.OBJECT_LOW, state_slots.OBJECT_HIGH = np.full(3, -np.inf), np.full(3, np.inf)
    env = envs.make_env("SOLD/PushSpecific-v0")
    env.action_space.seed(9_000_000)
    builder = StateSlots(*envs.scene_layout(env))
    drops, target_drops, lowest, changes = 0, 0, [], []
    for episode in range(episodes):
        _, info = env.reset(seed=9_000_000 + episode)
        start = envs.scene_entities(info)["objects"][:, 2].copy()
        slots, previous = builder(envs.scene_entities(info), None)
        frames, done = [slots], False
        while not done:
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            slots, previous = builder(envs.scene_entities(info), previous)
            frames.append(slots)
            done = terminated or truncated
        z = envs.scene_entities(info)["objects"][:, 2]
        if (z < start - DROP_M).any():
            drops, target_drops = drops + 1, target_drops + int(z[0] < start[0] - DROP_M)
            lowest.append(float(z.min()))
        if episode < shown:
            changes.append(np.diff(np.stack(frames), axis=0))
    print(f"{drops} / {episodes} random episodes drop a block off the table ({target_drops} the target); lowest z (m):")
    print("  ", np.round(sorted(lowest)[:5], 1))
    steps = np.concatenate(changes)  # (steps, slots, features)
    print(f"mean squared one-step change of the position and velocity features, first {shown} episodes:")
    for slot in range(steps.shape[1]):
        mean_square = (steps[:, slot, 4:10] ** 2).mean(0)
        print(f"  slot {slot}: " + " ".join(f"{n}={v:.4f}" for n, v in zip(NAMES, mean_square, strict=True)))
    env.close()


if __name__ == "__main__":
    main(raw="--raw" in sys.argv[1:])
