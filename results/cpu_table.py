"""The CPU table of issue 19: sold-state (and pixel sold where it ran) beside the random and scripted-oracle
bounds on the five tasks of the CPU recipe, each run scored by its 100-episode ``sold-agent evaluate``.

    python -m results.cpu_table results/bounds results/sold_cpu_recipe results/sold_state_reach_family \
        --out results/tables/cpu_five_tasks

Writes ``OUT.md`` and ``OUT.csv``. A cell is a run's final-step success (%) in its ``evaluate/evals.jsonl``
(the last record, if it scored the run's last checkpoint: 100 episodes on the protocol's evaluation seeds), or,
for a run without one, its final
score over its last in-training evaluations (``results.stats.final_value``), marked ``*``. The bounds' runs
are 100-episode evaluations themselves. Several runs of one method and task are listed in one cell, in the
order of their folders, and each has a row in the list of runs below the table. Variants of a method (runs
whose configs differ, labelled by ``results.collect.label_variants``) share its column; the list of runs keeps
their labels, and a cell of a run with R12's scripted seed episodes is marked ``†``, one with R13's oracle episodes
after the seeds ``‡``, one whose actor imitated replayed actions (R15) ``§``, one with R16's hand-off episodes
(the oracle first, then the actor) ``¶``, one whose actor's mean regressed onto the oracle's recorded actions
(R17) ``‖``, one whose actor imitated the oracle's answer at every replayed step (R23) ``∆``. Never
paper-scale: the caption says so and names the preset, steps, wall time and hardware of every run.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import sys
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

from results.collect import AggregationError, load_runs
from results.stats import final_value
from sold_envs.protocol import Run, relative_path

FIVE_TASKS = {
    "SOLD/ReachSpecific-v0": "Reach-Specific",
    "SOLD/ReachSpecificRelative-v0": "Reach-Specific-Relative",
    "SOLD/ReachDistinct-v0": "Reach-Distinct",
    "SOLD/ReachDistinctGroups-v0": "Reach-Distinct-Groups",
    "SOLD/PushSpecific-v0": "Push-Specific",
}
METHOD_ORDER = ("random", "sold-state", "sold", "sold-mask-supervised", "scripted-oracle")
ESTIMATE = "*"  # a cell from the in-training evaluations, not a 100-episode `evaluate`
SCRIPTED_SEEDS = "†"  # a run whose seed episodes mixed in the env's scripted oracle (sold-agent's R12)
ORACLE_EPISODES = "‡"  # a run whose training episodes after the seeds mixed in the oracle (sold-agent's R13)
REPLAY_IMITATION = "§"  # a run whose actor also imitated replayed actions that beat its value (sold-agent's R15)
HANDOFF = "¶"  # a run whose actor took over episodes that the oracle had started (sold-agent's R16)
ORACLE_IMITATION = "‖"  # a run whose actor also imitated the oracle's recorded actions (sold-agent's R17)
ORACLE_ADVICE = "∆"  # a run whose actor imitated the oracle's answer at every replayed step (sold-agent's R23)


def scripted_seeds(run: Run) -> bool:
    """Whether the run's seed steps were played partly by the env's oracle (R12: ``loop.seed_policy`` other
    than 'random'; runs from before R12 record none and were random)."""
    loop = (run.info.config or {}).get("loop") or {}
    return loop.get("seed_policy", "random") != "random"


def oracle_every(run: Run) -> int:
    """R13: every how many episodes the env's oracle played one after the seed steps (``loop.scripted_every``;
    0: never, as in every run from before R13)."""
    loop = (run.info.config or {}).get("loop") or {}
    return int(loop.get("scripted_every", 0) or 0)


def handoff_every(run: Run) -> int:
    """R16: every how many of the episodes after the seeds that R13 leaves to the actor the oracle started
    (``loop.handoff_every``; 0: never, as in every run from before R16)."""
    loop = (run.info.config or {}).get("loop") or {}
    return int(loop.get("handoff_every", 0) or 0)


def replay_imitation(run: Run) -> bool:
    """R15: whether the run's actor loss had the replay term (``learn.replay_actor_weight`` > 0; runs from
    before R15 record none and had none)."""
    learn = (run.info.config or {}).get("learn") or {}
    return float(learn.get("replay_actor_weight", 0.0) or 0.0) > 0


def oracle_imitation(run: Run) -> bool:
    """R17: whether the run's actor loss had the behaviour-cloning term on the oracle's steps
    (``learn.oracle_bc_weight`` > 0; runs from before R17 record none and had none)."""
    learn = (run.info.config or {}).get("learn") or {}
    return float(learn.get("oracle_bc_weight", 0.0) or 0.0) > 0


def oracle_advice(run: Run) -> bool:
    """R23: whether the oracle was asked at every step and the actor imitated its answers everywhere
    (``loop.oracle_advice``; runs from before R23 record none and asked it only where it acted)."""
    loop = (run.info.config or {}).get("loop") or {}
    return bool(loop.get("oracle_advice", False))


@dataclass
class Score:
    """One run's entry: where it is, what it scored and what produced it."""

    run: Run
    success: float | None  # percent
    episodes: int
    from_evaluate: bool

    @property
    def cell(self) -> str:
        if self.success is None:
            return "no score"
        marks = ("" if self.from_evaluate else ESTIMATE) + (SCRIPTED_SEEDS if scripted_seeds(self.run) else "")
        marks += ORACLE_EPISODES if oracle_every(self.run) else ""
        marks += REPLAY_IMITATION if replay_imitation(self.run) else ""
        marks += HANDOFF if handoff_every(self.run) else ""
        marks += ORACLE_IMITATION if oracle_imitation(self.run) else ""
        marks += ORACLE_ADVICE if oracle_advice(self.run) else ""
        return f"{self.success:.0f}" + marks


