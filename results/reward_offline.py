"""Can a state run's reward model learn to tell the target from the decoys with more updates? (issue 19)

    python -m results.reward_offline RUN --updates 3000 --every 500 --scenes 20 --out reward_offline.json

Needs the agent's venv and a ``sold-agent train --autoencoder state`` run with R17's oracle flags (its
checkpoints/latest.pt holds the replay). The reward model of the run (``--fresh``: a newly initialised one,
from ``--seed``, with a new optimiser) is trained alone on the run's replay with the run's own reward step
(``SOLDAgent._train_reward``: its loss, optimiser, learning rate or ``--lr``, and clip), on batches of
``--batch`` windows (default: the run's batch size) of the run's length, drawn with a generator seeded with
``--seed``. Nothing else changes. Before the first update and every ``--every`` updates it is scored on
``decoy_reward.py``'s scenes (``--scenes`` of them from ``--seed-scenes`` on, played once before training):
its mean prediction within 3 cm of the target and of the decoys, and the share of scenes whose on-target
prediction beats every decoy's. If more updates on the same replay make it tell them apart, the run lacked
updates; if not, the replay or the model is what lacks.

Prints one JSON row per score and writes them all to OUT.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

from results.bc_offline import run_replay
from results.decoy_reward import load_and_play, near_mean, predicted
from sold_agent.agent import SOLDAgent


def scores(agent, target: list[dict], decoy: list[dict]) -> dict[str, float | None]:
    """The reward model on the played scenes: near-target and near-decoy means, and the share of scenes whose
    target episode's near mean beats each of its decoys' (``scene`` keys pair them)."""
    for episode in (*target, *decoy):
        episode["predicted"] = predicted(agent, episode)
    wins = []
    for t in target:
        own = near_mean([t])
        rivals = [near_mean([d]) for d in decoy if d["scene"] == t["scene"]]
        rivals = [r for r in rivals if r is not None]
        if own is not None and rivals:
            wins.append(own > max(rivals))
    return {
        "near_target": near_mean(target),
        "near_decoy": near_mean(decoy),
        "scenes_target_above_every_decoy": float(np.mean(wins)) if wins else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--updates", type=int, default=3000)
    parser.add_argument("--every", type=int, default=500)
    parser.add_argument("--batch", type=int, help="windows per update (default: the run's batch size)")
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--lr", type=float, help="the reward model's learning rate (default: the run's)")
    parser.add_argument("--fresh", action="store_true", help="a newly initialised reward model, not the run's")
    parser.add_argument("--seed", type=int, default=0, help="the window sampler's (and --fresh's) seed")
    parser.add_argument("--seed-scenes", type=int, default=7_200_000)
    parser.add_argument("--out", type=Path, default=Path("reward_offline.json"))
    args = parser.parse_args()
    if min(args.updates, args.every, args.scenes) < 1 or (args.batch is not None and args.batch < 1):
        raise SystemExit("--updates, --every, --batch and --scenes must be >= 1")
    if args.lr is not None and not args.lr > 0:
        raise SystemExit("--lr must be > 0")
    agent, config, target, decoy = load_and_play(args.run, args.seed_scenes, args.scenes)
    replay = run_replay(args.run)
    if args.fresh:
        torch.manual_seed(args.seed)
        agent.reward.load_state_dict(SOLDAgent(agent.preset, agent.dynamics.action.in_features).reward.state_dict())
        # a new model starts a new optimiser, warm-up included
        agent.optimizers["reward"] = torch.optim.Adam(agent.reward.parameters(), lr=agent.base_lr["reward"])
        agent.steps["reward"] = 0
    if args.lr is not None:
        agent.base_lr["reward"] = args.lr
    generator = torch.Generator().manual_seed(args.seed)
    learn = agent.preset.learn
    args.batch = args.batch or learn.batch_size
    rows, losses, start = [], [], time.process_time()
    for update in range(args.updates + 1):
        if update % args.every == 0:
            agent.eval()
            with torch.no_grad():
                row = {"updates": update, "reward_loss": float(np.mean(losses)) if losses else None,
                       "cpu_s": time.process_time() - start, **scores(agent, target, decoy)}  # fmt: skip
            rows.append(row)
            print(json.dumps(row), flush=True)
            losses = []
        if update == args.updates:
            break
        window = replay.sample(args.batch, learn.seq_len, generator)
        agent.train()
        metrics: dict[str, float] = {}
        agent._train_reward(
            torch.as_tensor(window.slots, device=agent.device),
            torch.as_tensor(window.reward, device=agent.device),
            torch.as_tensor(window.is_first, device=agent.device),
            metrics,
        )
        losses.append(metrics["train/reward_mse_loss"])
    summary = {"run": str(args.run), "env": config["env"], "step": config["step"], "fresh": args.fresh,
               "lr": agent.base_lr["reward"],
               "batch": args.batch, "scenes": args.scenes, "seed_scenes": args.seed_scenes, "rows": rows}  # fmt: skip
    args.out.write_text(json.dumps(summary, indent=1) + "\n")


if __name__ == "__main__":
    main()
