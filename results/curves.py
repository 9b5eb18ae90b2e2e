"""Training curves in the style of the paper's Figure 5 (``fig:training_progress``), one PNG per env.

Two panels: evaluation return and success rate over simulator steps (``env_steps``). One line per
method: the mean over seeds on a common step grid, each run held as a step function from one
evaluation to the next and never past its last evaluation; the band is ± std across seeds. Where
only some seeds reach a step the line turns dotted. The paper's final number for a method is a
dashed tick at the right edge in its colour; pre-training data is a dashed vertical line; the
untrained bounds are horizontal reference lines.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.transforms import blended_transform_factory

from results.paper_numbers import (
    BOUND_METHODS,
    IMPLEMENTATIONS,
    KNOWN_TASKS,
    LOWER_BOUND,
    PAPER_METHODS,
    PaperNumbers,
    method_order,
    paper_method_of,
)
from results.stats import final_value
from sold_envs.protocol import Run

FIGSIZE, DPI = (10.0, 4.0), 100  # 1000 x 400 pixels
TICK_WIDTH = 0.03  # of the axes width, per method
BOUND_STYLES = {LOWER_BOUND: ":", "scripted-oracle": "-."}


def method_colors(methods: list[str]) -> dict[str, str]:
    """A fixed colour per method: the paper's four first (an implementation of one takes its colour), then the
    others; the bounds in grey and black."""
    palette = [f"C{i}" for i in range(10)]
    colors: dict[str, str] = {m: palette[i] for i, m in enumerate(PAPER_METHODS)}
    colors.update({m: colors[p] for m, p in IMPLEMENTATIONS.items()})
    others = [m for m in methods if m not in colors and m not in BOUND_METHODS]
    for i, m in enumerate(others):
        colors[m] = palette[(len(PAPER_METHODS) + i) % len(palette)]
    colors.update({LOWER_BOUND: "0.45", "scripted-oracle": "0.1"})
    return colors


def env_file_name(env_id: str) -> str:
    """The path-safe name of an env's plot: ``SOLD/PickDistinct-v0`` -> ``SOLD-PickDistinct-v0.png``."""
    return env_id.replace("/", "-") + ".png"


def _series(run: Run, key: str, offset: int) -> tuple[np.ndarray, np.ndarray]:
    """A run's evaluations as (steps, values), one value per step (the last one written wins)."""
    by_step: dict[int, float] = {}
    for e in run.evals:
        if key == "return":
            by_step[e.env_steps + offset] = e.return_mean
        else:
            by_step[e.env_steps + offset] = np.nan if e.success_rate is None else 100.0 * e.success_rate
    steps = np.array(sorted(by_step), dtype=float)
    return steps, np.array([by_step[int(s)] for s in steps], dtype=float)


