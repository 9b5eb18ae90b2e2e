"""Aggregate runs of the shared results schema into the paper's Table 1 and Figure-5-style curves.

    python -m results.aggregate RUNS... --out DIR

RUNS are run directories or folders searched recursively for ``run.json``; every run is read through
``sold_envs.protocol.read_run``. One table and one set of curves per preset (presets never mix), the
paper's numbers beside them. Writes ``table_<preset>.md``/``.csv``, ``curves_<preset>/<env>.png``,
``paper_table1.md`` (the paper's numbers alone) and ``summary.json`` (its paths relative to the output folder).
Within a task row, runs whose budget or evaluation protocol differ from the row's are left out (listed in
the notes) unless ``--mixed-budgets``; runs short of their budget are left out unless ``--include-short``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from dataclasses import asdict
from pathlib import Path

from results.collect import AggregationError, load_runs, select_comparable, split_by_preset
from results.curves import plot_curves
from results.paper_numbers import PAPER_DIR, load_paper_numbers
from results.stats import DEFAULT_REPS
from results.tables import build_table, csv_rows, render_markdown, render_paper_table, write_csv
from sold_envs.protocol import FINAL_EVALS

DEFAULT_OUT = Path("runs") / "aggregate"


def safe_name(text: str) -> str:
    """A file-name-safe form of a preset label."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "unnamed"


def _relative_to(path: str | Path, out: Path) -> str:
    """``path`` relative to the output folder (so summary.json stays valid wherever the folder is copied)."""
    return os.path.relpath(Path(path).resolve(), out.resolve())


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m results.aggregate",
        description="Render the paper's Table 1 and training curves from runs in the shared results schema.",
    )
    parser.add_argument("runs", nargs="*", metavar="RUNS", help="run directories or folders holding them")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    parser.add_argument("--paper-dir", type=Path, default=PAPER_DIR, help="folder with the paper CSVs")
    parser.add_argument("--reps", type=int, default=DEFAULT_REPS, help="bootstrap replications for the IQM CIs")
    parser.add_argument("--seed", type=int, default=0, help="seed of the bootstrap")
    parser.add_argument("--skip-invalid", action="store_true", help="report malformed runs and go on without them")
    parser.add_argument("--no-plots", action="store_true", help="write the tables only")
    parser.add_argument(
        "--mixed-budgets",
        action="store_true",
        help="keep runs whose budget or evaluation protocol differ from the rest of their task row (noted)",
    )
    parser.add_argument(
        "--include-short", action="store_true", help="keep runs short of their budget in the means (marked †)"
    )
    parser.add_argument(
        "--pretrain-offset",
        action="store_true",
        help="shift curves of runs with pre-training data right by pretrain_env_steps (the paper's offset)",
    )
    args = parser.parse_args(argv)
    if args.reps < 1:
        parser.error("--reps must be >= 1")
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the aggregation; returns the exit status (0, or 1 with a message on stderr)."""
    args = parse_args(argv)
    try:
        paper = load_paper_numbers(args.paper_dir)
        collected = load_runs(args.runs, skip_invalid=args.skip_invalid) if args.runs else None
    except (AggregationError, FileNotFoundError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    runs = collected.runs if collected else []
    for path, problem in collected.skipped if collected else []:
        print(f"skipped malformed run {path}: {problem}", file=sys.stderr)

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    paper_md = out / "paper_table1.md"
    paper_md.write_text(render_paper_table(paper))
    written.append(paper_md)
    summary: dict[str, object] = {
        "paper_dir": _relative_to(args.paper_dir, out),
        "paper_table": _relative_to(paper_md, out),
        "final_evals": FINAL_EVALS,
        "bootstrap_reps": args.reps,
        "bootstrap_seed": args.seed,
        "n_runs": len(runs),
        "skipped_invalid": [
            {"path": _relative_to(p, out), "problem": m} for p, m in (collected.skipped if collected else [])
        ],
        "presets": {},
    }
    for preset, all_runs in split_by_preset(runs).items():
        try:
            preset_runs, comparability = select_comparable(all_runs, mixed_budgets=args.mixed_budgets)
            variants = [n.split(": ", 1)[1] for n in collected.variants if n.startswith(f"preset {preset}: ")]
            table = build_table(preset_runs, paper, preset, reps=args.reps, seed=args.seed,
                                include_short=args.include_short, notes=[*variants, *comparability])  # fmt: skip
        except AggregationError as error:
            print(f"error: preset {preset!r}: {error}", file=sys.stderr)
            return 1
        kept_ids = {id(r) for r in preset_runs}
        name = safe_name(preset)
        md_path, csv_path = out / f"table_{name}.md", out / f"table_{name}.csv"
        markdown = render_markdown(table)
        md_path.write_text(markdown)
        rows = csv_rows(table)
        write_csv(rows, csv_path)
        written += [md_path, csv_path]
        print(markdown)
        plots = [] if args.no_plots else plot_curves(preset_runs, paper, preset, out / f"curves_{name}",
                                                      pretrain_offset=args.pretrain_offset)  # fmt: skip
        written += plots
        summary["presets"][preset] = {
            "table_md": _relative_to(md_path, out),
            "table_csv": _relative_to(csv_path, out),
            "curves": [_relative_to(p, out) for p in plots],
            "n_runs": table.n_runs,
            "runs": sorted(_relative_to(r.path, out) for r in preset_runs),
            "left_out": sorted(_relative_to(r.path, out) for r in all_runs if id(r) not in kept_ids),
            "methods": sorted({r.info.method for r in preset_runs}),
            "env_ids": sorted({r.info.env_id for r in preset_runs}),
            "hardware": table.hardware,
            "budget_env_steps": table.budgets,
            "pretrain_env_steps": table.pretrain,
            "eval_protocols": sorted({json.dumps(asdict(r.info.eval_protocol), sort_keys=True) for r in preset_runs}),
            "notes": table.notes,
            "cells": rows,
        }
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2, default=str) + "\n")
    written.append(summary_path)
    if not runs:
        print(render_paper_table(paper))
        print("no runs given: wrote the paper's numbers only", file=sys.stderr)
    print("wrote:")
    for path in written:
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
