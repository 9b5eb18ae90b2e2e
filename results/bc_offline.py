"""Behaviour cloning alone on a run's oracle steps: how far does imitating them get? (issue 19, R17)

    python -m results.bc_offline RUN --updates 3000 --every 1000 --episodes 30 --out bc_offline.json

Needs the agent's venv (torch) and a `sold-agent train --autoencoder state --oracle-bc-weight W` run: its
checkpoints/latest.pt holds the replay with R17's oracle flags. The run's actor (``--fresh``: a newly
initialised one, from ``--seed``) is trained on replay windows with R17's loss alone: the squared error of its
mean against the oracle's recorded actions at the oracle's steps. There is no return term and no world-model
update (``SOLDAgent.pretrain_actor``, R18's update); Adam at ``--lr``, the run's actor clip, batches of
``--batch`` windows of the run's length, drawn with a generator seeded with ``--seed``. Before the first
update and every ``--every`` updates the actor plays ``--episodes`` eval-mode episodes from their own start
and as many after 5 oracle steps (``handoff_eval``), on seeds ``--seed`` on (default 8,800,000: disjoint from
training and from the evaluation seeds 123-222). It tells whether the oracle's steps in the replay are enough
to teach the approach to the block, apart from what the return term does to it.

Prints one JSON row per score and writes them all to OUT.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from results.handoff_eval import handoff_episode
from results.state_run import load_state_run
from sold_agent.agent import SOLDAgent
from sold_agent.behavior.imitation import OracleWindows
from sold_agent.data.replay import ReplayBuffer
from sold_agent.train.checkpoint import load_checkpoint


def run_replay(run: Path) -> ReplayBuffer:
    """The replay of RUN's last checkpoint, oracle flags included; exits for a run without them."""
    state = load_checkpoint(run / "checkpoints" / "latest.pt")["replay"]
    arrays = state["arrays"]
    if "oracle" not in arrays:
        raise SystemExit(f"{run}'s replay has no oracle flags: it was not trained with --oracle-bc-weight (R17)")
    replay = ReplayBuffer(
        int(state["capacity"]),
        tuple(arrays["obs"].shape[1:]),
        int(arrays["action"].shape[1]),
        slot_shape=tuple(arrays["slots"].shape[1:]),
        oracle_flags=True,
    )
    replay.load_state_dict(state)
    return replay


def play(agent, env, episodes: int, seed: int) -> dict[str, float]:
    """Eval-mode success (final step) and return from the own start and after 5 oracle steps."""
    row = {}
    for prefix in (0, 5):
        played = [handoff_episode(agent, env, prefix, "actor", seed + e) for e in range(episodes)]
        row[f"prefix{prefix}_success"] = float(np.mean([p[0] for p in played]))
        row[f"prefix{prefix}_return"] = float(np.mean([p[2] for p in played]))
    return row


def clone(
    agent: SOLDAgent,
    replay: ReplayBuffer,
    args: argparse.Namespace,
    optimizer: torch.optim.Optimizer,
    generator: torch.Generator,
    scores: Callable[[], dict],
    label: dict | None = None,
    windows: OracleWindows | None = None,
) -> list[dict]:
    """``args.updates`` of R18's update (R17's loss alone, the actor's clip) on windows of ``args.batch`` from
    REPLAY (or from ``windows``, R21's); before the first and every ``args.every``
    updates one printed row: ``label``'s entries, the updates, the mean imitation error since the last row
    (over the batches that hold oracle steps), the CPU seconds since the first row began (the scoring
    included) and ``scores()``'s entries (the actor in eval mode)."""
    rows, losses, start = [], [], time.process_time()
    learn = agent.preset.learn
    for update in range(args.updates + 1):
        if update % args.every == 0:
            agent.eval()
            row = {
                **(label or {}),
                "updates": update,
                "bc_loss": float(np.mean(losses)) if losses else None,
                "cpu_s": time.process_time() - start,
                **scores(),
            }
            rows.append(row)
            print(json.dumps(row), flush=True)
            losses = []
        if update == args.updates:
            break
        if windows is None:
            window = replay.sample(args.batch, learn.seq_len, generator)
        else:
            window = windows.sample(args.batch, generator)
        loss = agent.pretrain_actor(window, optimizer)
        if window.oracle[:, 1:].any():
            losses.append(loss)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--updates", type=int, default=3000)
    parser.add_argument("--every", type=int, default=1000)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--fresh", action="store_true", help="a newly initialised actor, not the run's")
    parser.add_argument("--seed", type=int, default=8_800_000)
    parser.add_argument("--out", type=Path, default=Path("bc_offline.json"))
    args = parser.parse_args()
    if min(args.updates, args.every, args.batch, args.episodes) < 1 or not args.lr > 0:
        raise SystemExit("--updates, --every, --batch and --episodes must be >= 1, --lr > 0")
    agent, config, env = load_state_run(args.run)
    replay = run_replay(args.run)
    if args.fresh:
        torch.manual_seed(args.seed)
        agent.actor.load_state_dict(SOLDAgent(agent.preset, agent.dynamics.action.in_features).actor.state_dict())
    optimizer = torch.optim.Adam(agent.actor.parameters(), lr=args.lr)
    generator = torch.Generator().manual_seed(args.seed)
    try:
        rows = clone(agent, replay, args, optimizer, generator, lambda: play(agent, env, args.episodes, args.seed))
    finally:
        env.close()
    summary = {
        "run": str(args.run),
        "step": config["step"],
        "fresh": args.fresh,
        "lr": args.lr,
        "batch": args.batch,
        "seed": args.seed,
        "oracle_steps": int(replay.arrays["oracle"].sum()),  # unused rows are zeros
        "replay_steps": replay.size,
        "rows": rows,
    }
    args.out.write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    main()
