"""``python -m results.aggregate`` on synthetic runs written with ``RunWriter``, with scores known by hand."""

from __future__ import annotations

import csv
import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

# In an environment meant for the results scripts a missing dependency is an error, elsewhere a skip.
for _module in ("rliable", "matplotlib"):
    if "results" in os.environ.get("SOLD_REQUIRE_EXTRAS", "").split(","):
        importlib.import_module(_module)
    else:
        pytest.importorskip(_module, reason="needs results/requirements.txt")

from PIL import Image  # noqa: E402

from results.aggregate import main  # noqa: E402
from results.collect import AggregationError, find_run_dirs, load_runs  # noqa: E402
from results.curves import FIGSIZE, step_on_grid  # noqa: E402
from results.paper_numbers import TABLE1_TASKS  # noqa: E402
from sold_envs.protocol import EvalProtocol, EvalRecord, RunInfo, RunWriter, config_sha256, run_dir_for  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SPECIFIC = [t.env_id for t in TABLE1_TASKS if t.group == "specific"]
REPS = 200  # bootstrap replications: enough to check the interval's shape, fast


def make_run(
    root: Path,
    method: str,
    env_id: str,
    seed: int,
    success: float | None,
    *,
    preset: str | None = "small",
    budget: int = 9_000,
    n_evals: int = 4,
    every: int = 3_000,
    n_episodes: int = 10,
    pretrain: int = 0,
    protocol: EvalProtocol | None = None,
    device: str = "cpu",
    config: dict | None = None,
) -> Path:
    """A run whose last three evaluations (the pooled FINAL_EVALS) each have final success ``success`` (%).

    The first evaluations succeed never, so a wrong pooling shows; ``success=None`` is an env without a
    success signal, with returns equal to the step count / 1000.
    """
    path = run_dir_for(root / (preset or "none"), method, env_id, seed)
    writer = RunWriter(path)
    writer.write_run_info(
        RunInfo(
            method=method,
            method_version="test",
            env_id=env_id,
            seed=seed,
            action_repeat=2,
            episode_length=25,
            observation_shape=[64, 64, 3],
            budget_env_steps=budget,
            config=config or {},
            config_sha256=config_sha256(config or {}),
            sold_envs_version="0.1.0",
            preset=preset,
            pretrain_env_steps=pretrain,
            eval_protocol=protocol or EvalProtocol(every_env_steps=every, n_episodes=n_episodes),
            host="test-host",
            device=device,
        )
    )
    for i in range(n_evals):
        steps = i * every
        if success is None:
            finals = anys = None
        else:
            k = round(success * n_episodes / 100) if i >= n_evals - 3 else 0
            finals = [j < k for j in range(n_episodes)]
            anys = list(finals)
        returns = [steps / 1000 + seed] * n_episodes
        writer.eval(EvalRecord.from_episodes(steps, returns, finals, anys, wall_time=float(i)))
    return path


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def cell(rows: list[dict[str, str]], method: str, task: str) -> dict[str, str]:
    found = [r for r in rows if r["method"] == method and r["task"] == task]
    assert len(found) == 1, (method, task, found)
    return found[0]


# Specific tasks x 3 seeds of 'sold', in %: sorted 0 0 0 50 50 60 60 70 70 100 100 100, so the IQM
# (trim 3 of 12 per end) is the mean of 50 50 60 60 70 70 = 60 while the plain mean is 55.
GROUP_SCORES = {SPECIFIC[0]: [0, 0, 0], SPECIFIC[1]: [50, 50, 60], SPECIFIC[2]: [60, 70, 70], SPECIFIC[3]: [100] * 3}


@pytest.fixture
def group_runs(tmp_path: Path) -> Path:
    for env_id, scores in GROUP_SCORES.items():
        for seed, score in enumerate(scores):
            make_run(tmp_path / "runs", "sold", env_id, seed, score)
    return tmp_path / "runs"


