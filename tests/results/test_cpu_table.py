"""The five-task CPU table (issue 19): cells from 100-episode evaluations, in-training finals marked, the
bounds as their own columns, the paper-scale warning, and the committed runs."""

from __future__ import annotations

import csv
import json
from datetime import datetime, timedelta, timezone
from pathlib import Path

from test_aggregate import ROOT, make_run

from results.cpu_table import FIVE_TASKS, main
from sold_envs.protocol import EvalRecord


def _evaluate(run: Path, successes: int, episodes: int = 100, env_steps: int = 30_000) -> None:
    finals = [i < successes for i in range(episodes)]
    record = EvalRecord.from_episodes(env_steps, [1.0] * episodes, finals, finals, wall_time=0.0)
    (run / "evaluate").mkdir()
    (run / "evaluate" / "evals.jsonl").write_text(json.dumps(record.__dict__) + "\n")


def test_cells_come_from_the_100_episode_evaluation_or_are_marked(tmp_path, capsys):
    runs = tmp_path / "runs"
    reach, push, groups = "SOLD/ReachSpecific-v0", "SOLD/PushSpecific-v0", "SOLD/ReachDistinctGroups-v0"
    plain = {"loop": {"seed_steps": 500}}  # a sold-agent run from before R12: random seed steps
    evaluated = make_run(runs, "sold-state", reach, 0, 40.0, budget=30_000, every=10_000, config=plain)  # 40 %
    _evaluate(evaluated, 73)
    make_run(runs, "sold-state", push, 0, 20.0, budget=30_000, every=10_000, config=plain)  # no evaluate/
    stale = make_run(runs, "sold-state", "SOLD/ReachDistinct-v0", 0, 30.0, budget=30_000, every=10_000, config=plain)
    _evaluate(stale, 90, env_steps=20_000)  # an earlier checkpoint's evaluation: not the run's score
    make_run(runs, "random", reach, 0, 1.0, preset=None, budget=0, n_evals=1, n_episodes=100)
    make_run(runs, "scripted-oracle", reach, 0, 100.0, preset=None, budget=0, n_evals=1, n_episodes=100)
    make_run(runs, "sold-state", "SOLD/PickSpecific-v0", 0, 90.0, config=plain)  # not one of the five: left out
    _evaluate(make_run(runs, "dreamerv3", reach, 0, 5.0, budget=30_000, every=10_000, config={"algo": {}}), 2)
    r12 = {"loop": {"seed_policy": "thirds", "seed_steps": 1500}}  # seed episodes with the oracle: marked
    _evaluate(make_run(runs, "sold-state", groups, 0, 10.0, budget=30_000, every=10_000, config=r12), 61)
    r13 = {"loop": {"seed_policy": "thirds", "seed_steps": 3000, "scripted_every": 3}}  # oracle episodes after
    _evaluate(make_run(runs, "sold-state", push, 1, 10.0, budget=30_000, every=10_000, config=r13), 12)
    r15 = {**r13, "learn": {"replay_actor_weight": 1.0}}  # and the actor imitating replayed actions
    _evaluate(make_run(runs, "sold-state", push, 2, 10.0, budget=30_000, every=10_000, config=r15), 31)
    r16 = {"loop": {**r13["loop"], "handoff_every": 2}}  # and hand-off episodes: the oracle, then the actor
    _evaluate(make_run(runs, "sold-state", push, 3, 10.0, budget=30_000, every=10_000, config=r16), 44)
    r17 = {**r16, "learn": {"oracle_bc_weight": 1.0}}  # and the actor imitating the oracle's steps
    _evaluate(make_run(runs, "sold-state", push, 4, 10.0, budget=30_000, every=10_000, config=r17), 57)
    r23 = {**r17, "loop": {**r17["loop"], "oracle_advice": True}}  # and the oracle's answers at every step
    _evaluate(make_run(runs, "sold-state", push, 5, 10.0, budget=30_000, every=10_000, config=r23), 66)
    out = tmp_path / "table"
    assert main([str(runs), "--out", str(out)]) == 0
    markdown = out.with_suffix(".md").read_text()
    assert "**Not paper-scale results.**" in markdown and "Pick-Specific" not in markdown
    header = next(line for line in markdown.splitlines() if line.startswith("| Task"))
    assert header == "| Task | `random` | `sold-state` | `scripted-oracle` | `dreamerv3` |"
    rows = {line.split(" | ")[0][2:]: line for line in markdown.splitlines() if line.startswith("| ")}
    assert rows["Reach-Specific"] == "| Reach-Specific | 1 | 73 | 100 | 2 |"
    assert rows["Push-Specific"] == "| Push-Specific | – | 20* / 12†‡ / 31†‡§ / 44†‡¶ / 57†‡¶‖ / 66†‡¶‖∆ | – | – |"
    assert rows["Reach-Distinct"] == "| Reach-Distinct | – | 30* | – | – |"
    assert rows["Reach-Distinct-Groups"] == "| Reach-Distinct-Groups | – | 61† | – | – |"
    assert "†: the run's seed episodes mixed in the scripted oracle" in markdown
    assert "‡: the oracle also played every Nth training episode after the seeds" in markdown
    assert "§: the actor also imitated replayed actions" in markdown
    assert "¶: every Nth of the training episodes after the seeds that the actor would have played" in markdown
    assert "‖: the actor's mean action was also pulled towards the oracle's recorded actions" in markdown
    assert "∆: the oracle was asked at every step what it would do there" in markdown
    table = list(csv.DictReader(open(out.with_suffix(".csv"))))
    evaluated_row = next(r for r in table if r["method"] == "sold-state" and r["env_id"] == reach)
    assert evaluated_row["episodes"] == "100" and evaluated_row["from_evaluate"] == "True"
    assert evaluated_row["agent_steps"] == "15000" and evaluated_row["seed_episodes"] == "random"
    r13_row = next(r for r in table if r["env_id"] == push and r["seed"] == "1")
    assert r13_row["seed_episodes"] == "R12 thirds, 3,000 steps; R13 every 3rd episode after"
    r16_row = next(r for r in table if r["env_id"] == push and r["seed"] == "3")
    assert r16_row["seed_episodes"].endswith("; R13 every 3rd episode after; R16 the oracle starts every 2nd other")
    r12_row = next(r for r in table if r["env_id"] == groups)
    assert r12_row["seed_episodes"] == "R12 thirds, 1,500 steps" and r12_row["success"] == "61.0"
    # a variant of sold-state (its config differs) shares the column and keeps its label in the runs list
    assert r12_row["method"] == "sold-state" and r12_row["variant"].startswith("sold-state [")
    assert f"| `{r12_row['variant']}` | Reach-Distinct-Groups |" in markdown
    bound_row = next(r for r in table if r["method"] == "random")
    other_program = next(r for r in table if r["method"] == "dreamerv3")  # no sold-agent loop in its config
    assert bound_row["seed_episodes"] == "–" and other_program["seed_episodes"] == "–"


