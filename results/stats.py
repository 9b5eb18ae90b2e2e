"""Per-run final scores and the statistics of a table cell: mean ± std over seeds and IQM with rliable intervals."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from results.paper_numbers import paper_average
from sold_envs.protocol import Run, final_scores

DEFAULT_REPS = 10_000  # bootstrap replications (rliable's own default is 50,000; 10,000 keeps a table ~1 min)
CI_SIZE = 0.95


def final_value(run: Run, metric: str) -> float | None:
    """A run's final score: success rate in percent or mean return, pooled over its last ``FINAL_EVALS`` evals.

    ``None`` when the run has no evaluation yet or no success signal (never a zero).
    """
    scores = final_scores(run)
    if scores is None:
        return None
    if metric == "success":
        rate = scores["success_rate"]
        return None if rate is None else 100.0 * rate
    return float(scores["return_mean"])


@dataclass
class CellStats:
    """Mean ± std (ddof 1, ``None`` for one seed) over the runs of a cell, and its IQM with a 95 % interval."""

    n: int
    mean: float
    std: float | None
    iqm: float
    ci_low: float | None
    ci_high: float | None


def _rliable_iqm(scores: np.ndarray, reps: int, seed: int) -> tuple[float, float, float]:
    """IQM and its stratified-bootstrap percentile interval for a ``(runs, tasks)`` score matrix, via rliable."""
    from rliable import library, metrics

    with warnings.catch_warnings():
        # arch warns that rliable passes ``random_state``; the RandomState still seeds the bootstrap.
        warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
        point, interval = library.get_interval_estimates(
            {"cell": scores},
            lambda x: np.array([metrics.aggregate_iqm(x)]),
            reps=reps,
            confidence_interval_size=CI_SIZE,
            random_state=np.random.RandomState(seed),
        )
    return float(point["cell"][0]), float(interval["cell"][0, 0]), float(interval["cell"][1, 0])


def cell_stats(values: list[float], reps: int = DEFAULT_REPS, seed: int = 0) -> CellStats:
    """Statistics of one task cell from its per-seed final scores.

    The IQM uses scipy's ``trim_mean(x, 0.25)``, which trims ``int(0.25 * n)`` runs from each end: none
    for n < 4, so over the paper's three seeds the IQM equals the mean. The interval needs n >= 2.
    """
    if not values:
        raise ValueError("a cell needs at least one value")
    x = np.asarray(values, dtype=float)
    n = len(x)
    std = float(np.std(x, ddof=1)) if n > 1 else None
    if n > 1:
        iqm, low, high = _rliable_iqm(x.reshape(n, 1), reps, seed)
    else:
        iqm, low, high = float(x[0]), None, None
    return CellStats(n=n, mean=float(x.mean()), std=std, iqm=iqm, ci_low=low, ci_high=high)


@dataclass
class GroupStats:
    """A group row: the paper's average (mean and ddof-0 std of the per-task means) and the pooled IQM."""

    n_tasks: int
    n_runs: int
    mean: float
    std: float
    iqm: float | None  # None where the tasks have unequal numbers of seeds (no runs x tasks matrix)
    ci_low: float | None
    ci_high: float | None


def group_stats(per_task: list[list[float]], reps: int = DEFAULT_REPS, seed: int = 0) -> GroupStats:
    """Statistics of a task group from per-task lists of per-seed scores (every task must have runs).

    The mean ± std follows the paper's average rows (``paper_numbers.paper_average``): mean and
    population std over the per-task means. The IQM pools all runs of the group (runs x tasks),
    stratified bootstrap over runs within each task (rliable), when every task has the same seed count.
    """
    if not per_task or any(not values for values in per_task):
        raise ValueError("every task of a group needs values")
    mean, std = paper_average([math.fsum(v) / len(v) for v in per_task])
    counts = {len(v) for v in per_task}
    iqm = low = high = None
    if len(counts) == 1:
        matrix = np.asarray(per_task, dtype=float).T  # (runs, tasks)
        if matrix.shape[0] > 1:
            iqm, low, high = _rliable_iqm(matrix, reps, seed)
        else:
            from rliable import metrics

            iqm = float(metrics.aggregate_iqm(matrix))
    return GroupStats(
        n_tasks=len(per_task),
        n_runs=sum(len(v) for v in per_task),
        mean=mean,
        std=std,
        iqm=iqm,
        ci_low=low,
        ci_high=high,
    )
