"""How well does a sold(-state) actor finish what the oracle started? Hand-off episodes in eval mode (issue 19).

    python -m results.handoff_eval RUN [RUN ...] --prefixes 0 10 20 25 --episodes 20 --out handoff.json

Needs the agent's venv (torch) and `sold-agent train` runs of one task, on any slots (their
checkpoints/latest.pt). Each episode starts with the env's scripted oracle for ``prefix`` steps and is then
played by the run's actor (its mean action, as ``sold-agent evaluate`` does); the same seeds for every run and
prefix (``--seed`` on, default 8,600,000: disjoint from training and from the evaluation seeds 123-222). Two
reference players take over at the same states: uniform random actions, and the oracle itself (whose
episodes do not depend on the prefix, so it is scored once, as prefix 0). Prefix 0 is the actor's own
episode. R16's hand-off episodes are of this kind, so this tells apart learning to push (the actor finishes
from the oracle's states) from learning to reach (prefix 0).

Prints one JSON row per (player, prefix) and writes them all to OUT.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from results.state_run import load_played_run
from sold_agent import envs
from sold_agent.agent import EpisodeState


def handoff_episode(agent, env, prefix: int, player: str, seed: int) -> tuple[bool, bool, float]:
    """One episode from ``reset(seed=seed)``: the oracle's first ``prefix`` actions, then ``player``'s
    ('actor': the agent's mean action; 'random': uniform from a generator seeded with ``seed``; 'oracle')
    -> (success at the final step, success at any step, return)."""
    oracle = envs.scripted_policy(env)
    obs, info = env.reset(seed=seed)
    oracle.reset()
    rng = np.random.default_rng(seed)
    state = agent.observe(EpisodeState(), obs, True, info) if agent is not None else None
    low, high = env.action_space.low, env.action_space.high
    done, step, ret, any_success = False, 0, 0.0, False
    while not done:
        advice = np.clip(np.asarray(oracle(info), np.float64), low, high).astype(np.float32)
        if step < prefix or player == "oracle":
            action = advice
        elif player == "random":
            action = rng.uniform(low, high).astype(np.float32)
        else:
            action = agent.act(state, "eval")
        obs, reward, terminated, truncated, info = env.step(action)
        if state is not None:
            state = agent.observe(state, obs, False, info)
        ret += float(reward)
        any_success = any_success or bool(info.get("success", False))
        done, step = terminated or truncated, step + 1
    return bool(info.get("success", False)), any_success, ret


def score(agent, env, player: str, prefix: int, episodes: int, seed: int) -> dict[str, object]:
    played = [handoff_episode(agent, env, prefix, player, seed + e) for e in range(episodes)]
    final, anywhere, returns = (np.asarray(column) for column in zip(*played, strict=True))
    return {
        "player": player,
        "prefix": prefix,
        "episodes": episodes,
        "success_final": float(final.mean()),
        "success_any": float(anywhere.mean()),
        "return": float(returns.mean()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--prefixes", type=int, nargs="+", default=[0, 10, 20, 25])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=8_600_000)
    parser.add_argument("--out", type=Path, default=Path("handoff.json"))
    args = parser.parse_args()
    if args.episodes < 1 or min(args.prefixes) < 0:
        raise SystemExit("--episodes must be >= 1 and every prefix >= 0")
    rows, env_id = [], None
    for run in args.runs:
        agent, config, env = load_played_run(run)
        try:
            if env_id is not None and config["env"] != env_id:
                raise SystemExit(f"{run} is on {config['env']}, the others on {env_id}")
            env_id = config["env"]
            for prefix in args.prefixes:
                rows.append(
                    {
                        "run": str(run),
                        "step": config["step"],
                        **score(agent, env, "actor", prefix, args.episodes, args.seed),
                    }
                )
                print(json.dumps(rows[-1]), flush=True)
        finally:
            env.close()
    env = envs.make_env(env_id)
    try:
        for prefix in args.prefixes:
            rows.append({"run": None, **score(None, env, "random", prefix, args.episodes, args.seed)})
            print(json.dumps(rows[-1]), flush=True)
        # the oracle's episodes are the same whatever the prefix: played once, as prefix 0
        rows.append({"run": None, **score(None, env, "oracle", 0, args.episodes, args.seed)})
        print(json.dumps(rows[-1]), flush=True)
    finally:
        env.close()
    args.out.write_text(json.dumps({"env": env_id, "seed": args.seed, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