def step_on_grid(steps: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """A step function through ``(steps, values)`` read at ``grid``; NaN before the first and after the last step."""
    index = np.searchsorted(steps, grid, side="right") - 1
    out = np.where(index >= 0, values[np.clip(index, 0, None)], np.nan)
    return np.where(grid > steps[-1], np.nan, out)


def seed_curve(runs: list[Run], key: str, offset: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Grid, mean, std (ddof 1, NaN under two seeds) and seed count of one method's runs on one env."""
    series = [_series(r, key, r.info.pretrain_env_steps if offset else 0) for r in runs if r.evals]
    grid = np.unique(np.concatenate([s for s, _ in series]))
    table = np.vstack([step_on_grid(s, v, grid) for s, v in series])
    count = np.sum(~np.isnan(table), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        total = np.nansum(table, axis=0)
        mean = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        dev = np.nansum((table - mean) ** 2, axis=0)
        std = np.where(count > 1, np.sqrt(dev / np.maximum(count - 1, 1)), np.nan)
    return grid, mean, std, count


def _paper_tick(ax, value: float, color: str, slot: int) -> None:
    """A dashed tick at the right edge; each method its own slot, so equal values stay visible."""
    transform = blended_transform_factory(ax.transAxes, ax.transData)
    right = 1.0 - TICK_WIDTH * slot
    ax.plot([right - TICK_WIDTH, right], [value, value], transform=transform, color=color, linestyle="--",
            linewidth=2.2, clip_on=False, zorder=5)  # fmt: skip


def plot_env(
    env_id: str,
    runs: list[Run],
    paper: PaperNumbers,
    preset: str,
    path: str | Path,
    colors: dict[str, str],
    pretrain_offset: bool = False,
) -> Path:
    """Write the two-panel curve plot of one env; returns the path written."""
    grouped: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        grouped[run.info.method].append(run)
    by_method = {m: grouped[m] for m in method_order(set(grouped)) if m in grouped}
    name = KNOWN_TASKS[env_id].name if env_id in KNOWN_TASKS else env_id
    has_success = any(e.success_rate is not None for r in runs for e in r.evals)

    fig = Figure(figsize=FIGSIZE, dpi=DPI)
    FigureCanvasAgg(fig)
    ax_ret, ax_suc = fig.subplots(1, 2)
    panels = (("return", ax_ret, "eval return (mean over episodes)"), ("success", ax_suc, "eval success rate (%)"))
    handles: list[Line2D] = []
    for method, method_runs in by_method.items():
        color = colors.get(method, "C9")
        n = sum(1 for r in method_runs if r.evals)  # seeds with at least one evaluation
        if method in BOUND_METHODS:
            for key, ax, _ in panels:
                finals = [final_value(r, key) for r in method_runs]
                finals = [v for v in finals if v is not None]
                if finals:
                    ax.axhline(float(np.mean(finals)), color=color, linestyle=BOUND_STYLES[method], linewidth=1.2)
            handles.append(Line2D([], [], color=color, linestyle=BOUND_STYLES[method], label=f"{method} (n={n})"))
            continue
        if n == 0:
            continue
        for key, ax, _ in panels:
            if key == "success" and not has_success:
                continue
            grid, mean, std, count = seed_curve(method_runs, key, pretrain_offset)
            full = np.where(count == n, mean, np.nan)
            partial = np.where(count > 0, mean, np.nan)
            ax.step(grid, partial, where="post", color=color, linestyle=":", linewidth=1.2)
            ax.step(grid, full, where="post", color=color, linewidth=1.8, marker=".", markersize=4)
            ax.fill_between(grid, mean - std, mean + std, where=count > 1, step="post", color=color, alpha=0.2,
                            linewidth=0)  # fmt: skip
        handles.append(Line2D([], [], color=color, linewidth=1.8, label=f"{method} (n={n})"))
        for steps in sorted({r.info.pretrain_env_steps for r in method_runs if r.info.pretrain_env_steps > 0}):
            for _, ax, _ in panels:
                ax.axvline(steps, color=color, linestyle="--", linewidth=1.0, alpha=0.8)
            handles.append(Line2D([], [], color=color, linestyle="--", linewidth=1.0,
                                  label=f"{method} pre-training data ({steps:,} steps)"))  # fmt: skip
    marked = 0
    for order, method in enumerate(PAPER_METHODS):  # the paper's numbers are keyed by the paper's method names
        final = paper.final(method, env_id)
        if final is None:
            continue
        metric, value = final
        ax = ax_suc if metric == "success" else ax_ret
        _paper_tick(ax, value, colors.get(method, "C9"), slot=len(PAPER_METHODS) - 1 - order)
        marked += 1
        if not any(paper_method_of(m) == method for m in by_method):
            handles.append(Line2D([], [], color=colors.get(method, "C9"), linestyle="--", linewidth=2.2,
                                  label=f"{PAPER_METHODS.get(method, method)} (paper only)"))  # fmt: skip
    if marked:
        handles.append(Line2D([], [], color="0.3", linestyle="--", linewidth=2.2, label="paper final (right edge)"))

    xlabel = "simulator steps" + (" (+ pre-training data)" if pretrain_offset else "")
    trained = [r for r in runs if r.info.method not in BOUND_METHODS]
    x_max = max([r.info.budget_env_steps + (r.info.pretrain_env_steps if pretrain_offset else 0) for r in trained]
                + [e.env_steps + (r.info.pretrain_env_steps if pretrain_offset else 0) for r in trained
                   for e in r.evals] + [1])  # fmt: skip
    for key, ax, ylabel in panels:
        ax.set_xlim(0, x_max * 1.02)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if key == "success":
            ax.set_ylim(-3, 103)
            if not has_success:
                ax.text(0.5, 0.5, "no success signal", transform=ax.transAxes, ha="center", va="center")
    ax_suc.legend(handles=handles, fontsize=7, loc="best")
    fig.suptitle(f"{name} ({env_id}), preset {preset}: mean ± std over seeds", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.97, bottom=0.13, top=0.88, wspace=0.22)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def plot_curves(
    runs: list[Run], paper: PaperNumbers, preset: str, out_dir: str | Path, pretrain_offset: bool = False
) -> list[Path]:
    """One plot per env that has trained (non-bound) runs; the bounds appear in the plots of their envs."""
    by_env: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        by_env[run.info.env_id].append(run)
    colors = method_colors(sorted({r.info.method for r in runs}))
    order = [t for t in KNOWN_TASKS if t in by_env] + sorted(set(by_env) - set(KNOWN_TASKS))
    written = []
    for env_id in order:
        if all(r.info.method in BOUND_METHODS for r in by_env[env_id]):
            continue
        target = Path(out_dir) / env_file_name(env_id)
        written.append(plot_env(env_id, by_env[env_id], paper, preset, target, colors, pretrain_offset))
    return written