def test_ordinals_by_hand():
    from results.cpu_table import ordinal

    assert [ordinal(n) for n in (1, 2, 3, 4, 11, 12, 13, 21, 22, 103, 111)] == [
        "1st",
        "2nd",
        "3rd",
        "4th",
        "11th",
        "12th",
        "13th",
        "21st",
        "22nd",
        "103rd",
        "111th",
    ]


def test_no_run_on_the_five_tasks_is_an_error(tmp_path, capsys):
    make_run(tmp_path / "runs", "sold-state", "SOLD/PickSpecific-v0", 0, 90.0)
    assert main([str(tmp_path / "runs"), "--out", str(tmp_path / "t")]) == 1
    assert "none of the runs is on the tasks" in capsys.readouterr().err


def table_runs() -> list[str]:
    """The Makefile's TABLE_RUNS: the committed runs behind make aggregate."""
    text = (ROOT / "Makefile").read_text().replace("\\\n", " ")
    line = next(x for x in text.splitlines() if x.startswith("TABLE_RUNS ="))
    return line.split("=", 1)[1].split()


def test_the_committed_runs_render_every_task_with_both_bounds(tmp_path):
    folders = table_runs()
    assert all((ROOT / f).is_dir() for f in folders), folders
    assert main([str(ROOT / f) for f in folders] + ["--out", str(tmp_path / "t")]) == 0
    table = list(csv.DictReader(open(tmp_path / "t.csv")))
    for env_id in FIVE_TASKS:
        methods = {r["method"] for r in table if r["env_id"] == env_id}
        assert {"random", "scripted-oracle", "sold-state"} <= methods, (env_id, methods)
    assert all(r["from_evaluate"] == "True" and r["episodes"] == "100" for r in table)


