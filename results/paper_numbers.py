"""The paper's reference numbers (``results/paper/*.csv``) and the task layout of its Table 1.

Source: SOLD (ICML 2025), Table ``table:success_rates`` and section 4.3; ``results/paper/README.md``
cites the lines. Success rates are in percent, returns are episode returns.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

PAPER_DIR = Path(__file__).resolve().parent / "paper"


@dataclass(frozen=True)
class Task:
    """One row of a results table: an env id, its paper name, its group and its metric."""

    env_id: str
    name: str
    group: str  # 'specific', 'distinct' or 'non_object_centric'
    metric: str  # 'success' (percent) or 'return'


# Table 1 in the paper's order: the Specific half, then the Distinct half.
TABLE1_TASKS: tuple[Task, ...] = (
    Task("SOLD/ReachSpecific-v0", "Reach-Specific", "specific", "success"),
    Task("SOLD/ReachSpecificRelative-v0", "Reach-Specific-Relative", "specific", "success"),
    Task("SOLD/PushSpecific-v0", "Push-Specific", "specific", "success"),
    Task("SOLD/PickSpecific-v0", "Pick-Specific", "specific", "success"),
    Task("SOLD/ReachDistinct-v0", "Reach-Distinct", "distinct", "success"),
    Task("SOLD/ReachDistinctGroups-v0", "Reach-Distinct-Groups", "distinct", "success"),
    Task("SOLD/PushDistinct-v0", "Push-Distinct", "distinct", "success"),
    Task("SOLD/PickDistinct-v0", "Pick-Distinct", "distinct", "success"),
)

# Section 4.3 (Generalization to Non-Object-Centric Tasks).
NON_OBJECT_CENTRIC_TASKS: tuple[Task, ...] = (
    Task("SOLD/MW-ButtonPress-v0", "Button-Press", "non_object_centric", "success"),
    Task("SOLD/MW-Hammer-v0", "Hammer", "non_object_centric", "success"),
    Task("SOLD/DMC-CartpoleBalance-v0", "Cartpole-Balance", "non_object_centric", "return"),
    Task("SOLD/DMC-FingerSpin-v0", "Finger-Spin", "non_object_centric", "return"),
)

KNOWN_TASKS: dict[str, Task] = {t.env_id: t for t in (*TABLE1_TASKS, *NON_OBJECT_CENTRIC_TASKS)}

# Group rows: the paper's two averages, plus all eight tasks (baselines.md §6; not in the paper).
GROUPS: dict[str, tuple[str, tuple[str, ...]]] = {
    "specific": ("Specific average", tuple(t.env_id for t in TABLE1_TASKS if t.group == "specific")),
    "distinct": ("Distinct average", tuple(t.env_id for t in TABLE1_TASKS if t.group == "distinct")),
    "all": ("All eight", tuple(t.env_id for t in TABLE1_TASKS)),
}

# The paper's columns, in its order, keyed by the paper's method names, and the paper's labels.
PAPER_METHODS: dict[str, str] = {
    "dreamerv3": "DreamerV3",
    "tdmpc2": "TD-MPC2",
    "sold-wo-oce": "w/o OCE",
    "sold": "SOLD",
}
# Our runs name the implementation where it is not ours (run.json ``method``): the paper method each implements.
IMPLEMENTATIONS: dict[str, str] = {"dreamerv3-sheeprl": "dreamerv3"}
# Untrained bounds (results/bounds.py): budget 0, one evaluation; shown as reference columns and lines.
LOWER_BOUND, UPPER_BOUND = "random", "scripted-oracle"
BOUND_METHODS: tuple[str, ...] = (LOWER_BOUND, UPPER_BOUND)


def paper_method_of(method: str) -> str | None:
    """The paper's method a run's method is (``dreamerv3-sheeprl`` → ``dreamerv3``), or ``None``."""
    if method in PAPER_METHODS:
        return method
    return IMPLEMENTATIONS.get(method)


def method_order(methods: set[str]) -> list[str]:
    """Column order: random first, then per paper method (always, in the paper's order) the implementations of
    it that have runs followed by the paper method itself, then other methods by name, the oracle last."""
    ordered = [LOWER_BOUND] if LOWER_BOUND in methods else []
    for paper_method in PAPER_METHODS:
        ordered += sorted(m for m in methods if m != paper_method and IMPLEMENTATIONS.get(m) == paper_method)
        ordered.append(paper_method)
    ordered += sorted(m for m in methods if m not in ordered and m not in (LOWER_BOUND, UPPER_BOUND))
    return ordered + ([UPPER_BOUND] if UPPER_BOUND in methods else [])


TABLE1_COLUMNS = ("task", "env_id", "group", "method", "mean", "std")
NON_OBJECT_CENTRIC_COLUMNS = ("env_id", "method", "metric", "value")


@dataclass
class PaperNumbers:
    """The paper's numbers keyed by our method names.

    ``table1[(method, env_id)]`` and ``averages[(method, group)]`` are ``(mean, std)`` in percent as
    printed (means to 0.1, stds rounded to integers); ``non_object_centric[(method, env_id)]`` is
    ``(metric, value)``.
    """

    table1: dict[tuple[str, str], tuple[float, float]] = field(default_factory=dict)
    averages: dict[tuple[str, str], tuple[float, float]] = field(default_factory=dict)
    non_object_centric: dict[tuple[str, str], tuple[str, float]] = field(default_factory=dict)

    def final(self, method: str, env_id: str) -> tuple[str, float] | None:
        """The paper's final number for a method on an env as ``(metric, value)``, or ``None``."""
        if (method, env_id) in self.table1:
            return "success", self.table1[(method, env_id)][0]
        return self.non_object_centric.get((method, env_id))


def _read_csv(path: Path, columns: tuple[str, ...]) -> list[dict[str, str]]:
    if not path.exists():
        raise FileNotFoundError(f"{path}: paper numbers not found")
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != columns:
            raise ValueError(f"{path}: expected columns {list(columns)}, got {reader.fieldnames}")
        return list(reader)


def load_paper_numbers(paper_dir: str | Path = PAPER_DIR) -> PaperNumbers:
    """Read ``table1.csv`` and ``non_object_centric.csv`` from ``paper_dir``."""
    paper_dir = Path(paper_dir)
    numbers = PaperNumbers()
    path = paper_dir / "table1.csv"
    for line, row in enumerate(_read_csv(path, TABLE1_COLUMNS), start=2):
        value = (float(row["mean"]), float(row["std"]))
        if row["group"] not in ("specific", "distinct"):
            raise ValueError(f"{path}:{line}: group must be 'specific' or 'distinct', got {row['group']!r}")
        if row["env_id"]:
            if row["env_id"] not in KNOWN_TASKS:
                raise ValueError(f"{path}:{line}: unknown env_id {row['env_id']!r}")
            numbers.table1[(row["method"], row["env_id"])] = value
        else:  # the paper's printed average row of the group
            numbers.averages[(row["method"], row["group"])] = value
    path = paper_dir / "non_object_centric.csv"
    for line, row in enumerate(_read_csv(path, NON_OBJECT_CENTRIC_COLUMNS), start=2):
        if row["metric"] not in ("success", "return"):
            raise ValueError(f"{path}:{line}: metric must be 'success' or 'return', got {row['metric']!r}")
        numbers.non_object_centric[(row["method"], row["env_id"])] = (row["metric"], float(row["value"]))
    return numbers


def paper_average(task_means: list[float]) -> tuple[float, float]:
    """A group row as the paper computes it: mean and population std (ddof 0) of the per-task means.

    Reproduced from the printed rows: e.g. DreamerV3 Specific (87.4, 45.6, 97.1, 96.7) gives 81.7 and
    21.2 with ddof 0 (24.5 with ddof 1); all eight printed averages match ddof 0 over tasks.
    """
    if not task_means:
        raise ValueError("no task means")
    mean = math.fsum(task_means) / len(task_means)
    var = math.fsum((x - mean) ** 2 for x in task_means) / len(task_means)
    return mean, math.sqrt(var)
