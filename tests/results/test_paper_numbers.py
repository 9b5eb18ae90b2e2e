"""results/paper/*.csv hold the paper's Table 1 and section 4.3 numbers (checked against the .tex when it is here)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

import sold_envs
from results.paper_numbers import (
    GROUPS,
    NON_OBJECT_CENTRIC_TASKS,
    PAPER_METHODS,
    TABLE1_TASKS,
    load_paper_numbers,
    paper_average,
)

ROOT = Path(__file__).resolve().parents[2]
# The paper lives beside the checkout (../shared/paper), which not every machine has.
TEX = Path(os.environ.get("SOLD_PAPER_TEX", ROOT.parent / "shared" / "paper" / "sold-icml2025.tex"))


@pytest.fixture(scope="module")
def paper():
    return load_paper_numbers()


def test_hand_checked_values(paper) -> None:
    assert paper.table1[("sold", "SOLD/ReachSpecific-v0")] == (97.9, 0.0)
    assert paper.table1[("dreamerv3", "SOLD/PushSpecific-v0")] == (97.1, 1.0)
    assert paper.table1[("sold-wo-oce", "SOLD/PickSpecific-v0")] == (22.9, 11.0)
    assert paper.table1[("tdmpc2", "SOLD/ReachDistinct-v0")] == (31.4, 3.0)
    assert paper.table1[("dreamerv3", "SOLD/PickDistinct-v0")] == (33.9, 36.0)
    assert paper.table1[("sold", "SOLD/ReachDistinctGroups-v0")] == (69.6, 2.0)
    assert paper.averages[("sold", "distinct")] == (74.6, 13.0)
    assert paper.averages[("tdmpc2", "specific")] == (84.2, 9.0)
    assert len(paper.table1) == 8 * 4 and len(paper.averages) == 2 * 4


def test_average_rows_recompute_from_the_task_rows(paper) -> None:
    """The printed averages are the mean and the population std (ddof 0) of the four per-task means."""
    for group in ("specific", "distinct"):
        for method in PAPER_METHODS:
            means = [paper.table1[(method, env_id)][0] for env_id in GROUPS[group][1]]
            mean, std = paper_average(means)
            printed_mean, printed_std = paper.averages[(method, group)]
            assert abs(mean - printed_mean) <= 0.05 + 1e-9, (group, method, mean)  # e.g. 84.25 printed as 84.2
            assert round(std) == printed_std, (group, method, std)


def test_non_object_centric_numbers(paper) -> None:
    assert paper.non_object_centric == {
        ("sold", "SOLD/MW-ButtonPress-v0"): ("success", 100.0),
        ("sold", "SOLD/MW-Hammer-v0"): ("success", 100.0),
        ("sold", "SOLD/DMC-CartpoleBalance-v0"): ("return", 497.0),
        ("sold", "SOLD/DMC-FingerSpin-v0"): ("return", 645.0),
    }
    assert paper.final("sold", "SOLD/DMC-FingerSpin-v0") == ("return", 645.0)
    assert paper.final("sold", "SOLD/PickDistinct-v0") == ("success", 56.4)
    assert paper.final("random", "SOLD/PickDistinct-v0") is None


def test_task_ids_are_registered_in_the_papers_order() -> None:
    assert [t.env_id for t in TABLE1_TASKS] == [t.id for t in sold_envs.list_tasks()]
    assert [t.name for t in TABLE1_TASKS] == [t.paper_name for t in sold_envs.list_tasks()]
    wrappers = {w.id for w in sold_envs.list_wrappers()}
    assert {t.env_id for t in NON_OBJECT_CENTRIC_TASKS} <= wrappers


@pytest.mark.skipif(not TEX.exists(), reason=f"the paper's source is not at {TEX}")
def test_csv_equals_the_tex_table(paper) -> None:
    text = TEX.read_text()
    start = text.index(r"\label{table:success_rates}")
    table = text[start : text.index(r"\end{table}", start)]
    cell = re.compile(r"\$(?:\\bm\{)?([\d.]+)\}?\$\s*\\scriptsize\{\\raisebox\{1pt\}\{\$\\pm\s*([\d.]+)\$\}\}")
    rows = []
    for line in table.splitlines():
        label = line.split("&")[0].strip()
        if "&" in line and label not in (r"\bf Task", "") and r"\bf" not in label:
            rows.append((label, [(float(m), float(s)) for m, s in cell.findall(line)]))
    labels = [label for label, _ in rows]
    average = r"\textbf{Average}"
    assert labels == ["Reach", "Reach-Rel.", "Push", "Pick", average, "Reach", "Reach-Gr.", "Push", "Pick", average]
    keys = [(g, t.env_id) for g in ("specific", "distinct") for t in TABLE1_TASKS if t.group == g]
    keys.insert(4, ("specific", None))
    keys.append(("distinct", None))
    for (group, env_id), (_, values) in zip(keys, rows, strict=True):
        assert len(values) == 4
        for method, value in zip(PAPER_METHODS, values, strict=True):
            expected = paper.table1[(method, env_id)] if env_id else paper.averages[(method, group)]
            assert value == expected, (method, env_id or group)

    assert re.search(r"\$100\\%\$ success rate on both the \\textit\{Button-Press\} and \\textit\{Hammer\}", text)
    returns = re.search(r"\\textit\{Cartpole-Balance\} and \\textit\{Finger-Spin\} tasks, SOLD achieves returns of "
                        r"\$(\d+)\$ and \$(\d+)\$", text)  # fmt: skip
    assert returns and (float(returns[1]), float(returns[2])) == (
        paper.non_object_centric[("sold", "SOLD/DMC-CartpoleBalance-v0")][1],
        paper.non_object_centric[("sold", "SOLD/DMC-FingerSpin-v0")][1],
    )
