"""The slot probe of SAVi pre-training runs against their CPU time: one PNG, one line per run.

    python results/savi_pretrain/probe_curve.py RUN [RUN ...] --out probe_curve.png [--labels A B ...] [--x step]

Reads each run's ``metrics.jsonl`` (``sold-agent pretrain --probe-episodes N``): the set probe's held-out RMSE
in pixels for the grip site and the target, FG-ARI with the robot and over frames 10-18, against
``cpu/train_core_hours`` (process CPU time of all segments, evaluations and probes left out). Dashed: the
targets of issue 18 (2 px; FG-ARI 0.5 with the robot, 0.75 over frames 10-18). ``--x step`` draws the same
against the training step instead, for runs whose CPU-hours are not comparable (different machines);
``--x-min`` leaves out the points left of a value (e.g. where branches still share their source's records).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

PANELS = (
    ("probe/grip_rmse_px", "grip site: probe RMSE (px)", 2.0),
    ("probe/target_rmse_px", "target: probe RMSE (px)", 2.0),
    ("val/fg_ari_with_robot", "FG-ARI with the robot (val)", 0.5),
    ("val/fg_ari_frames_10_18", "FG-ARI, frames 10-18 (val)", 0.75),
)


X_AXES = {"core_hours": ("cpu/train_core_hours", "training core-hours"), "step": ("step", "training step")}


def points(run: Path, key: str, x_key: str = "cpu/train_core_hours") -> tuple[list[float], list[float]]:
    """(x, y) of every logged row of ``run/metrics.jsonl`` that holds ``key`` and ``x_key``."""
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines() if line.strip()]
    picked = [(r[x_key], r[key]) for r in rows if r.get(key) is not None and x_key in r]
    return [x for x, _ in picked], [y for _, y in picked]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--labels", nargs="+")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--x", choices=sorted(X_AXES), default="core_hours", help="the horizontal axis")
    parser.add_argument("--x-min", type=float, default=None, help="draw only the points at or right of this x")
    args = parser.parse_args()
    x_key, x_label = X_AXES[args.x]
    labels = args.labels or [run.name for run in args.runs]
    if len(labels) != len(args.runs):
        raise SystemExit("--labels needs one label per run")
    figure = Figure(figsize=(13, 3.4))
    FigureCanvasAgg(figure)
    for i, (key, title, target) in enumerate(PANELS):
        ax = figure.add_subplot(1, len(PANELS), i + 1)
        for run, label in zip(args.runs, labels, strict=True):
            x, y = points(run, key, x_key)
            if args.x_min is not None:
                kept = [(a, b) for a, b in zip(x, y, strict=True) if a >= args.x_min]
                x, y = [a for a, _ in kept], [b for _, b in kept]
            ax.plot(x, y, marker="o", markersize=3, label=label)
        ax.axhline(target, color="0.4", linestyle="--", linewidth=1)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(x_label, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    figure.axes[0].legend(fontsize=7)
    figure.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(args.out, dpi=110)
    print(args.out)


if __name__ == "__main__":
    main()