def score_of(run: Run) -> Score:
    """The 100-episode evaluation of a run's last checkpoint when it has one, else its in-training final."""
    evaluate = run.path / "evaluate" / "evals.jsonl"
    if evaluate.is_file():
        lines = [json.loads(line) for line in evaluate.read_text().splitlines() if line.strip()]
        last = lines[-1] if lines else {}
        # an evaluation of an earlier checkpoint (the run went on after it) does not score the run
        current = bool(run.evals) and last.get("env_steps") == run.evals[-1].env_steps
        if current and last.get("success_rate") is not None:
            return Score(run, 100.0 * float(last["success_rate"]), int(last["n_episodes"]), True)
    if run.info.budget_env_steps == 0 and run.evals:  # a bound: its one evaluation is the whole run
        last = run.evals[-1]
        rate = None if last.success_rate is None else 100.0 * last.success_rate
        return Score(run, rate, last.n_episodes, True)
    value = final_value(run, "success")
    episodes = sum(e.n_episodes for e in run.evals[-3:])
    return Score(run, value, episodes, False)


PAUSE_S = 600.0  # no episode of these runs, with its updates and an evaluation, takes 10 minutes


def _duration(seconds: float) -> str:
    minutes = round(seconds / 60)
    return f"{minutes // 60} h {minutes % 60:02d} min" if minutes >= 60 else f"{minutes} min"


def restarts(run: Run) -> list[tuple[float, float]] | None:
    """The simulator-step spans in which a resumed run's process started again, from its ``metrics.jsonl``
    (the agent's log: its ``wall_time`` counts from each process start, so it drops at a resume, between
    the lines at agent steps s and s'; the span is [s, s') times the action repeat, and holds the end of the
    episode the resumed checkpoint was written after). None without that log."""
    folder = getattr(run, "path", None)
    path = Path(folder) / "metrics.jsonl" if folder is not None else None
    if path is None or not path.is_file():
        return None
    repeat = getattr(run.info, "action_repeat", 1) or 1
    points = []
    for line in path.read_text().splitlines():
        row = json.loads(line) if line.strip() else {}
        if "wall_time" in row and "train/num_steps" in row:
            points.append((float(row["train/num_steps"]), float(row["wall_time"])))
    if not points:
        return None
    return [(a[0] * repeat, b[0] * repeat) for a, b in itertools.pairwise(points) if b[1] < a[1]]


