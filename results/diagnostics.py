"""One PNG of a sold-agent run's training diagnostics, from its ``metrics.jsonl`` and ``evals.jsonl``.

    python -m results.diagnostics RUN_DIR [--out RUN_DIR/diagnostics.png]

Six panels over agent steps: evaluation success and return; training episode return; imagined reward
return, λ-return and critic value with the return scale S; actor entropy and imagined action std; gradient
norms before clipping per component (dashed: the clip); open-loop slot error per imagined step at four
points of the run (and for SAVi pre-training runs, FG-ARI per frame index is drawn by ``--savi``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from results.cpu_table import ordinal


def read_jsonl(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def series(rows: list[dict], key: str) -> tuple[np.ndarray, np.ndarray]:
    """(steps, values) of the rows that hold ``key``."""
    picked = [(r["step"], r[key]) for r in rows if key in r]
    if not picked:
        return np.zeros(0), np.zeros(0)
    steps, values = zip(*picked, strict=True)
    return np.asarray(steps, float), np.asarray(values, float)


def smooth(values: np.ndarray, width: int = 8) -> np.ndarray:
    """Running mean over ``width`` points (shorter at the start)."""
    if len(values) == 0:
        return values
    cumulative = np.cumsum(np.insert(values, 0, 0.0))
    out = np.empty_like(values)
    for i in range(len(values)):
        lo = max(0, i + 1 - width)
        out[i] = (cumulative[i + 1] - cumulative[lo]) / (i + 1 - lo)
    return out


def run_figure(run: Path, title: str | None = None) -> Figure:
    metrics = read_jsonl(run / "metrics.jsonl")
    evals = read_jsonl(run / "evals.jsonl")
    config = json.loads((run / "config.json").read_text()) if (run / "config.json").exists() else {}
    info = json.loads((run / "run.json").read_text()) if (run / "run.json").exists() else {}
    repeat = int(info.get("action_repeat", 1))  # evaluations are keyed by simulator steps
    fig = Figure(figsize=(15, 8), dpi=100)
    axes = fig.subplots(2, 3)
    ax = axes[0, 0]
    steps = np.array([e["env_steps"] for e in evals], float) / repeat
    if evals and evals[0].get("success_rate") is not None:
        ax.plot(steps, [100 * e["success_rate"] for e in evals], "o-", color="C0", label="success (final step) %")
    ax.set_ylabel("success %")
    twin = ax.twinx()
    twin.plot(steps, [e["return_mean"] for e in evals], "s--", color="C1", label="return")
    twin.set_ylabel("eval return")
    ax.set_title("evaluation (deterministic episodes)")
    ax.legend(loc="upper left", fontsize=8)
    twin.legend(loc="lower right", fontsize=8)

    ax = axes[0, 1]
    s, v = series(metrics, "train/episode_return")
    ax.plot(s, v, color="0.7", lw=0.8, label="last training episode")
    ax.plot(s, smooth(v, 20), color="C2", label="running mean")
    every = int((config.get("loop") or {}).get("scripted_every", 0) or 0)
    # R13: the oracle played every Nth episode after the seeds, and its returns are in this curve too
    note = f"\n(R13: after the seeds, every {ordinal(every)} episode is the oracle's)" if every else ""
    handoff = int((config.get("loop") or {}).get("handoff_every", 0) or 0)
    if handoff:  # R16: the oracle starts every Nth of the actor's episodes
        other = " other" if every else ""
        note += f"\n(R16: every {ordinal(handoff)}{other} one starts with the oracle)"
    ax.set_title("training episode return" + note)
    ax.legend(fontsize=8)

    ax = axes[0, 2]
    for key, color in (("imagine/return", "C3"), ("imagine/lambda_return", "C4"), ("imagine/value", "C5")):
        s, v = series(metrics, key)
        ax.plot(s, v, color=color, label=key.split("/")[1])
    s, v = series(metrics, "imagine/return_scale")
    ax.plot(s, v, color="k", ls=":", label="return scale S")
    ax.set_title("imagination")
    ax.legend(fontsize=8)

    ax = axes[1, 0]
    s, v = series(metrics, "actor/entropy")
    ax.plot(s, v, color="C6", label="entropy (nats)")
    ax.set_ylabel("entropy")
    twin = ax.twinx()
    s, v = series(metrics, "actor/action_std")
    twin.plot(s, v, color="C7", label="imagined action std")
    s, v = series(metrics, "train/actor_bc_loss")
    if len(s):  # R17: the actor's squared error against the oracle's recorded actions
        twin.plot(s, v, color="C8", ls="--", label="R17 error to the oracle's actions")
    twin.set_ylabel("action std; R17 squared error" if len(s) else "action std")
    ax.set_title("actor")
    ax.legend(loc="upper right", fontsize=8)
    twin.legend(loc="lower left", fontsize=8)

    ax = axes[1, 1]
    learn = config.get("learn", {})
    for i, name in enumerate(("dynamics", "reward_predictor", "actor", "critic")):
        s, v = series(metrics, f"gradients/{name}_pre_clip")
        ax.plot(s, v, color=f"C{i}", label=name)
        clip = learn.get(f"clip_{name.split('_')[0]}")
        if clip:
            ax.axhline(clip, color=f"C{i}", ls="--", lw=0.7)
    ax.set_yscale("log")
    ax.set_title("gradient norm before clipping (dashed: clip)")
    ax.legend(fontsize=8)

    ax = axes[1, 2]
    rows = [r for r in metrics if "dynamics/open_loop_mse_01" in r]
    if rows:
        keys = sorted(k for k in rows[0] if k.startswith("dynamics/open_loop_mse_"))
        for i, row in enumerate([rows[0], rows[len(rows) // 3], rows[2 * len(rows) // 3], rows[-1]]):
            ax.plot(
                range(1, len(keys) + 1), [row[k] for k in keys], "o-", ms=3, color=f"C{i}", label=f"step {row['step']}"
            )
        ax.set_yscale("log")
    ax.set_xlabel("imagined step")
    ax.set_title("open-loop slot MSE per step")
    ax.legend(fontsize=8)
    for a in axes.flat[:-1]:
        a.set_xlabel("agent steps")
    fig.suptitle(title or str(run))
    fig.tight_layout()
    return fig


def savi_figure(run: Path, title: str | None = None) -> Figure:
    """FG-ARI per frame index at each evaluation of a SAVi pre-training run (S2)."""
    rows = [r for r in read_jsonl(run / "metrics.jsonl") if "val/fg_ari_frame_01" in r]
    fig = Figure(figsize=(8, 4), dpi=100)
    ax = fig.subplots()
    for i, row in enumerate(rows):
        keys = sorted(k for k in row if k.startswith("val/fg_ari_frame_"))
        shade = 0.15 + 0.85 * (i + 1) / len(rows)
        ax.plot(
            range(1, len(keys) + 1),
            [row[k] for k in keys],
            "o-",
            ms=3,
            color=(0.1, 0.3, shade),
            label=f"step {row['step']}",
        )
    ax.axhline(0.6, color="k", ls=":", lw=0.8)
    ax.axvspan(10, 18, color="0.9", zorder=0)
    ax.set_xlabel("frame index (propagated from the first frame)")
    ax.set_ylabel("FG-ARI")
    ax.set_title(title or f"{run}: FG-ARI per frame (shaded: frames 10-18)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--title")
    parser.add_argument("--savi", action="store_true", help="a SAVi pre-training run: FG-ARI per frame index")
    args = parser.parse_args()
    fig = savi_figure(args.run, args.title) if args.savi else run_figure(args.run, args.title)
    out = args.out or args.run / ("fg_ari_per_frame.png" if args.savi else "diagnostics.png")
    FigureCanvasAgg(fig).print_png(str(out))
    print(out)


if __name__ == "__main__":
    main()
