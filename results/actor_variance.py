"""Is the actor's estimator the bottleneck? Behaviour learning alone, on a frozen world model (issue 19).

    python -m results.actor_variance RUN --updates 400 --out RUN/actor_variance.json

Needs the agent's venv (torch) with matplotlib, and a `sold-agent train --autoencoder state` run (its
checkpoints/latest.pt: models, optimisers, return scale). It plays episodes of three kinds (the env's oracle,
uniform random actions, the run's own policy; seeds from ``--seed``, disjoint from training and from the
evaluation seeds 123-222) as a fixed pool of real windows, and then, for each arm, continues the run's actor and
critic from the checkpoint for ``--updates`` behaviour updates (``SOLDAgent._train_behavior``: imagination,
actor, critic) on windows drawn from that pool, with the dynamics and the reward model frozen as they are.
The arms differ only in the actor estimator (the paper's gradient through the dynamics, or R14's score
function) and in the number of imagined starts per update (the small preset's 16, or all 128 that a batch
of 8 windows of 18 frames offers). Every ``--every`` updates it scores the actor with
``state_diagnosis.action_ranking`` from the oracle's real contexts: the imagined return of the actor's own
samples against the oracle's next actions. The PNG draws the discounted imagined reward over the horizon
(the frozen reward model alone; the λ-return also moves with the critic, which trains). If more starts let the
score function close that gap while 16 do not, the estimator's variance is what holds the actor back.

Prints one JSON object per checkpoint of each arm and writes all of them to OUT (a PNG beside it).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from results.imagined_vs_real import imagined_vs_real
from results.state_diagnosis import KINDS, action_ranking, play
from results.state_run import load_state_run

ARMS = {"dynamics-16": ("dynamics", 16), "reinforce-16": ("reinforce", 16), "reinforce-128": ("reinforce", 128)}


def windows_pool(episodes: list[dict], length: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Every window of ``length`` frames of every episode -> slots (W, T, N, D), actions (W, T, A)."""
    slots, actions = [], []
    for episode in episodes:
        for s in range(len(episode["slots"]) - length + 1):
            slots.append(episode["slots"][s : s + length])
            actions.append(episode["actions"][s : s + length])
    return torch.as_tensor(np.stack(slots)), torch.as_tensor(np.stack(actions))


def real_play(agent, env, episodes: int, seed: int) -> dict[str, float]:
    """The actor's own episodes in the real env (eval mode, seeds ``seed`` ..): final-step success share and
    mean return; empty when ``episodes`` is 0."""
    if episodes == 0:
        return {}
    played = [play(agent, env, "policy", seed + e) for e in range(episodes)]
    return {
        "real_success": float(np.mean([p["success"] for p in played])),
        "real_return": float(np.mean([p["rewards"].sum() for p in played])),
    }


def run_arm(base, name: str, pool, oracle_episodes, updates: int, every: int, seed: int, extra=None) -> list[dict]:
    """One arm; ``extra(agent) -> dict`` adds scores from the real env at each checkpoint (drawing no numbers
    from the arm's stream)."""
    gradient, starts = ARMS[name]
    agent = copy.deepcopy(base)
    learn = dataclasses.replace(agent.preset.learn, actor_gradient=gradient, imagine_starts=starts)
    agent.preset = dataclasses.replace(agent.preset, learn=learn)
    c, h = learn.context, learn.horizon
    slots, actions = pool
    generator = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    rows, cpu0 = [], time.process_time()
    for update in range(updates + 1):
        if update % every == 0 or update == updates:
            agent.eval()
            score = action_ranking(agent, oracle_episodes, c, h, seed)
            if extra is not None:
                with torch.random.fork_rng(devices=[]):
                    score.update(extra(agent))
            rows.append({"arm": name, "update": update, "cpu_seconds": round(time.process_time() - cpu0, 1), **score})
            print(json.dumps(rows[-1]), flush=True)
        if update == updates:
            break
        agent.train()
        pick = torch.randint(0, len(slots), (learn.batch_size,), generator=generator)
        metrics: dict[str, float] = {}
        agent._train_behavior(slots[pick].to(agent.device), actions[pick].to(agent.device), metrics)
    return rows


