"""A sold-agent run's training episodes by what played them: the seed steps' kinds (R12: random, scripted,
mixed), the env's oracle after the seeds (R13: scripted, mixed), R16's hand-off episodes (the oracle first,
then the actor) and the actor, per block of episodes.

    python results/episode_kinds.py runs/state-push-r13 --per 100 [--out kinds.json]

Needs the agent's venv: the kinds come from ``sold_agent.data.collect``, the rules the run played by, read
from its run.json (``loop.seed_steps``, ``loop.seed_policy``, ``loop.scripted_every``, ``loop.handoff_every``).
Success and return of the actor's own episodes are what a table of training episodes should show; the
oracle's would flatter it.
Prints a markdown table; ``--out`` writes the same as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from sold_agent.data.collect import episode_player


def kinds_of(config: dict[str, Any], episode_length: int, count: int) -> list[str]:
    """What played episodes 0..count-1 of a run with this config (every episode of the env's full length,
    ``episode_length`` agent steps, as run.json records it): the seed kind while the episode starts inside
    the seed steps, else R13's oracle kind where it applies, else 'handoff' where R16 applies, else 'actor'."""
    loop = config.get("loop") or {}
    rules = (
        int(loop.get("seed_steps", 0)),
        loop.get("seed_policy", "random"),
        int(loop.get("scripted_every", 0) or 0),
        int(loop.get("handoff_every", 0) or 0),  # R16: 'handoff' episodes, the oracle first, then the actor
        int(loop.get("seed_decoys", 0) or 0),  # R20: 'seed decoy' episodes
    )
    kinds = []
    for k in range(count):
        role, kind = episode_player(k, k * episode_length, *rules)
        kinds.append(role if kind is None else f"{role} {kind}")
    return kinds


def summary(run: Path, per: int) -> list[dict[str, Any]]:
    """-> one row per (block of ``per`` episodes, kind): episodes, success (final, any step) in %, return."""
    info = json.loads((run / "run.json").read_text())
    episodes = [json.loads(line) for line in (run / "episodes.jsonl").read_text().splitlines() if line.strip()]
    length, repeat = int(info["episode_length"]), int(info["action_repeat"])
    if any(e["length"] != length * repeat for e in episodes):  # the records count simulator steps
        raise ValueError(f"{run}: an episode shorter than the env's length; the kinds assume full episodes")
    kinds = kinds_of(info["config"], length, len(episodes))
    rows = []
    for start in range(0, len(episodes), per):
        block = list(zip(episodes[start : start + per], kinds[start : start + per], strict=True))
        for kind in sorted({k for _, k in block}):
            chosen = [e for e, k in block if k == kind]
            rows.append(
                {
                    "episodes": f"{start}-{start + len(block) - 1}",
                    "kind": kind,
                    "n": len(chosen),
                    "success_final": 100.0 * float(np.mean([bool(e["success_final"]) for e in chosen])),
                    "success_any": 100.0 * float(np.mean([bool(e["success_any"]) for e in chosen])),
                    "return": float(np.mean([e["return"] for e in chosen])),
                }
            )
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| episodes | played by | n | success, final step (%) | success, any step (%) | return |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['episodes']} | {r['kind']} | {r['n']} | {r['success_final']:.0f} | {r['success_any']:.0f} "
            f"| {r['return']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--per", type=int, default=100, help="episodes per block")
    parser.add_argument("--out", type=Path, help="the rows as JSON")
    args = parser.parse_args(argv)
    if args.per < 1:
        parser.error("--per must be >= 1")
    rows = summary(args.run, args.per)
    print(markdown(rows), end="")
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
