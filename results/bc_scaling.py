"""Behaviour cloning of the scripted oracle by the number of its episodes (issue 19, R17/R18)

    python -m results.bc_scaling RUN --sizes 40 160 640 --updates 3000 --every 1000 --episodes 30 \
        --out bc_scaling.json

Does the actor's Slot Aggregation Transformer learn a task's target rule (the reddest sphere, the odd one out)
from the oracle's demonstrations alone, and from how many? RUN is a `sold-agent train --autoencoder state` run:
it gives the task, the preset and the state-slot encoding, nothing else (its actor and replay are not used).
The env's scripted oracle plays max(--sizes) episodes on seeds --data-seed on (default 8,900,000), recorded
with state slots and R17's oracle flags. For each size K a fresh actor (initialised from --seed) is trained
on the first K of them with R18's update (`SOLDAgent.pretrain_actor`: R17's loss alone, Adam at --lr,
batches of --batch windows drawn with a generator seeded from --seed; with --moving-weight W, R19's loss: the
oracle's steps that move the gripper count W times; with --windows oracle, R21's windows, which end at an
oracle step drawn uniformly, or a moving one --draw-weight times as often). Before the first update and every
--every updates it plays --episodes eval-mode episodes from its own start on seeds --seed on (default
8,800,000, as `bc_offline`: disjoint from the data, from training and from the evaluation seeds 123-222).

Prints one JSON row per score and writes them all to OUT.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np
import torch

from results.bc_offline import clone
from results.handoff_eval import score
from results.state_run import load_state_run
from sold_agent import envs
from sold_agent.agent import EpisodeState, SOLDAgent
from sold_agent.behavior.imitation import MOVING, OracleWindows, oracle_window_length
from sold_agent.data.replay import ReplayBuffer
from sold_agent.train.evaluate import EvaluateRun


def oracle_episodes(agent, env, count: int, seed: int) -> list[list[dict]]:
    """COUNT episodes of the env's scripted oracle from reset(seed=seed + e): per step the arguments of
    ReplayBuffer.add (obs, action, reward, is_first, is_last, slots (N, D) float32, oracle)."""
    oracle = envs.scripted_policy(env)
    low, high = env.action_space.low, env.action_space.high
    played = []
    for e in range(count):
        obs, info = env.reset(seed=seed + e)
        oracle.reset()
        state = agent.observe(EpisodeState(), obs, True, info)
        zeros = np.zeros(env.action_space.shape, np.float32)
        steps = [dict(obs=obs, action=zeros, reward=0.0, is_first=True, is_last=False, oracle=False)]
        steps[-1]["slots"] = state.history[-1][0].float().cpu().numpy()
        done = False
        while not done:
            action = np.clip(np.asarray(oracle(info), np.float64), low, high).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            done = terminated or truncated
            state = agent.observe(state, obs, False, info)
            steps.append(dict(obs=obs, action=action, reward=float(reward), is_first=False, is_last=done))
            steps[-1].update(oracle=True, slots=state.history[-1][0].float().cpu().numpy())
        played.append(steps)
    return played


def overlap(a: range, b: range) -> bool:
    """Whether two seed ranges share a seed."""
    return a.start < b.stop and b.start < a.stop


def action_profile(episodes: list[list[dict]], moving: float = MOVING, still: float = 0.05) -> dict:
    """Where the oracle's episodes act: the share of steps whose action moves the gripper (norm of the first
    three action entries >= MOVING) or holds it (< STILL), moving steps per episode, and how many moving
    steps fall at each step index (the reset step not counted)."""
    actions = [np.array([step["action"] for step in steps[1:]]) for steps in episodes]
    norms = [np.linalg.norm(a[:, :3], axis=1) for a in actions]
    flat = np.concatenate(norms)
    per_index = np.zeros(max(len(n) for n in norms), int)
    for n in norms:
        per_index[: len(n)] += n >= moving
    return {
        "episodes": len(episodes),
        "steps": int(flat.size),
        "share_moving": float(np.mean(flat >= moving)),
        "share_still": float(np.mean(flat < still)),
        "moving_steps_per_episode": float(np.sum(flat >= moving) / len(episodes)),
        "moving_steps_by_index": per_index.tolist(),
    }


def filled_replay(episodes: list[list[dict]]) -> ReplayBuffer:
    """A replay holding EPISODES, with slots and oracle flags."""
    first = episodes[0][0]
    replay = ReplayBuffer(
        sum(len(steps) for steps in episodes),
        tuple(first["obs"].shape),
        int(first["action"].shape[0]),
        slot_shape=tuple(first["slots"].shape),
        oracle_flags=True,
    )
    for steps in episodes:
        for step in steps:
            replay.add(**step)
    return replay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--sizes", type=int, nargs="+", default=[40, 160, 640])
    parser.add_argument("--updates", type=int, default=3000)
    parser.add_argument("--every", type=int, default=1000)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--moving-weight", type=float, default=1.0, help="R19: weight of the oracle's moving steps")
    parser.add_argument(
        "--windows", choices=("replay", "oracle"), default="replay",
        help="R21: 'oracle' draws the windows around the oracle's steps (behavior.imitation.OracleWindows)",
    )  # fmt: skip
    parser.add_argument(
        "--draw-weight", type=float, default=1.0,
        help="with --windows oracle: how much likelier a moving step's window is drawn (default 1, as R21 in a run)",
    )  # fmt: skip
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=8_800_000)
    parser.add_argument("--data-seed", type=int, default=8_900_000)
    parser.add_argument("--out", type=Path, default=Path("bc_scaling.json"))
    args = parser.parse_args()
    if min(args.updates, args.every, args.batch, args.episodes, *args.sizes) < 1 or not args.lr > 0:
        raise SystemExit("--sizes, --updates, --every, --batch and --episodes must be >= 1, --lr > 0")
    if not args.moving_weight > 0:
        raise SystemExit("--moving-weight must be > 0")
    if not (math.isfinite(args.draw_weight) and args.draw_weight > 0):
        raise SystemExit("--draw-weight must be finite and > 0")
    if args.draw_weight != 1.0 and args.windows != "oracle":
        raise SystemExit("--draw-weight weighs R21's windows: it needs --windows oracle")
    scoring = range(args.seed, args.seed + args.episodes)
    data = range(args.data_seed, args.data_seed + max(args.sizes))
    if overlap(scoring, data):
        raise SystemExit("the data seeds and the scoring seeds overlap: choose --data-seed apart from --seed")
    protocol = range(EvaluateRun.seed, EvaluateRun.seed + 100)  # `sold-agent evaluate --episodes 100`'s seeds
    if overlap(scoring, protocol) or overlap(data, protocol):
        raise SystemExit(
            f"--seed and --data-seed must stay off the evaluation seeds {protocol.start}-{protocol.stop - 1}"
        )
    agent, config, env = load_state_run(args.run)
    learn = dataclasses.replace(agent.preset.learn, oracle_bc_moving_weight=args.moving_weight)  # R19
    agent.preset = dataclasses.replace(agent.preset, learn=learn)

    def scores() -> dict:
        return score(agent, env, "actor", 0, args.episodes, args.seed)

    start = time.process_time()
    try:
        played = oracle_episodes(agent, env, max(args.sizes), args.data_seed)
        profile = action_profile(played)
        print(json.dumps({"played": len(played), "cpu_s": time.process_time() - start, **profile}), flush=True)
        rows = []
        for size in sorted(args.sizes):
            replay = filled_replay(played[:size])
            torch.manual_seed(args.seed)
            fresh = SOLDAgent(agent.preset, agent.dynamics.action.in_features).actor.state_dict()
            agent.actor.load_state_dict(fresh)
            optimizer = torch.optim.Adam(agent.actor.parameters(), lr=args.lr)
            generator = torch.Generator().manual_seed(args.seed)
            windows = None
            if args.windows == "oracle":  # R21's windows, as a run's R18 draws them (with --draw-weight)
                windows = OracleWindows(replay, oracle_window_length(agent.preset.learn), args.draw_weight)
            rows += clone(agent, replay, args, optimizer, generator, scores, {"oracle_episodes": size}, windows)
    finally:
        env.close()
    summary = {
        "run": str(args.run),
        "env": config["env"],
        "lr": args.lr,
        "batch": args.batch,
        "moving_weight": args.moving_weight,
        "windows": args.windows,
        "draw_weight": args.draw_weight,
        "seed": args.seed,
        "data_seed": args.data_seed,
        "oracle_actions": profile,
        "rows": rows,
    }
    args.out.write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    main()