def test_known_means_stds_and_iqm(group_runs: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert main([str(group_runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 0
    rows = read_csv(out / "table_small.csv")
    for task in TABLE1_TASKS[:4]:
        scores = GROUP_SCORES[task.env_id]
        row = cell(rows, "sold", task.name)
        assert int(row["n_seeds"]) == 3
        assert float(row["mean"]) == pytest.approx(np.mean(scores))
        assert float(row["std"]) == pytest.approx(np.std(scores, ddof=1))
        # three seeds: trim_mean(0.25) trims int(0.75) = 0 runs, so the IQM is the mean
        assert float(row["iqm"]) == pytest.approx(np.mean(scores))
        assert row["paper_mean"] != ""
    assert float(cell(rows, "sold", "Pick-Specific")["std"]) == 0.0

    avg = cell(rows, "sold", "Specific average")
    task_means = [np.mean(v) for v in GROUP_SCORES.values()]
    assert float(avg["mean"]) == pytest.approx(55.0)
    assert float(avg["std"]) == pytest.approx(np.std(task_means, ddof=0))  # the paper's average-row std
    assert float(avg["iqm"]) == pytest.approx(60.0)
    assert float(avg["ci_low"]) <= 60.0 <= float(avg["ci_high"])
    assert float(avg["ci_low"]) < float(avg["ci_high"])
    assert int(avg["n_seeds"]) == 12 and int(avg["n_tasks"]) == 4
    assert (float(avg["paper_mean"]), float(avg["paper_std"])) == (89.4, 6.0)

    markdown = (out / "table_small.md").read_text()
    assert "preset `small`" in markdown and "Not paper-scale results" in markdown
    assert "cpu on test-host" in markdown and "9,000" in markdown
    assert "| Push-Specific | 82.8 ± 2 | 75.2 ± 2 |" not in markdown  # paper methods stay in their own columns
    assert "53.3 ± 5.8 (n=3)" in markdown
    assert "55.0 ± 36.0 (n=12)" in markdown and "60.0 [" in markdown
    assert markdown in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["presets"]["small"]["n_runs"] == 12
    assert summary["final_evals"] == 3


def test_missing_seed_and_missing_cells_are_gaps(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    for seed, score in enumerate([40, 60]):  # seed 2 never ran
        make_run(runs, "sold", SPECIFIC[0], seed, score)
    make_run(runs, "tdmpc2", SPECIFIC[2], 0, 30)
    out = tmp_path / "out"
    assert main([str(runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 0
    rows = read_csv(out / "table_small.csv")
    row = cell(rows, "sold", "Reach-Specific")
    assert (row["n_seeds"], float(row["mean"])) == ("2", 50.0)
    assert float(row["std"]) == pytest.approx(np.std([40, 60], ddof=1))
    gap = cell(rows, "sold", "Push-Specific")  # sold has no run here: blank, not 0
    assert (gap["n_seeds"], gap["mean"], gap["std"], gap["iqm"]) == ("0", "", "", "")
    assert gap["paper_mean"] == "82.8"
    assert cell(rows, "tdmpc2", "Reach-Specific")["mean"] == ""
    assert cell(rows, "sold", "Specific average")["mean"] == ""  # 1 of 4 tasks: no average
    single = cell(rows, "tdmpc2", "Push-Specific")
    assert (single["n_seeds"], single["mean"], single["std"], single["ci_low"]) == ("1", "30.0", "", "")

    markdown = (out / "table_small.md").read_text()
    lines = {line.split(" | ")[0].strip("| *"): line for line in markdown.splitlines() if line.startswith("| ")}
    assert "50.0 ± 14.1 (n=2)" in lines["Reach-Specific"]
    assert "30.0 (n=1)" in lines["Push-Specific"]
    assert "0.0" not in lines["Pick-Specific"]  # no runs on Pick-Specific at all
    assert lines["Pick-Specific"].count("–") == 4  # two methods x (mean, IQM)
    assert "1 of 4 tasks have runs" in markdown


def test_unequal_seeds_give_an_average_but_no_group_iqm(group_runs: Path, tmp_path: Path) -> None:
    (group_runs / "small" / "sold" / SPECIFIC[0].replace("/", "-") / "seed2" / "run.json").unlink()
    out = tmp_path / "out"
    assert main([str(group_runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 0
    avg = cell(read_csv(out / "table_small.csv"), "sold", "Specific average")
    assert float(avg["mean"]) == pytest.approx(55.0) and avg["iqm"] == ""
    assert "unequal seeds per task" in (out / "table_small.md").read_text()


def test_malformed_run_is_an_error_naming_the_file(group_runs: Path, tmp_path: Path, capsys) -> None:
    bad = group_runs / "small" / "sold" / SPECIFIC[1].replace("/", "-") / "seed1" / "evals.jsonl"
    with open(bad, "a") as f:
        f.write('{"env_steps": 12000, "n_episodes": 1}\n')
    out = tmp_path / "out"
    assert main([str(group_runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 1
    err = capsys.readouterr().err
    assert f"{bad}:5" in err and "missing fields" in err
    assert not (out / "table_small.md").exists()

    assert main([str(group_runs), "--out", str(out), "--reps", str(REPS), "--no-plots", "--skip-invalid"]) == 0
    assert f"skipped malformed run {bad.parent}" in capsys.readouterr().err
    assert cell(read_csv(out / "table_small.csv"), "sold", "Reach-Specific-Relative")["n_seeds"] == "2"
    summary = json.loads((out / "summary.json").read_text())
    # every path in summary.json is relative to --out, so the folder can be moved or committed
    assert summary["skipped_invalid"][0]["path"] == os.path.relpath(bad.parent, out)
    assert (out / summary["presets"]["small"]["table_md"]).is_file()
    assert all((out / run / "run.json").is_file() for run in summary["presets"]["small"]["runs"])


def test_not_a_run_and_duplicates_are_errors(tmp_path: Path, capsys) -> None:
    assert main([str(tmp_path / "nowhere"), "--out", str(tmp_path / "out")]) == 1
    assert "no such run directory" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main([str(tmp_path / "empty"), "--out", str(tmp_path / "out")]) == 1
    assert "no run.json found" in capsys.readouterr().err
    a = make_run(tmp_path / "a", "sold", SPECIFIC[0], 0, 50)
    b = make_run(tmp_path / "b", "sold", SPECIFIC[0], 0, 60)
    assert main([str(a), str(a.parent), "--out", str(tmp_path / "out"), "--no-plots"]) == 0  # same run twice: fine
    assert main([str(a), str(b), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "duplicate run" in err and str(a) in err and str(b) in err


def test_runs_of_one_method_with_different_configs_are_variants_labelled_by_what_differs(tmp_path, capsys) -> None:
    """Issue 20, item 6: results/sold_small_cpu and results/sold_cpu_recipe are two recipes of sold, seed 0."""
    old, new = {"learn": {"cached_slots": False}, "seed": 0}, {"learn": {"cached_slots": True}, "seed": 0}
    a = make_run(tmp_path / "before", "sold", SPECIFIC[0], 0, 10, config=old)
    b = make_run(tmp_path / "after", "sold", SPECIFIC[0], 0, 90, config=new)
    c = make_run(tmp_path / "after", "sold", SPECIFIC[0], 1, 70, config={**new, "seed": 1})  # a seed: no variant
    out = tmp_path / "out"
    assert main([str(a), str(b), str(c), "--out", str(out), "--no-plots", "--reps", str(REPS)]) == 0
    summary = json.loads((out / "summary.json").read_text())["presets"]["small"]
    assert summary["methods"] == ["sold [learn.cached_slots=false]", "sold [learn.cached_slots=true]"]
    assert any("sold [learn.cached_slots=true] is " in n and "seed1" in n for n in summary["notes"])
    cells = {(r["method"], r["env_id"]): r for r in summary["cells"] if r["env_id"] == SPECIFIC[0]}
    assert cells[("sold [learn.cached_slots=true]", SPECIFIC[0])]["n_seeds"] == 2
    assert cells[("sold [learn.cached_slots=false]", SPECIFIC[0])]["n_seeds"] == 1
    # the same config twice is still a duplicate, named by both files
    d = make_run(tmp_path / "again", "sold", SPECIFIC[0], 0, 50, config=new)
    assert main([str(b), str(d), "--out", str(tmp_path / "out2"), "--no-plots"]) == 1
    err = capsys.readouterr().err
    assert "duplicate run" in err and str(b) in err and str(d) in err


def test_runs_of_one_task_and_seed_on_different_pretrained_checkpoints_are_variants(tmp_path, capsys) -> None:
    """Issue 18: pixel sold on Reach-Specific, seed 0, with the recipe's SAVi and with a better one."""
    a = make_run(tmp_path / "old", "sold", SPECIFIC[0], 0, 10, config={"seed": 0, "savi_checkpoint": "a/savi.pt"})
    b = make_run(tmp_path / "new", "sold", SPECIFIC[0], 0, 30, config={"seed": 0, "savi_checkpoint": "b/savi.pt"})
    # another task's run loads its own task's checkpoint: no variant of the others
    c = make_run(tmp_path / "new", "sold", SPECIFIC[1], 0, 50, config={"seed": 0, "savi_checkpoint": "c/savi.pt"})
    collected = load_runs([a, b, c])
    methods = {(r.info.env_id, str(r.path)): r.info.method for r in collected.runs}
    assert methods[(SPECIFIC[0], str(a))] == "sold [savi_checkpoint=a/savi.pt]"
    assert methods[(SPECIFIC[0], str(b))] == "sold [savi_checkpoint=b/savi.pt]"
    assert methods[(SPECIFIC[1], str(c))] == "sold"
    assert sum("savi_checkpoint=" in n for n in collected.variants) == 2
    # the same checkpoint twice is still a duplicate
    d = make_run(tmp_path / "again", "sold", SPECIFIC[0], 0, 70, config={"seed": 0, "savi_checkpoint": "b/savi.pt"})
    with pytest.raises(AggregationError, match="duplicate run"):
        load_runs([b, d])
    # a further seed that collides with nothing would be pooled with one variant by chance: refused
    e = make_run(tmp_path / "seed1", "sold", SPECIFIC[0], 1, 70, config={"seed": 1, "savi_checkpoint": "b/savi.pt"})
    with pytest.raises(AggregationError, match="pooled with one of them by chance"):
        load_runs([a, b, e])


def test_a_config_entry_added_later_at_its_old_behaviour_is_no_variant(tmp_path) -> None:
    """Runs from before ``loop.pretrain_frames`` / ``savi.slot_gradient`` / ``loop.scripted_every`` (R13)
    behaved as 0 / "full" / 0."""
    old = {"loop": {"seed_steps": 5}, "savi": {"num_slots": 7}}
    new = {
        "loop": {"seed_steps": 5, "pretrain_frames": 0, "scripted_every": 0},
        "savi": {"num_slots": 7, "slot_gradient": "full"},
    }
    other = {"loop": {"seed_steps": 5, "pretrain_frames": 0}, "savi": {"num_slots": 7, "slot_gradient": "last"}}
    a = make_run(tmp_path / "old", "sold-state", SPECIFIC[0], 0, 10, config=old)
    b = make_run(tmp_path / "new", "sold-state", SPECIFIC[1], 0, 90, config=new)
    out = tmp_path / "out"
    assert main([str(a), str(b), "--out", str(out), "--no-plots", "--reps", str(REPS)]) == 0
    assert json.loads((out / "summary.json").read_text())["presets"]["small"]["methods"] == ["sold-state"]
    c = make_run(tmp_path / "other", "sold-state", SPECIFIC[2], 0, 50, config=other)
    assert main([str(a), str(c), "--out", str(out), "--no-plots", "--reps", str(REPS)]) == 0
    methods = json.loads((out / "summary.json").read_text())["presets"]["small"]["methods"]
    assert methods == ['sold-state [savi.slot_gradient="full"]', 'sold-state [savi.slot_gradient="last"]']


# committed runs that a later run of the same seed continued or replaced (results/README.md): the tables
# take the later one, and one seed of a method may appear only once in them
SUPERSEDED = (
    "results/sold_state_reach_family/sold-state/SOLD-ReachSpecificRelative-v0/seed0",  # continued to 30,000 steps
    "results/sold_cpu_recipe/sold-state/SOLD-PushSpecific-v0/seed0",  # before R11
    "results/sold_state_r18/sold-state/SOLD-PushSpecific-v0/seed0",  # continued to 23,500 steps
)


def test_the_committed_results_aggregate(tmp_path: Path) -> None:
    """``python -m results.aggregate`` over every committed run but the superseded ones (it refused a
    duplicate before); with them, the duplicates are refused."""
    runs = [d for d in find_run_dirs([ROOT / "results"]) if str(d.relative_to(ROOT)) not in SUPERSEDED]
    assert len(runs) == len(find_run_dirs([ROOT / "results"])) - len(SUPERSEDED)
    assert main([*map(str, runs), "--out", str(tmp_path / "out"), "--no-plots", "--reps", str(REPS),
                 "--mixed-budgets"]) == 0  # fmt: skip
    with pytest.raises(AggregationError, match="duplicate run"):
        load_runs([ROOT / "results"])
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    methods = summary["presets"]["small"]["methods"]
    # two recipes of sold (results/sold_small_cpu, results/sold_cpu_recipe), the second with another SAVi
    # (results/sold_pixel_savi4245), which its checkpoint names, and R23's flags (results/sold_pixel_r23_reach,
    # one variant on two tasks)
    assert sum(m.startswith("sold [") for m in methods) == 4, methods
    assert sum("[savi_checkpoint=" in m for m in methods) == 2, methods


def test_presets_never_share_a_table(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    make_run(runs, "sold", SPECIFIC[0], 0, 20, preset="small")
    make_run(runs, "sold", SPECIFIC[0], 0, 90, preset="paper", device="NVIDIA H100")  # same key but other preset
    make_run(runs, "random", SPECIFIC[0], 0, 10, preset=None, budget=0, n_evals=1, n_episodes=100)
    out = tmp_path / "out"
    assert main([str(runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 0
    small, paper = read_csv(out / "table_small.csv"), read_csv(out / "table_paper.csv")
    assert {r["preset"] for r in small} == {"small"} and {r["preset"] for r in paper} == {"paper"}
    assert float(cell(small, "sold", "Reach-Specific")["mean"]) == 20.0
    assert float(cell(paper, "sold", "Reach-Specific")["mean"]) == 90.0
    # the untrained bound appears in both, as a reference column
    assert float(cell(small, "random", "Reach-Specific")["mean"]) == 10.0
    assert float(cell(paper, "random", "Reach-Specific")["mean"]) == 10.0
    assert "Not paper-scale results" in (out / "table_small.md").read_text()
    assert "Not paper-scale results" not in (out / "table_paper.md").read_text()
    assert "NVIDIA H100" in (out / "table_paper.md").read_text()
    assert "NVIDIA H100" not in (out / "table_small.md").read_text()


@pytest.mark.parametrize(
    ("other", "field"),
    [
        ({"budget": 12_000}, "budget_env_steps"),
        ({"protocol": EvalProtocol(every_env_steps=3_000, n_episodes=20)}, "eval_protocol"),
    ],
)
def test_incomparable_seeds_are_refused(tmp_path: Path, capsys, other: dict, field: str) -> None:
    runs = tmp_path / "runs"
    make_run(runs, "sold", SPECIFIC[0], 0, 50)
    make_run(runs, "sold", SPECIFIC[0], 1, 50, **other)
    make_run(runs, "tdmpc2", SPECIFIC[0], 0, 50, budget=30_000)  # another method: left out of the row, not refused
    assert main([str(runs), "--out", str(tmp_path / "out"), "--no-plots"]) == 1
    err = capsys.readouterr().err
    assert f"differ in {field}" in err and "'sold'" in err and "seed0" in err and "seed1" in err


def test_one_paper_tier_puts_all_four_methods_in_one_table(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    # each launcher records the tier `paper` for its paper configuration (DreamerV3 12M, TD-MPC2 5M, ...)
    for method, score in (("dreamerv3-sheeprl", 80), ("tdmpc2", 90), ("sold-wo-oce", 70), ("sold", 100)):
        make_run(runs, method, SPECIFIC[0], 0, score, preset="paper", device="NVIDIA H100")
    out = tmp_path / "out"
    assert main([str(runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 0
    assert sorted(p.name for p in out.glob("table_*.md")) == ["table_paper.md"]
    rows = read_csv(out / "table_paper.csv")
    measured = {r["method"] for r in rows if r["task"] == "Reach-Specific" and r["mean"]}
    assert measured == {"dreamerv3-sheeprl", "tdmpc2", "sold-wo-oce", "sold"}
    # the paper's columns are keyed by the paper's method names; the implementation is named on our run only
    assert cell(rows, "dreamerv3", "Reach-Specific")["paper_mean"] == "87.4"
    assert cell(rows, "dreamerv3-sheeprl", "Reach-Specific")["mean"] == "80.0"
    markdown = (out / "table_paper.md").read_text()
    assert "Not paper-scale" not in markdown
    header = next(line for line in markdown.splitlines() if line.startswith("| Task"))
    assert header.index("`dreamerv3-sheeprl`") < header.index("DreamerV3 (paper)") < header.index("`tdmpc2`")


def test_legacy_size_labels_are_read_as_the_paper_tier(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    make_run(runs, "dreamerv3-sheeprl", SPECIFIC[0], 0, 80, preset="12m")
    make_run(runs, "tdmpc2", SPECIFIC[0], 0, 90, preset="model_size=5")
    make_run(runs, "sold", SPECIFIC[0], 0, 100, preset="paper")
    out = tmp_path / "out"
    assert main([str(runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 0
    assert sorted(p.name for p in out.glob("table_*.md")) == ["table_paper.md"]


def test_sold_agents_debug_preset_is_read_as_the_smoke_tier(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    make_run(runs, "sold", SPECIFIC[0], 0, 100, preset="debug")  # sold-agent's smallest preset
    make_run(runs, "dreamerv3-sheeprl", SPECIFIC[0], 0, 80, preset="smoke")
    out = tmp_path / "out"
    assert main([str(runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 0
    assert sorted(p.name for p in out.glob("table_*.md")) == ["table_smoke.md"]


def test_a_method_with_another_budget_is_left_out_of_the_row_unless_asked(tmp_path: Path, capsys) -> None:
    runs = tmp_path / "runs"
    for seed in range(3):
        make_run(runs, "sold", SPECIFIC[0], seed, 60, budget=9_000)
    other = make_run(runs, "sold-wo-oce", SPECIFIC[0], 0, 20, budget=30_000, n_evals=11)
    make_run(runs, "tdmpc2", SPECIFIC[0], 0, 40, protocol=EvalProtocol(every_env_steps=3_000, n_episodes=20))
    make_run(runs, "sold-wo-oce", SPECIFIC[1], 0, 20, budget=30_000, n_evals=11)  # alone in its row: kept
    out = tmp_path / "out"
    assert main([str(runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 0
    rows = read_csv(out / "table_small.csv")
    assert float(cell(rows, "sold", "Reach-Specific")["mean"]) == 60.0
    assert cell(rows, "sold-wo-oce", "Reach-Specific")["mean"] == ""
    assert cell(rows, "tdmpc2", "Reach-Specific")["mean"] == ""
    assert float(cell(rows, "sold-wo-oce", "Reach-Specific-Relative")["mean"]) == 20.0
    markdown = (out / "table_small.md").read_text()
    assert f"left out, sold-wo-oce on {SPECIFIC[0]} seed 0 ({other})" in markdown
    assert "budget 30,000 simulator steps against the row's 9,000" in markdown
    assert "evaluation protocol" in markdown and "--mixed-budgets" in markdown
    summary = json.loads((out / "summary.json").read_text())
    assert os.path.relpath(other, out) in summary["presets"]["small"]["left_out"]

    assert main([str(runs), "--out", str(out), "--reps", str(REPS), "--no-plots", "--mixed-budgets"]) == 0
    rows = read_csv(out / "table_small.csv")
    assert float(cell(rows, "sold-wo-oce", "Reach-Specific")["mean"]) == 20.0
    assert float(cell(rows, "tdmpc2", "Reach-Specific")["mean"]) == 40.0
    assert "kept with --mixed-budgets" in (out / "table_small.md").read_text()


def test_a_run_short_of_its_budget_is_left_out_of_the_means_unless_asked(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    make_run(runs, "sold", SPECIFIC[0], 0, 60)
    short = make_run(runs, "sold", SPECIFIC[0], 1, 0, n_evals=3)  # last evaluation at 6,000 of 9,000
    out = tmp_path / "out"
    assert main([str(runs), "--out", str(out), "--reps", str(REPS), "--no-plots"]) == 0
    row = cell(read_csv(out / "table_small.csv"), "sold", "Reach-Specific")
    assert (row["n_seeds"], float(row["mean"]), row["short_of_budget"]) == ("1", 60.0, "False")
    markdown = (out / "table_small.md").read_text()
    assert "left out of the means, sold on SOLD/ReachSpecific-v0 seed 1: last evaluation at 6,000 of 9,000" in markdown
    assert str(short) in markdown

    assert main([str(runs), "--out", str(out), "--reps", str(REPS), "--no-plots", "--include-short"]) == 0
    row = cell(read_csv(out / "table_small.csv"), "sold", "Reach-Specific")
    assert (row["n_seeds"], float(row["mean"]), row["short_of_budget"]) == ("2", 30.0, "True")
    assert "30.0 ± 42.4 (n=2) †" in (out / "table_small.md").read_text()


def test_plots_are_written_and_loadable(tmp_path: Path, capsys) -> None:
    runs = tmp_path / "runs"
    for seed, score in enumerate([40, 60, 80]):
        make_run(runs, "sold", SPECIFIC[0], seed, score, pretrain=6_000, n_evals=4 + seed)
    make_run(runs, "dreamerv3-sheeprl", SPECIFIC[0], 0, 70)
    make_run(runs, "random", SPECIFIC[0], 0, 5, budget=0, n_evals=1, n_episodes=100)
    make_run(runs, "scripted-oracle", SPECIFIC[0], 0, 95, budget=0, n_evals=1, n_episodes=100)
    make_run(runs, "sold", "SOLD/DMC-CartpoleBalance-v0", 0, None)  # no success signal
    make_run(runs, "random", SPECIFIC[1], 0, 5, budget=0, n_evals=1)  # bound only: no plot
    out = tmp_path / "out"
    assert main([str(runs), "--out", str(out), "--reps", str(REPS)]) == 0
    plots = sorted((out / "curves_small").iterdir())
    assert [p.name for p in plots] == ["SOLD-DMC-CartpoleBalance-v0.png", "SOLD-ReachSpecific-v0.png"]
    for plot in plots:
        assert plot.stat().st_size > 10_000
        with Image.open(plot) as image:
            image.load()
            assert image.format == "PNG"
            assert image.size == (int(FIGSIZE[0] * 100), int(FIGSIZE[1] * 100))
            assert len(set(image.convert("L").getdata())) > 10  # something was drawn
    assert str(plots[1]) in capsys.readouterr().out
    assert main([str(runs), "--out", str(tmp_path / "out2"), "--reps", str(REPS), "--pretrain-offset"]) == 0
    assert (tmp_path / "out2" / "curves_small" / "SOLD-ReachSpecific-v0.png").stat().st_size > 10_000
    noc = cell(read_csv(out / "table_small.csv"), "sold", "Cartpole-Balance")
    # the return is pooled over the last three evaluations: (3 + 6 + 9) / 3
    assert (noc["metric"], float(noc["mean"]), float(noc["paper_mean"])) == ("return", 6.0, 497.0)


def test_step_function_never_extrapolates() -> None:
    steps, values = np.array([0.0, 3000.0, 6000.0]), np.array([1.0, 2.0, 3.0])
    grid = np.array([0.0, 1500.0, 3000.0, 5999.0, 6000.0, 9000.0])
    got = step_on_grid(steps, values, grid)
    np.testing.assert_array_equal(got[:5], [1.0, 1.0, 2.0, 2.0, 3.0])
    assert np.isnan(got[5])
    assert np.isnan(step_on_grid(np.array([3000.0]), np.array([1.0]), np.array([0.0]))[0])


def test_no_runs_writes_the_paper_table(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["--out", str(out)]) == 0
    text = (out / "paper_table1.md").read_text()
    assert "| Reach-Specific | 87.4 ± 1 | 97.6 ± 0 | 83.2 ± 2 | 97.9 ± 0 |" in text
    assert "81.70 ± 21.2" in text  # DreamerV3 Specific average recomputed with ddof 0
    assert "no runs given" in capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["presets"] == {}


def test_protocol_import_creates_no_gl_context() -> None:
    code = (
        "import sys, sold_envs.protocol, results.aggregate; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('mujoco', 'OpenGL', 'glfw', 'dm_control', 'torch')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