def test_the_wall_time_of_a_resumed_run_leaves_out_the_pause_between_its_segments():
    from types import SimpleNamespace

    from results.cpu_table import wall_time

    start = datetime(2026, 12, 17, 5, 0, tzinfo=timezone.utc)

    def fake(ends_min: list[float], end_min: float) -> SimpleNamespace:
        info = SimpleNamespace(
            start_time=start.isoformat(),
            end_time=(start + timedelta(minutes=end_min)).isoformat(),
            budget_env_steps=100,
        )
        episodes = [SimpleNamespace(wall_time=(start + timedelta(minutes=m)).timestamp()) for m in ends_min]
        return SimpleNamespace(info=info, episodes=episodes)

    # 30 min before the first episode (counted), episodes every minute to 60, a 5 h pause, then on to 130 min
    segments = [30.0 + i for i in range(31)] + [360.0 + i for i in range(71)]
    assert wall_time(fake(segments, 431.0)) == "2 h 11 min (1 pause left out)"  # 431 − (360 − 60)
    assert wall_time(fake([1.0 + i for i in range(99)], 100.0)) == "1 h 40 min"
    # stopped after 60 min, closed at its last checkpoint's budget 30 min later: the close is not training
    assert wall_time(fake([1.0 + i for i in range(60)], 90.0)) == "1 h 00 min (1 pause left out)"
    assert wall_time(fake([1.0 + i for i in range(60)], 62.0)) == "1 h 02 min"  # a final evaluation: counted
    two = [1.0, 2.0, 100.0, 101.0, 200.0, 201.0]
    assert wall_time(fake(two, 202.0)) == "5 min (2 pauses left out)"  # 202 − 98 − 99


def test_with_the_agent_log_only_a_process_restart_is_a_pause_however_long_the_gap(tmp_path: Path) -> None:
    """R18's cloning and R4's burst leave 15 min without an episode: training, not a pause, when the run's
    metrics.jsonl shows no restart there; an 8-minute gap at a restart (its wall_time drops) is a pause."""
    from types import SimpleNamespace

    from results.cpu_table import restarts, wall_time

    start = datetime(2026, 12, 21, 6, 0, tzinfo=timezone.utc)
    # agent steps: episodes of 50 (100 simulator steps at action repeat 2); minutes: 10 episodes a minute
    # apart, a 15-minute burst, 20 more, an 8-minute pause after the checkpoint at agent step 1,500, 10 more
    minutes = [1.0 + i for i in range(10)] + [25.0 + i for i in range(20)] + [52.0 + i for i in range(10)]
    episodes = [
        SimpleNamespace(wall_time=(start + timedelta(minutes=m)).timestamp(), env_steps=100 * (i + 1))
        for i, m in enumerate(minutes)
    ]
    log = [{"train/num_steps": 25.0 * k, "wall_time": 60.0 * k} for k in range(1, 61)]  # to step 1,500
    log.append({"wall_time": 3610.0, "eval/success_rate": 0.0})  # a row without steps is not a restart point
    log += [{"train/num_steps": 1500.0 + 25.0 * k, "wall_time": 5.0 * k} for k in range(1, 21)]  # resumed
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(row) + "\n" for row in log))
    info = SimpleNamespace(
        start_time=start.isoformat(),
        end_time=(start + timedelta(minutes=61.2)).isoformat(),
        budget_env_steps=4000,
        action_repeat=2,
    )
    run = SimpleNamespace(info=info, episodes=episodes, path=tmp_path)
    assert restarts(run) == [(3000.0, 3050.0)]
    # 61.2 − (52 − 44): the burst stays in, the gap around the restart is left out
    assert wall_time(run) == "53 min (1 pause left out)"
    # without the log, the long gap is taken for a pause and the short one is not
    assert wall_time(SimpleNamespace(info=info, episodes=episodes)) == "46 min (1 pause left out)"  # 61.2 − 15
    assert restarts(SimpleNamespace(info=info, episodes=episodes)) is None


def test_seed_episodes_names_r20s_decoys():
    """R20 runs say that their random seed episodes went to decoys (all of them, or every Nth)."""
    from types import SimpleNamespace

    from results.cpu_table import seed_episodes

    def run(**loop):
        config = {"loop": {"seed_policy": "thirds", "seed_steps": 3000, **loop}}
        return SimpleNamespace(info=SimpleNamespace(config=config, budget_env_steps=20_000))

    assert seed_episodes(run()) == "R12 thirds, 3,000 steps"
    assert seed_episodes(run(seed_decoys=0)) == "R12 thirds, 3,000 steps"
    assert seed_episodes(run(seed_decoys=1)) == "R12 thirds, 3,000 steps, R20 decoys in the random ones"
    assert seed_episodes(run(seed_decoys=2, scripted_every=3)) == (
        "R12 thirds, 3,000 steps, R20 decoys in every 2nd random one; R13 every 3rd episode after"
    )
