"""Where the actor of a state-slot run looks: its attention over the slots on deterministic evaluation episodes.

    python results/actor_attention.py RUN --episodes 4 --out RUN/actor_attention.png

Needs the agent's venv (torch) and a `sold-agent train --autoencoder state` run directory (its
checkpoints/latest.pt). For each frame of each episode, the attention rollout of the actor's Slot Aggregation
Transformer from its [out] token of the last step to every slot of every step in its window is summed over
the window's steps and normalised to 1 over the slots. Slots are the sold-state order: gripper, objects 0..4
(object 0 is the target), padding, the goal where the task has one. Prints one JSON object with the mean share
per slot kind (gripper, target, distractors, padding, goal), also written beside the PNG as .json, and writes
the PNG: per episode, the share of each kind over the episode's steps. Episode seeds: ``--seed`` on (default
123, those of `sold-agent evaluate`); nothing is chosen on them, the numbers describe the policy that was
already trained.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch
from PIL import Image, ImageDraw

from sold_agent import envs
from sold_agent.agent import EpisodeState
from sold_agent.logging.report import attention_rollout
from sold_agent.train.evaluate import load_agent

KINDS = ("gripper", "target", "distractors", "padding", "goal")
COLORS = {"gripper": (60, 60, 60), "target": (220, 40, 40), "distractors": (60, 110, 230), "padding": (200, 200, 200),
          "goal": (40, 170, 60)}  # fmt: skip


def slot_kinds(num_slots: int, num_objects: int, max_objects: int) -> list[str]:
    """The kind of each sold-state slot: gripper, objects (target first), padding, then the goal if any."""
    kinds = ["gripper", "target", *["distractors"] * (num_objects - 1), *["padding"] * (max_objects - num_objects)]
    return kinds + ["goal"] * (num_slots - len(kinds))


@torch.no_grad()
def slot_shares(agent, history: torch.Tensor) -> np.ndarray:
    """history (1, t, N, D) -> the actor's attention share per slot (N,), summed over the window's steps."""
    steps, n = history.shape[1], history.shape[2]
    _, weights = agent.actor.sat(history, need_weights=True)
    rollout = attention_rollout(weights)  # (1, L, L)
    per_step = rollout.shape[-1] // steps
    row = rollout[0, (steps - 1) * per_step + n]  # the last step's [out] token
    share = row.view(steps, per_step)[:, :n].sum(dim=0)
    return (share / share.sum()).cpu().numpy()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=123)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    agent, config = load_agent(args.run)
    if config["learn"]["autoencoder"] != "state":
        raise SystemExit(f"{args.run} is not a state-slot run (--autoencoder state)")
    env = envs.make_env(config["env"])
    agent.attach_env(env)
    max_objects, _ = envs.scene_layout(env)
    window = agent.preset.learn.actor_window
    per_episode, successes, uniform = [], [], []
    try:
        for episode in range(args.episodes):
            obs, info = env.reset(seed=args.seed + episode)
            state = agent.observe(EpisodeState(), obs, True, info)
            kinds = slot_kinds(agent.state_slots.num_slots, int(info["num_objects"]), max_objects)
            uniform.append({k: kinds.count(k) / len(kinds) for k in KINDS})  # the share of an actor that looks evenly
            steps, done = [], False
            while not done:
                history = torch.stack(state.history[-window:] if window > 0 else state.history, dim=1)
                share = slot_shares(agent, history)
                steps.append({k: float(share[[i for i, x in enumerate(kinds) if x == k]].sum()) for k in KINDS})
                obs, _, terminated, truncated, info = env.step(agent.act(state, "eval"))
                done = terminated or truncated
                state = agent.observe(state, obs, False, info)
            per_episode.append(steps)
            successes.append(bool(info["success"]))
    finally:
        env.close()
    mean = {k: float(np.mean([s[k] for steps in per_episode for s in steps])) for k in KINDS}
    even = {k: float(np.mean([u[k] for u in uniform])) for k in KINDS}
    result = {"run": str(args.run), "env_id": config["env"], "episodes": args.episodes, "seeds": [args.seed,
              args.seed + args.episodes - 1], "successes": successes, "mean_share": mean,
              "uniform_share": even}  # fmt: skip
    print(json.dumps(result))
    if args.out:
        args.out.with_suffix(".json").write_text(json.dumps(result) + "\n")
        _picture(per_episode, successes, config["env"], args.out)


def _picture(per_episode: list[list[dict[str, float]]], successes: list[bool], env_id: str, path: Path) -> None:
    width, row, top = 520, 90, 22
    image = Image.new("RGB", (width, top + row * len(per_episode) + 20), (255, 255, 255))
    draw = ImageDraw.Draw(image)
    draw.text((4, 4), f"{env_id}: the actor's attention share per slot kind, per step", fill=(0, 0, 0))
    for e, steps in enumerate(per_episode):
        y0 = top + e * row
        bar = (width - 120) / len(steps)
        for t, share in enumerate(steps):
            y = y0 + row - 20
            for kind in KINDS:
                h = share[kind] * (row - 24)
                draw.rectangle([100 + t * bar, y - h, 100 + (t + 1) * bar - 1, y], fill=COLORS[kind])
                y -= h
        draw.text((4, y0 + 30), f"episode {e}\n{'success' if successes[e] else 'miss'}", fill=(0, 0, 0))
    x = 4
    for kind in KINDS:
        draw.rectangle([x, image.height - 14, x + 10, image.height - 4], fill=COLORS[kind])
        draw.text((x + 14, image.height - 16), kind, fill=(0, 0, 0))
        x += 100
    path.parent.mkdir(parents=True, exist_ok=True)
    image.save(path)


if __name__ == "__main__":
    main()
