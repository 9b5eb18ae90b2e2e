"""Table 1 (paper ``table:success_rates``) from runs of one preset, with the paper's numbers beside it.

Rows are the eight tasks in the paper's order with its Specific and Distinct averages, an all-eight
row, then the non-object-centric envs and any other env that has runs. A cell without runs is a gap
("–" in Markdown, empty in CSV), never a zero.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

from results.collect import check_comparable, is_bound
from results.paper_numbers import (
    GROUPS,
    KNOWN_TASKS,
    LOWER_BOUND,
    NON_OBJECT_CENTRIC_TASKS,
    PAPER_METHODS,
    TABLE1_TASKS,
    UPPER_BOUND,
    PaperNumbers,
    method_order,
    paper_average,
)
from results.stats import DEFAULT_REPS, CellStats, GroupStats, cell_stats, final_value, group_stats
from sold_envs.protocol import FINAL_EVALS, Run, final_scores, relative_path

GAP = "–"
SHORT = "†"  # marks a cell with a run whose last evaluation is short of its budget (kept with include_short)
CSV_COLUMNS = (
    "preset", "section", "task", "env_id", "group", "metric", "method", "n_seeds", "n_tasks",
    "mean", "std", "iqm", "ci_low", "ci_high", "paper_mean", "paper_std", "budget_env_steps", "short_of_budget",
)  # fmt: skip
SECTIONS = {
    "specific": "Specific tasks (paper Table 1, top)",
    "distinct": "Distinct tasks (paper Table 1, bottom)",
    "all": "All eight tasks (not in the paper)",
    "non_object_centric": "Non-object-centric tasks (paper section 4.3)",
    "other": "Other environments",
}


@dataclass
class Row:
    """One table row: a task (``env_id`` set) or a group (``env_id`` empty), with a cell per method."""

    section: str
    label: str
    env_id: str
    group: str
    metric: str
    cells: dict[str, CellStats | GroupStats] = field(default_factory=dict)
    paper: dict[str, tuple[float, float | None]] = field(default_factory=dict)
    env_ids: tuple[str, ...] = ()  # the task's env id, or the group's
    short: set[str] = field(default_factory=set)  # methods with a run short of budget in this row
    budgets: dict[str, int] = field(default_factory=dict)  # per method, for task rows


@dataclass
class Table:
    """Table 1 for one preset."""

    preset: str
    methods: list[str]
    rows: list[Row]
    hardware: dict[str, list[str]]
    budgets: dict[str, list[int]]
    pretrain: dict[str, list[int]]
    bound_presets: list[str]
    notes: list[str]
    reps: int
    n_runs: int
    ran: set[tuple[str, str]] = field(default_factory=set)  # (method, env_id) pairs with runs

    def has_runs(self, method: str, row: Row) -> bool:
        """Whether ``method`` has runs on the task of ``row`` or on any task of its group."""
        return any((method, env_id) in self.ran for env_id in row.env_ids)


def _metric_of(env_id: str, runs: list[Run]) -> str:
    if env_id in KNOWN_TASKS:
        return KNOWN_TASKS[env_id].metric
    scores = [final_scores(r) for r in runs]
    has_success = any(s is not None and s["success_rate"] is not None for s in scores)
    return "success" if has_success else "return"


def build_table(
    runs: list[Run],
    paper: PaperNumbers,
    preset: str,
    reps: int = DEFAULT_REPS,
    seed: int = 0,
    include_short: bool = False,
    notes: list[str] | None = None,
) -> Table:
    """Table 1 from the runs of one preset (the bounds included); refuses incomparable seeds of a cell.

    A run whose last evaluation is short of its budget is left out of the means and listed in the notes,
    or kept and marked with ``SHORT`` where ``include_short``. ``notes`` are put first (e.g. from
    ``select_comparable``).
    """
    check_comparable(runs)
    notes = list(notes or [])
    by_cell: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for run in runs:
        by_cell[(run.info.method, run.info.env_id)].append(run)
    env_runs: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        env_runs[run.info.env_id].append(run)
    methods = method_order({r.info.method for r in runs})

    values: dict[tuple[str, str], list[float]] = {}
    short: set[tuple[str, str]] = set()
    budget_of: dict[tuple[str, str], int] = {}
    for (method, env_id), cell in sorted(by_cell.items()):
        metric = _metric_of(env_id, env_runs[env_id])
        got = []
        for run in sorted(cell, key=lambda r: r.info.seed):
            value = final_value(run, metric)
            if value is None:
                why = "no evaluation yet" if not run.evals else f"no {metric} signal"
                notes.append(f"{method} on {env_id} seed {run.info.seed}: {why}, left out ({relative_path(run.path)})")
                continue
            last = run.evals[-1].env_steps
            if last < run.info.budget_env_steps:
                where = (
                    f"{method} on {env_id} seed {run.info.seed}: last evaluation at {last:,} of "
                    f"{run.info.budget_env_steps:,} simulator steps (still running or stopped early)"
                )
                if not include_short:
                    where += f"; pass --include-short to keep it ({relative_path(run.path)})"
                    notes.append(f"left out of the means, {where}")
                    continue
                short.add((method, env_id))
                notes.append(f"{SHORT} {where}")
            got.append(value)
        budget_of[(method, env_id)] = cell[0].info.budget_env_steps
        if got:
            values[(method, env_id)] = got

    rows: list[Row] = []
    for group in ("specific", "distinct"):
        for task in (t for t in TABLE1_TASKS if t.group == group):
            rows.append(_task_row(group, task.name, task.env_id, group, "success", methods, values, paper, reps, seed))
        rows.append(_group_row(group, group, methods, values, paper, reps, seed, notes))
    rows.append(_group_row("all", "all", methods, values, paper, reps, seed, notes))
    for task in NON_OBJECT_CENTRIC_TASKS:
        if task.env_id in env_runs:
            rows.append(_task_row("non_object_centric", task.name, task.env_id, "non_object_centric", task.metric,
                                  methods, values, paper, reps, seed))  # fmt: skip
    for env_id in sorted(set(env_runs) - set(KNOWN_TASKS)):
        rows.append(_task_row("other", env_id, env_id, "other", _metric_of(env_id, env_runs[env_id]),
                              methods, values, paper, reps, seed))  # fmt: skip
    for row in rows:
        row.short = {m for m in methods if any((m, e) in short for e in row.env_ids)}
        if row.env_id:
            row.budgets = {m: budget_of[(m, row.env_id)] for m in methods if (m, row.env_id) in budget_of}

    hardware: dict[str, set[str]] = defaultdict(set)
    budgets: dict[str, set[int]] = defaultdict(set)
    pretrain: dict[str, set[int]] = defaultdict(set)
    for run in runs:
        hardware[run.info.method].add(f"{run.info.device or 'unknown device'} on {run.info.host or 'unknown host'}")
        budgets[run.info.method].add(run.info.budget_env_steps)
        pretrain[run.info.method].add(run.info.pretrain_env_steps)
    bound_presets = sorted({r.info.preset or "unspecified" for r in runs if is_bound(r)})
    return Table(
        preset=preset,
        methods=[m for m in methods if m in hardware or m in PAPER_METHODS],
        rows=rows,
        hardware={m: sorted(v) for m, v in hardware.items()},
        budgets={m: sorted(v) for m, v in budgets.items()},
        pretrain={m: sorted(v) for m, v in pretrain.items()},
        bound_presets=bound_presets,
        notes=notes,
        reps=reps,
        n_runs=len(runs),
        ran=set(by_cell),
    )


def _task_row(
    section: str,
    label: str,
    env_id: str,
    group: str,
    metric: str,
    methods: list[str],
    values: dict[tuple[str, str], list[float]],
    paper: PaperNumbers,
    reps: int,
    seed: int,
) -> Row:
    row = Row(section=section, label=label, env_id=env_id, group=group, metric=metric, env_ids=(env_id,))
    for method in methods:
        if (method, env_id) in values:
            row.cells[method] = cell_stats(values[(method, env_id)], reps=reps, seed=seed)
        if (method, env_id) in paper.table1:
            row.paper[method] = paper.table1[(method, env_id)]
        elif (method, env_id) in paper.non_object_centric:
            row.paper[method] = (paper.non_object_centric[(method, env_id)][1], None)
    return row


def _group_row(
    section: str,
    group: str,
    methods: list[str],
    values: dict[tuple[str, str], list[float]],
    paper: PaperNumbers,
    reps: int,
    seed: int,
    notes: list[str],
) -> Row:
    label, env_ids = GROUPS[group]
    row = Row(section=section, label=label, env_id="", group=group, metric="success", env_ids=env_ids)
    for method in methods:
        per_task = [values.get((method, env_id)) for env_id in env_ids]
        have = [v for v in per_task if v]
        if len(have) == len(env_ids):
            row.cells[method] = group_stats(have, reps=reps, seed=seed)
            if row.cells[method].iqm is None:
                notes.append(f"{method} {label}: unequal seeds per task, so no runs x tasks matrix and no IQM")
        elif have:
            notes.append(f"{method} {label}: {len(have)} of {len(env_ids)} tasks have runs, so no average")
        if (method, group) in paper.averages:
            row.paper[method] = paper.averages[(method, group)]
    return row


def _fmt(x: float | None, digits: int = 1) -> str:
    return GAP if x is None else f"{x:.{digits}f}"


def _mean_cell(stats: CellStats | GroupStats | None, short: bool) -> str:
    if stats is None:
        return GAP
    n = stats.n_runs if isinstance(stats, GroupStats) else stats.n
    text = f"{stats.mean:.1f}" if stats.std is None else f"{stats.mean:.1f} ± {stats.std:.1f}"
    return f"{text} (n={n}){' ' + SHORT if short else ''}"


def _iqm_cell(stats: CellStats | GroupStats | None) -> str:
    if stats is None or stats.iqm is None:
        return GAP
    if stats.ci_low is None:
        return f"{stats.iqm:.1f}"
    return f"{stats.iqm:.1f} [{stats.ci_low:.1f}, {stats.ci_high:.1f}]"


def _paper_cell(value: tuple[float, float | None] | None) -> str:
    if value is None:
        return GAP
    mean, std = value
    return f"{mean:g}" if std is None else f"{mean:.1f} ± {std:.0f}"


def caption(table: Table) -> str:
    """What produced the table: preset, hardware, budgets, scoring, and the paper-scale warning."""
    lines = [f"# Table 1 — preset `{table.preset}`", ""]
    if table.preset != "paper":
        lines.append(
            f"**Not paper-scale results.** These are `{table.preset}`-preset runs; the paper trained at "
            "its own scale on GPUs. The *(paper)* columns are the paper's Table 1 and section 4.3, shown for "
            "reference only."
        )
    else:
        lines.append("Runs of the `paper` preset. The *(paper)* columns are the paper's numbers, for reference.")
    lines.append("")
    ran = [m for m in table.methods if m in table.hardware]
    if ran:
        lines.append("- Hardware: " + "; ".join(f"{m}: {', '.join(table.hardware[m])}" for m in ran) + ".")
        lines.append(
            "- Budget (simulator steps): "
            + "; ".join(f"{m}: {', '.join(f'{b:,}' for b in table.budgets[m])}" for m in ran)
            + "."
        )
        pre = [m for m in ran if any(table.pretrain[m])]
        if pre:
            lines.append(
                "- Pre-training data (simulator steps): "
                + "; ".join(f"{m}: {', '.join(f'{b:,}' for b in table.pretrain[m])}" for m in pre)
                + "."
            )
    else:
        lines.append("- No runs: only the paper's numbers.")
    if table.bound_presets:
        lines.append(
            f"- `{LOWER_BOUND}` / `{UPPER_BOUND}` are untrained bounds (budget 0), shown in every preset's table; "
            f"their runs' presets: {', '.join(table.bound_presets)}."
        )
    lines += [
        f"- Final score per run: success (%) at the last agent step, pooled over the episodes of its last "
        f"{FINAL_EVALS} evaluations (`sold_envs.protocol.final_scores`); return for DMC.",
        "- *mean ± std (n)*: over seeds, std with ddof 1 (none for one seed), n = seeds. Average rows follow "
        "the paper: the mean and the population std (ddof 0) of the per-task means, n = runs pooled.",
        f"- *IQM [95 % CI]*: interquartile mean with a percentile stratified-bootstrap interval (rliable, "
        f"{table.reps:,} replications). For one task with three seeds the IQM equals the mean (scipy's "
        "trim_mean cuts int(0.25·n) runs per end, none for n < 4); the group rows pool runs × tasks.",
        f"- {GAP}: no runs (a gap, not a zero). {SHORT}: a run short of its budget, kept with --include-short "
        "(without it such runs are left out of the means and listed in the notes).",
        "",
    ]
    return "\n".join(lines)


def _section_methods(table: Table, rows: list[Row]) -> tuple[list[str], list[str]]:
    """Methods with run columns, and methods with paper columns, for one section."""
    with_runs = [m for m in table.methods if any(table.has_runs(m, r) for r in rows)]
    with_paper = [m for m in table.methods if any(m in r.paper for r in rows)]
    return with_runs, with_paper


def render_markdown(table: Table) -> str:
    """The table as Markdown: a caption, one table per section, and the notes."""
    parts = [caption(table)]
    for section, title in SECTIONS.items():
        rows = [r for r in table.rows if r.section == section]
        if not rows:
            continue
        with_runs, with_paper = _section_methods(table, rows)
        if section in ("all", "non_object_centric", "other") and not with_runs:
            continue
        header = ["Task"] + (["Metric"] if section in ("non_object_centric", "other") else [])
        for m in table.methods:
            if m in with_runs:
                header += [f"`{m}`", f"`{m}` IQM [95 % CI]"]
            if m in with_paper:
                header.append(f"{PAPER_METHODS[m]} (paper)")
        lines = [f"## {title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for row in rows:
            label = f"*{row.label}*" if not row.env_id else row.label
            cells = [label] + ([row.metric] if section in ("non_object_centric", "other") else [])
            for m in table.methods:
                if m in with_runs:
                    cells += [_mean_cell(row.cells.get(m), m in row.short), _iqm_cell(row.cells.get(m))]
                if m in with_paper:
                    cells.append(_paper_cell(row.paper.get(m)))
            lines.append("| " + " | ".join(cells) + " |")
        parts.append("\n".join(lines) + "\n")
    if table.notes:
        parts.append("## Notes\n\n" + "\n".join(f"- {n}" for n in table.notes) + "\n")
    return "\n".join(parts)


def csv_rows(table: Table) -> list[dict[str, object]]:
    """One row per (table row, method) with runs or paper numbers; gaps are empty strings."""
    out = []
    for row in table.rows:
        for m in table.methods:
            stats = row.cells.get(m)
            if stats is None and m not in row.paper and not table.has_runs(m, row):
                continue
            paper = row.paper.get(m)
            n_seeds = 0 if stats is None else (stats.n_runs if isinstance(stats, GroupStats) else stats.n)
            n_tasks = "" if stats is None else (stats.n_tasks if isinstance(stats, GroupStats) else 1)
            out.append({
                "preset": table.preset,
                "section": row.section,
                "task": row.label,
                "env_id": row.env_id,
                "group": row.group,
                "metric": row.metric,
                "method": m,
                "n_seeds": n_seeds,
                "n_tasks": n_tasks,
                "mean": "" if stats is None else stats.mean,
                "std": "" if stats is None or stats.std is None else stats.std,
                "iqm": "" if stats is None or stats.iqm is None else stats.iqm,
                "ci_low": "" if stats is None or stats.ci_low is None else stats.ci_low,
                "ci_high": "" if stats is None or stats.ci_high is None else stats.ci_high,
                "paper_mean": "" if paper is None else paper[0],
                "paper_std": "" if paper is None or paper[1] is None else paper[1],
                "budget_env_steps": row.budgets.get(m, ""),
                "short_of_budget": (m in row.short) if table.has_runs(m, row) else "",
            })  # fmt: skip
    return out


def write_csv(rows: list[dict[str, object]], path: str | Path) -> None:
    """Write ``csv_rows`` output with the fixed ``CSV_COLUMNS`` header."""
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


def render_paper_table(paper: PaperNumbers) -> str:
    """The paper's Table 1 alone, from ``results/paper/table1.csv``, with its average rows recomputed beside them."""
    lines = [
        "# Table 1 of the paper (reference numbers)",
        "",
        "SOLD, ICML 2025, Table `table:success_rates`: final success rates (%), mean ± std over 3 seeds, as printed "
        "(stds rounded to integers). *recomputed*: the average rows from the per-task means, mean and population "
        "std (ddof 0) over the four tasks, which is how the printed averages come out.",
        "",
    ]
    header = ["Task", *(f"{label}" for label in PAPER_METHODS.values())]
    for group in ("specific", "distinct"):
        lines += [f"## {SECTIONS[group]}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        tasks = [t for t in TABLE1_TASKS if t.group == group]
        for task in tasks:
            cells = [_paper_cell(paper.table1.get((m, task.env_id))) for m in PAPER_METHODS]
            lines.append("| " + " | ".join([task.name, *cells]) + " |")
        label = GROUPS[group][0]
        cells = [_paper_cell(paper.averages.get((m, group))) for m in PAPER_METHODS]
        lines.append("| " + " | ".join([f"*{label}*", *cells]) + " |")
        recomputed = []
        for m in PAPER_METHODS:
            means = [paper.table1[(m, t.env_id)][0] for t in tasks if (m, t.env_id) in paper.table1]
            recomputed.append(GAP if len(means) < len(tasks) else "{:.2f} ± {:.1f}".format(*paper_average(means)))
        lines.append("| " + " | ".join([f"*{label}, recomputed*", *recomputed]) + " |")
        lines.append("")
    if paper.non_object_centric:
        lines += ["## Non-object-centric tasks (paper section 4.3, SOLD only)", "", "| Env | Metric | SOLD |",
                  "|---|---|---|"]  # fmt: skip
        for (method, env_id), (metric, value) in paper.non_object_centric.items():
            unit = " %" if metric == "success" else ""
            lines.append(f"| {env_id} | {metric} | {value:g}{unit} |" if method == "sold" else f"| {env_id} ({method}) "
                         f"| {metric} | {value:g}{unit} |")  # fmt: skip
        lines.append("")
    return "\n".join(lines)
