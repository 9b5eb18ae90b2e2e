"""Finding run directories, reading them through ``sold_envs.protocol`` and checking that they may share a table."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path

from results.paper_numbers import BOUND_METHODS
from sold_envs.protocol import Run, SchemaError, read_run

RUN_FILE = "run.json"
NO_PRESET = "unspecified"  # the label of runs whose run.json has no preset


class AggregationError(Exception):
    """Runs that cannot be aggregated as given (malformed, duplicated or incomparable)."""


@dataclass
class Collected:
    """Runs that were read, and the ones skipped with ``skip_invalid`` as ``(path, problem)``."""

    runs: list[Run] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)


def preset_of(run: Run) -> str:
    """The preset label of a run (``NO_PRESET`` when ``run.json`` has none)."""
    return run.info.preset or NO_PRESET


def is_bound(run: Run) -> bool:
    """Whether a run is one of the untrained bounds (random policy, scripted oracle)."""
    return run.info.method in BOUND_METHODS


def find_run_dirs(paths: list[str | Path]) -> list[Path]:
    """Run directories named by ``paths``: each is a run directory or a folder searched recursively for run.json."""
    found: dict[Path, None] = {}
    for raw in paths:
        path = Path(raw)
        if (path / RUN_FILE).is_file():
            found.setdefault(path.resolve(), None)
        elif path.is_dir():
            dirs = sorted(p.parent.resolve() for p in path.rglob(RUN_FILE) if p.is_file())
            if not dirs:
                raise AggregationError(f"{path}: no {RUN_FILE} found in this folder or below it")
            for d in dirs:
                found.setdefault(d, None)
        else:
            raise AggregationError(f"{path}: no such run directory or folder")
    return list(found)


def load_runs(paths: list[str | Path], skip_invalid: bool = False) -> Collected:
    """Read every run under ``paths`` with ``read_run``; a malformed run raises unless ``skip_invalid``."""
    collected = Collected()
    for run_dir in find_run_dirs(paths):
        try:
            collected.runs.append(read_run(run_dir))
        except SchemaError as error:
            if not skip_invalid:
                raise AggregationError(f"malformed run: {error}") from error
            collected.skipped.append((str(run_dir), str(error)))
    check_no_duplicates(collected.runs)
    return collected


def run_key(run: Run) -> tuple[str, str, str, int]:
    """``(preset, method, env_id, seed)``; the bounds are untrained, so their preset is not part of the key."""
    preset = "*" if is_bound(run) else preset_of(run)
    return preset, run.info.method, run.info.env_id, run.info.seed


def check_no_duplicates(runs: list[Run]) -> None:
    """Refuse two runs with the same ``(preset, method, env_id, seed)``."""
    seen: dict[tuple[str, str, str, int], Run] = {}
    for run in runs:
        key = run_key(run)
        if key in seen:
            preset, method, env_id, seed = key
            raise AggregationError(
                f"duplicate run for preset {preset!r}, method {method!r}, env {env_id!r}, seed {seed}: "
                f"{seen[key].path} and {run.path}; pass only one of them"
            )
        seen[key] = run


def split_by_preset(runs: list[Run]) -> dict[str, list[Run]]:
    """One list of runs per preset, never mixed; the untrained bounds are added to every preset's list.

    Presets are sorted by name; where there are only bound runs they form tables of their own presets.
    """
    trained: dict[str, list[Run]] = defaultdict(list)
    bounds = [r for r in runs if is_bound(r)]
    for run in runs:
        if not is_bound(run):
            trained[preset_of(run)].append(run)
    if not trained:
        for run in bounds:
            trained[preset_of(run)].append(run)
        return dict(sorted(trained.items()))
    return {preset: [*group, *bounds] for preset, group in sorted(trained.items())}


# Fields that must agree among the seeds of one method on one env (baselines.md §6).
COMPARABLE_FIELDS = ("budget_env_steps", "eval_protocol", "action_repeat", "episode_length")


def _field(run: Run, name: str) -> object:
    value = getattr(run.info, name)
    return asdict(value) if name == "eval_protocol" and not isinstance(value, dict) else value


def check_comparable(runs: list[Run]) -> None:
    """Refuse seeds of one (method, env) whose budget, eval protocol, action repeat or episode length differ."""
    by_cell: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for run in runs:
        by_cell[(run.info.method, run.info.env_id)].append(run)
    for (method, env_id), cell in sorted(by_cell.items()):
        for name in COMPARABLE_FIELDS:
            values: dict[str, list[str]] = defaultdict(list)
            for run in cell:
                values[repr(_field(run, name))].append(str(run.path))
            if len(values) > 1:
                detail = "; ".join(f"{value} in {', '.join(paths)}" for value, paths in values.items())
                raise AggregationError(
                    f"runs of method {method!r} on {env_id!r} differ in {name} and cannot share a table: {detail}"
                )
