"""Does a state run's reward model tell the target from the other spheres? (issue 19, Reach family)

``python -m results.decoy_reward RUN --episodes 20`` plays, on seeds disjoint from training and from the
evaluation seeds (default 7,200,000 on), the env's Reach oracle once towards the true target and once towards
each other sphere (a *decoy*: the same straight-line policy with the decoy's position in place of the
target's). At every frame it compares the run's reward model (``agent.reward`` on the real state slots) with
the true reward, binned by the gripper's distance to the sphere it was sent to. If the model predicts the
on-target peak at a decoy too, imagination pulls the actor to whichever sphere is nearest, whatever the
cloning says.

Writes one JSON (``--out``, default RUN/decoy_reward.json) and prints it.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from results.state_run import load_state_run
from sold_agent.agent import EpisodeState
from sold_envs.policies.scripted import MOVE_GAIN

EDGES_CM = (0.0, 3.0, 6.0, 10.0, 15.0, 1e9)


def play_to(agent, env, seed: int, sphere: int) -> dict[str, np.ndarray]:
    """One episode with the gripper driven straight at object ``sphere`` -> its state slots (1, T, N, D), and
    the predicted (T-1,) and true (T-1,) rewards and the gripper-to-sphere distance in cm (T-1,) at each frame
    after the first."""
    obs, info = env.reset(seed=seed)
    state = agent.observe(EpisodeState(), obs, True, info)
    rewards, distance, done = [], [], False
    while not done:
        action = np.zeros(env.action_space.shape[0], np.float32)
        # ReachPolicy's move, towards the chosen sphere
        action[:3] = np.clip(MOVE_GAIN * (info["object_pos"][sphere] - info["grip_pos"]), -1.0, 1.0)
        obs, reward, terminated, truncated, info = env.step(action)
        state = agent.observe(state, obs, False, info)
        rewards.append(float(reward))
        distance.append(100.0 * float(np.linalg.norm(info["grip_pos"] - info["object_pos"][sphere])))
        done = terminated or truncated
    slots = torch.cat(state.history, dim=0)[None].to(agent.device)  # (1, T, N, D)
    episode = {"slots": slots, "true": np.asarray(rewards), "distance_cm": np.asarray(distance)}
    return {**episode, "predicted": predicted(agent, episode)}


@torch.no_grad()
def predicted(agent, episode: dict) -> np.ndarray:
    """The reward model's mean (T-1,) at each frame after the first of an episode of ``play_to``."""
    return agent.reward(episode["slots"]).mean[0, 1:, 0].cpu().numpy()


def near_mean(episodes: list[dict], key: str = "predicted", within_cm: float = 3.0) -> float | None:
    """The mean of ``key`` over the frames within ``within_cm`` of the sphere played to (None: no frame)."""
    values = [e[key][e["distance_cm"] < within_cm] for e in episodes]
    values = np.concatenate(values) if values else np.zeros(0)
    return float(values.mean()) if values.size else None


def binned(episodes: list[dict[str, np.ndarray]]) -> list[dict[str, float | int | None]]:
    """Mean true and predicted reward per gripper-to-sphere distance bin."""
    p, t, d = (np.concatenate([e[k] for e in episodes]) for k in ("predicted", "true", "distance_cm"))
    rows = []
    for lo, hi in itertools.pairwise(EDGES_CM):
        inside = (d >= lo) & (d < hi)
        if inside.any():
            rows.append({"from_cm": lo, "to_cm": hi if hi < 1e9 else None, "frames": int(inside.sum()),
                         "true": float(t[inside].mean()), "predicted": float(p[inside].mean())})  # fmt: skip
    return rows


def check_seeds(seed: int, scenes: int) -> None:
    """Exit where seeds seed .. seed + scenes - 1 overlap the evaluation seeds 123-222."""
    if seed <= 222 and seed + scenes - 1 >= 123:
        raise SystemExit("--seed: seeds 123-222 are the evaluation seeds; choose another range")


def play_scenes(agent, env, seed: int, scenes: int) -> tuple[list[dict], list[dict]]:
    """Scenes ``seed`` .. ``seed + scenes - 1``, each played to its target and to each other sphere ->
    (the target episodes, the decoy episodes) of ``play_to``. Exits for a task without spheres."""
    target, decoy = [], []
    for e in range(scenes):
        _, info = env.reset(seed=seed + e)
        if "object_pos" not in info or "target_index" not in info:
            raise SystemExit(f"{env.spec.id if env.spec else env} has no spheres to send the gripper to")
        index, count = int(info["target_index"]), int(info["num_objects"])
        for sphere in range(count):
            episode = {**play_to(agent, env, seed + e, sphere), "scene": seed + e}
            (target if sphere == index else decoy).append(episode)
    return target, decoy


def load_and_play(run: Path, seed: int, scenes: int) -> tuple[Any, dict[str, Any], list[dict], list[dict]]:
    """RUN's agent and config, and ``play_scenes`` on its task (the seeds checked first, the env closed after)."""
    check_seeds(seed, scenes)
    agent, config, env = load_state_run(run)
    try:
        target, decoy = play_scenes(agent, env, seed, scenes)
    finally:
        env.close()
    return agent, config, target, decoy


@torch.no_grad()
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=20, help="scenes; each is played once per sphere")
    parser.add_argument("--seed", type=int, default=7_200_000)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    _, config, target, decoy = load_and_play(args.run, args.seed, args.episodes)
    result = {
        "run": str(args.run),
        "env": config["env"],
        "step": config["step"],
        "scenes": args.episodes,
        "seeds_from": args.seed,
        "target": {"episodes": len(target), "by_distance_cm": binned(target)},
        "decoy": {"episodes": len(decoy), "by_distance_cm": binned(decoy)},
        "predicted_within_3cm": {"target": near_mean(target), "decoy": near_mean(decoy)},
    }
    out = args.out or args.run / "decoy_reward.json"
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
