"""Where does a sold or sold-state Reach actor end when it fails? Its own episodes, classified (issues 18, 19).

    python -m results.ending_kinds RUN --episodes 100 [--seed 8800000] [--out RUN/ending_kinds.json]

Needs the agent's venv (torch) and a `sold-agent train` run of a Reach task, on state or SAVi slots. Plays the
run's actor (its mean action, as ``sold-agent evaluate`` does) from ``reset(seed=seed + e)``; the default seeds
are disjoint from training and from the evaluation seeds 123-222. Every episode gets one kind, from the
gripper's distance to each sphere at every step (success: within 5 cm of the target at the last step):

- ``success``: on the target at the last step;
- ``left_to_decoy`` / ``left_drifted`` / ``left_away``: within 5 cm of the target at some step, but at the
  last step within 5 cm of another sphere / 5-10 cm from the target / further;
- ``never_decoy`` / ``never_near`` / ``never_away``: never within 5 cm of the target, and at the last step
  within 5 cm of another sphere / 5-10 cm from the target / further.

A ``left_*`` episode is a failure to hold, a ``never_*`` one a failure to choose or to reach. Writes one JSON
with the share of each kind and, per episode, the kind, the first step on the target, the last, and the final
distances to the target and to the nearest other sphere (cm). ``actions_by_distance`` compares, from step
``AFTER`` on (once the oracle has arrived), the actor's mean action with the env's oracle's at the same state,
binned by the gripper's distance to the target: their mean lengths (xyz) and their mean cosine. An actor
that corrects its drift moves towards the target as the oracle would.
"""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np

from results.state_run import load_played_run
from sold_agent import envs
from sold_agent.agent import EpisodeState

NEAR_CM, DRIFT_CM = 5.0, 10.0  # the success radius (sold-envs rewards.is_success), and twice it
AFTER = 3  # the Reach oracle reaches its sphere within its first 2-3 steps
BINS_CM = (0.0, 1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 1e9)
# a failure's kind by whether it touched the target, then by where it ended: a decoy, near the target, further
ENDINGS = {True: ("left_to_decoy", "left_drifted", "left_away"), False: ("never_decoy", "never_near", "never_away")}
KINDS = ("success", *ENDINGS[True], *ENDINGS[False])


def classify(target_cm: np.ndarray, decoy_cm: np.ndarray) -> str:
    """The kind of one episode from the gripper's distance (T,) to the target and (T,) to the nearest other
    sphere (inf where there is none) at each step after reset."""
    if target_cm[-1] < NEAR_CM:
        return "success"
    ending = 0 if decoy_cm[-1] < NEAR_CM else 1 if target_cm[-1] < DRIFT_CM else 2
    return ENDINGS[bool((target_cm < NEAR_CM).any())][ending]


def play(agent, env, oracle, seed: int, steps: list) -> dict[str, object]:
    """One episode of the actor's mean action -> its kind and the distances that gave it; appends
    (step, distance to the target in cm, the actor's action, the oracle's) at every step to ``steps``."""
    obs, info = env.reset(seed=seed)
    oracle.reset()
    state = agent.observe(EpisodeState(), obs, True, info)
    target_cm, decoy_cm, done = [], [], False
    while not done:
        action = agent.act(state, "eval")
        advice = np.clip(np.asarray(oracle(info), np.float64), env.action_space.low, env.action_space.high)
        gap = 100.0 * float(np.linalg.norm(np.asarray(info["object_pos"][0]) - info["grip_pos"]))
        steps.append((len(target_cm), gap, np.asarray(action[:3], np.float64), advice[:3]))
        obs, _, terminated, truncated, info = env.step(action)
        state = agent.observe(state, obs, False, info)
        gaps = 100.0 * np.linalg.norm(np.asarray(info["object_pos"]) - info["grip_pos"], axis=-1)  # (n,)
        target_cm.append(float(gaps[0]))  # the target is object 0
        decoy_cm.append(float(gaps[1:].min()) if len(gaps) > 1 else float("inf"))
        done = terminated or truncated
    target, decoy = np.asarray(target_cm), np.asarray(decoy_cm)
    on = np.flatnonzero(target < NEAR_CM)
    if bool(info.get("success", False)) != bool(target[-1] < NEAR_CM):
        raise RuntimeError(f"seed {seed}: the env's success disagrees with the {NEAR_CM} cm radius")
    return {
        "seed": seed,
        "kind": classify(target, decoy),
        "first_on_target": int(on[0]) if on.size else None,
        "last_on_target": int(on[-1]) if on.size else None,
        "final_target_cm": round(float(target[-1]), 2),
        "final_decoy_cm": round(float(decoy[-1]), 2) if np.isfinite(decoy[-1]) else None,
    }


def actions_by_distance(steps: list) -> list[dict[str, float]]:
    """The actor's and the oracle's actions (xyz) from step AFTER on, binned by distance to the target."""
    rows = []
    for low, high in itertools.pairwise(BINS_CM):
        chosen = [s for s in steps if s[0] >= AFTER and low <= s[1] < high]
        if not chosen:
            continue
        actor, oracle = (np.stack([s[k] for s in chosen]) for k in (2, 3))  # (n, 3) each
        lengths = np.linalg.norm(actor, axis=1), np.linalg.norm(oracle, axis=1)
        cosine = (actor * oracle).sum(1) / np.maximum(lengths[0] * lengths[1], 1e-9)
        rows.append(
            {
                "from_cm": low,
                "to_cm": high if high < 1e9 else None,
                "steps": len(chosen),
                "actor_length": round(float(lengths[0].mean()), 3),
                "oracle_length": round(float(lengths[1].mean()), 3),
                "cosine": round(float(cosine.mean()), 3),
            }
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=8_800_000)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    if args.episodes < 1:
        raise SystemExit("--episodes must be >= 1")
    if args.seed <= 222 and args.seed + args.episodes > 123:
        raise SystemExit("--seed overlaps the evaluation seeds 123-222")
    agent, config, env = load_played_run(args.run)
    try:
        if not config["env"].startswith("SOLD/Reach"):
            raise SystemExit(f"{args.run} is on {config['env']}, not a Reach task")
        oracle, steps = envs.scripted_policy(env), []
        episodes = [play(agent, env, oracle, args.seed + e, steps) for e in range(args.episodes)]
    finally:
        env.close()
    kinds = [e["kind"] for e in episodes]
    out = {
        "run": str(args.run),
        "env": config["env"],
        "step": config["step"],
        "seed": args.seed,
        "episodes": args.episodes,
        "share": {k: kinds.count(k) / args.episodes for k in KINDS},
        "actions_by_distance": actions_by_distance(steps),
        "per_episode": episodes,
    }
    path = args.out or args.run / "ending_kinds.json"
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out["share"]))
    for row in out["actions_by_distance"]:
        print(json.dumps(row))


if __name__ == "__main__":
    main()