def wall_time(run: Run) -> str:
    """Training wall time, as '1 h 35 min'; '–' for the bounds or when unknown.

    From run.json's start to its end, less the pauses between the segments of a resumed run (the cell says
    how many). A pause is a gap of more than ``PAUSE_S`` between two episodes' end times, left out with the
    tail of the segment before it and the head of the one after. Where the run has the agent's
    ``metrics.jsonl``, the gaps around its process restarts (``restarts``) are the pauses, however short,
    and a long gap without one is training (R4's world-model burst with R18's cloning takes 15 min);
    without that log, every long gap is a pause. So is a long gap after the last episode (a run stopped,
    then closed later at its last checkpoint's budget). The time before the first episode (a pre-training,
    say) always counts."""
    start, end = getattr(run.info, "start_time", None), getattr(run.info, "end_time", None)
    if not start or not end or run.info.budget_env_steps == 0:
        return "–"
    begin, finish = datetime.fromisoformat(start).timestamp(), datetime.fromisoformat(end).timestamp()
    episodes = sorted((e for e in run.episodes if begin <= e.wall_time <= finish), key=lambda e: e.wall_time)
    spans = restarts(run)

    left_out = []
    for a, b in itertools.pairwise([*episodes, None]):  # b None: the gap from the last episode to the end
        gap = (finish if b is None else b.wall_time) - a.wall_time
        if spans is not None and b is not None:
            paused = any(lo <= a.env_steps < hi for lo, hi in spans)  # a: the episode the checkpoint ended
        else:
            paused = gap > PAUSE_S
        if paused:
            left_out.append(gap)
    pauses = len(left_out)
    shown = _duration(finish - begin - sum(left_out))
    return shown + (f" ({pauses} pause{'s' if pauses > 1 else ''} left out)" if pauses else "")


def agent_steps(run: Run) -> int:
    return run.info.budget_env_steps // max(run.info.action_repeat, 1)


def ordinal(n: int) -> str:
    """2 -> '2nd', 3 -> '3rd', 11 -> '11th', 21 -> '21st'."""
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def seed_episodes(run: Run) -> str:
    """What played a sold-agent run's seed steps: 'random', or 'R12 thirds, N steps' (with R20's decoys where
    they played), followed by '; R13 every Nth episode after' where the oracle played on (R13); '–' for the
    bounds and for runs of other programs (their configs have no sold-agent ``loop`` section)."""
    loop = (run.info.config or {}).get("loop")
    if run.info.budget_env_steps == 0 or not isinstance(loop, dict):
        return "–"
    every, handoff = oracle_every(run), handoff_every(run)
    after = f"; R13 every {ordinal(every)} episode after" if every else ""
    after += f"; R16 the oracle starts every {ordinal(handoff)}{' other' if every else ''}" if handoff else ""
    if not scripted_seeds(run):
        return "random" + after
    steps = loop.get("seed_steps")
    decoys = int(loop.get("seed_decoys", 0) or 0)  # R20: every Nth random seed episode goes to a decoy
    seeds = f"R12 {loop['seed_policy']}" + (f", {steps:,} steps" if steps is not None else "")
    if decoys:
        seeds += (
            ", R20 decoys in the random ones" if decoys == 1 else f", R20 decoys in every {ordinal(decoys)} random one"
        )
    return seeds + after


def base_method(run: Run) -> str:
    """The method without the variant label that ``results.collect.label_variants`` gave it: the variants of
    a method share its column, each run with its own row (and label) below the table."""
    return run.info.method.split(" [", 1)[0]


def build(runs: list[Run], tasks: dict[str, str]) -> tuple[list[str], dict[tuple[str, str], list[Score]]]:
    """-> (methods in column order, scores per (method, env id)), for the runs of ``tasks`` only."""
    cells: dict[tuple[str, str], list[Score]] = {}
    for run in sorted(runs, key=lambda r: str(r.path)):
        if run.info.env_id in tasks:
            cells.setdefault((base_method(run), run.info.env_id), []).append(score_of(run))
    present = {m for m, _ in cells}
    methods = [m for m in METHOD_ORDER if m in present] + sorted(present - set(METHOD_ORDER))
    return methods, cells