def draw(rows: list[dict], out: Path) -> None:
    """Imagined reward and the ranking per arm; with ``--reality-stride`` or ``--play`` a third panel: the
    actor's imagined actions scored in imagination and in the real env, and its own real episodes' return."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    real = any("actor_real" in r or "real_return" in r for r in rows)
    fig = Figure(figsize=(15 if real else 10, 3.8), dpi=110)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3 if real else 2)
    left, right = axes[0], axes[1]
    for name in ARMS:
        mine = [r for r in rows if r["arm"] == name]
        if not mine:
            continue
        x = [r["update"] for r in mine]
        left.plot(x, [r["imagined_discounted_reward_actor"] for r in mine], "o-", label=name)
        right.plot(x, [r["share_oracle_above_actor"] for r in mine], "o-", label=name)
        if real:
            for key, style, what in (
                ("actor_imagined", "o-", "imagined"),
                ("actor_reward_model_on_real_frames", "^:", "reward model on the real frames"),
                ("actor_real", "s--", "real, same actions"),
                ("real_return", "x-.", "own real episodes' return"),
            ):
                if key in mine[0]:
                    axes[2].plot(x, [r[key] for r in mine], style, label=f"{name}: {what}")
    # the discounted imagined reward over the horizon: the frozen reward model alone, no critic (which trains)
    oracle = rows[0]["imagined_discounted_reward_oracle"]
    left.axhline(oracle, color="k", linestyle="--", label="oracle's actions")
    left.set(xlabel="behaviour updates on the frozen model", ylabel="imagined discounted reward, H steps",
             title="the actor's samples, from the oracle's states")  # fmt: skip
    right.set(xlabel="behaviour updates on the frozen model", ylabel="share", ylim=(0, 1),
              title="oracle's actions rated above the actor's")  # fmt: skip
    left.legend(fontsize=7)
    if real:
        if "recorded_real" in rows[0]:
            axes[2].axhline(rows[0]["recorded_real"], color="k", linestyle="--", label="oracle's actions, real")
        axes[2].set(xlabel="behaviour updates on the frozen model", ylabel="discounted reward, H steps / return",
                    title="imagined and real, from the oracle's states")  # fmt: skip
        axes[2].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=6, help="episodes per kind in the pool")
    parser.add_argument("--updates", type=int, default=400)
    parser.add_argument("--every", type=int, default=50)
    parser.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS))
    parser.add_argument("--seed", type=int, default=8_000_000)
    parser.add_argument("--play", type=int, default=0, help="the actor's real episodes at each score (0: none)")
    parser.add_argument("--reality-stride", type=int, default=0,
                        help="replay every K-th oracle window's imagined actions in the env (0: none)")  # fmt: skip
    parser.add_argument("--out", type=Path, default=Path("actor_variance.json"))
    args = parser.parse_args()
    if args.episodes < 1 or args.updates < 1 or args.every < 1 or min(args.play, args.reality_stride) < 0:
        raise SystemExit("--episodes, --updates and --every must be >= 1, --play and --reality-stride >= 0")
    torch.manual_seed(args.seed)
    agent, config, env = load_state_run(args.run)
    try:
        played = {k: [play(agent, env, k, args.seed + 1000 * i + e) for e in range(args.episodes)]
                  for i, k in enumerate(KINDS)}  # fmt: skip
        pool = windows_pool([e for k in KINDS for e in played[k]], agent.preset.learn.seq_len)
        oracle_seeds = [args.seed + e for e in range(args.episodes)]  # KINDS[0] is the oracle

        def extra(arm_agent) -> dict:
            score = real_play(arm_agent, env, args.play, args.seed + 500_000)
            if args.reality_stride > 0:
                score.update(imagined_vs_real(arm_agent, env, played["oracle"], oracle_seeds, args.reality_stride,
                                              args.seed))  # fmt: skip
            return score

        rows = []
        for name in args.arms:
            rows += run_arm(agent, name, pool, played["oracle"], args.updates, args.every, args.seed, extra)
            record = {"run": str(args.run), "step": config["step"], "rows": rows}
            args.out.write_text(json.dumps(record, indent=1) + "\n")
    finally:
        env.close()
    draw(rows, args.out.with_suffix(".png"))


if __name__ == "__main__":
    main()