def render(runs: list[Run], tasks: dict[str, str], out: Path) -> str:
    methods, cells = build(runs, tasks)
    if not cells:
        raise AggregationError(f"none of the runs is on the tasks {', '.join(tasks)}")
    presets = sorted(
        {r.info.preset or "unspecified" for r in runs if r.info.budget_env_steps and r.info.env_id in tasks}
    )
    lines = [
        "# The CPU table: state slots and pixels beside the bounds",
        "",
        f"**Not paper-scale results.** Runs of the `{'`, `'.join(presets)}` preset(s) on CPUs, far below the "
        "paper's budgets and hardware; the runs below give the seed, steps, wall time and machine of each.",
        "",
        f"Final-step success (%) of the last checkpoint in its `sold-agent evaluate` (100 episodes on the "
        f"protocol's evaluation seeds unless the runs below say otherwise); {ESTIMATE}: no evaluation of the last "
        "checkpoint, the run's last in-training evaluations instead. "
        "`random` and `scripted-oracle` are the untrained bounds (100 episodes each). –: not run. "
        f"{SCRIPTED_SEEDS}: the run's seed episodes mixed in the scripted oracle (sold-agent's R12, a deviation "
        f"from the paper's random seed steps). {ORACLE_EPISODES}: the oracle also played every Nth training "
        "episode after the seeds (sold-agent's R13, a deviation from the paper). "
        f"{REPLAY_IMITATION}: the actor also imitated replayed actions whose return beat its critic's value "
        "(sold-agent's R15, a deviation from the paper; with ‡ these include the oracle's). "
        f"{HANDOFF}: every Nth of the training episodes after the seeds that the actor would have played was "
        "started by the oracle for up to half its steps, then handed to the actor (sold-agent's R16, a deviation "
        "from the paper). "
        f"{ORACLE_IMITATION}: the actor's mean action was also pulled towards the oracle's recorded actions at "
        "the replayed steps the oracle played (sold-agent's R17, behaviour cloning from the oracle: a deviation "
        "from the paper, and not learning from the reward alone). "
        f"{ORACLE_ADVICE}: the oracle was asked at every step what it would do there, whoever acted, and the "
        "actor's mean was pulled towards that answer at every replayed step, its own included (sold-agent's "
        "R23, DAgger's relabelling: privileged, as the oracle reads the scene's true state). "
        "Several runs in one cell are in the order of the runs below.",
        "",
        "| Task | " + " | ".join(f"`{m}`" for m in methods) + " |",
        "|---|" + "---:|" * len(methods),
    ]
    for env_id, name in tasks.items():
        row = [" / ".join(s.cell for s in cells.get((m, env_id), [])) or "–" for m in methods]
        lines.append(f"| {name} | " + " | ".join(row) + " |")
    lines += [
        "",
        "## Runs",
        "",
        "| method | task | seed | success (%) | episodes | agent steps | seed episodes | wall time | hardware "
        "| folder |",
        "|---|---|---:|---:|---:|---:|---|---|---|---|",
    ]
    rows = []
    for env_id, name in tasks.items():
        for method in methods:
            for score in cells.get((method, env_id), []):
                run = score.run
                folder = relative_path(run.path)
                seeds, steps, wall = seed_episodes(run), agent_steps(run), wall_time(run)  # wall: reads its log
                lines.append(
                    f"| `{run.info.method}` | {name} | {run.info.seed} | {score.cell} | {score.episodes} | "
                    f"{steps:,} | {seeds} | {wall} | {run.info.device or 'unknown'} | `{folder}` |"
                )
                rows.append(
                    {
                        "method": method,
                        "variant": run.info.method,
                        "env_id": env_id,
                        "seed": run.info.seed,
                        "success": score.success,
                        "episodes": score.episodes,
                        "from_evaluate": score.from_evaluate,
                        "agent_steps": steps,
                        "seed_episodes": seeds,
                        "wall_time": wall,
                        "preset": run.info.preset,
                        "hardware": run.info.device,
                        "folder": folder,
                    }
                )
    markdown = "\n".join(lines) + "\n"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text(markdown)
    with open(out.with_suffix(".csv"), "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return markdown


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m results.cpu_table", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", help="run directories or folders holding them")
    parser.add_argument("--out", type=Path, default=Path("results/tables/cpu_five_tasks"),
                        help="output path without suffix: OUT.md and OUT.csv")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        collected = load_runs(args.runs)
        print(render(collected.runs, FIVE_TASKS, args.out))
    except (AggregationError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(f"wrote {args.out.with_suffix('.md')} and {args.out.with_suffix('.csv')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
