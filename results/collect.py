"""Finding run directories, reading them through ``sold_envs.protocol`` and checking that they may share a table."""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path

from results.paper_numbers import BOUND_METHODS
from sold_envs.protocol import Run, SchemaError, read_run, relative_path

RUN_FILE = "run.json"
NO_PRESET = "unspecified"  # the label of runs whose run.json has no preset
# Scale tiers (``paper``, ``small``, ``smoke``) are the preset labels the launchers write. The labels that are not
# a tier's own name, read as the tier they are: sold-agent's smallest preset is called ``debug`` (tier smoke), and
# runs written before the tiers recorded their method-specific size (DreamerV3 ``12m``, TD-MPC2 ``model_size=5``).
# The one place that says so: the aggregation (``preset_of``) and the sweep's resume check both read it.
TIER_OF_PRESET = {"debug": "smoke", "12m": "paper", "model_size=5": "paper"}


class AggregationError(Exception):
    """Runs that cannot be aggregated as given (malformed, duplicated or incomparable)."""


@dataclass
class Collected:
    """Runs that were read, and the ones skipped with ``skip_invalid`` as ``(path, problem)``."""

    runs: list[Run] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    variants: list[str] = field(default_factory=list)  # what tells the variants of a method apart


def preset_of(run: Run) -> str:
    """The scale tier of a run: its preset label read through ``TIER_OF_PRESET`` (``NO_PRESET`` when none)."""
    preset = run.info.preset or NO_PRESET
    return TIER_OF_PRESET.get(preset, preset)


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
    collected.variants = label_variants(collected.runs)
    check_no_duplicates(collected.runs)
    return collected


# config entries that tell runs of one variant apart (seed, task, budget, where it ran and wrote, which
# pre-trained checkpoint of its task it loaded), not variants of a method: they never make a variant
NOT_VARIANT = ("seed", "env", "env_id", "steps", "out", "device", "savi_checkpoint", "cnn_checkpoint", "resume")
SHOWN_DIFFERENCES = 7  # config entries named in a variant's label; the notes name them all


def _flat(config: dict, prefix: str = "") -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flat(value, f"{name}."))
        elif name not in NOT_VARIANT:
            out[name] = json.dumps(value, sort_keys=True)
    return out


# Config entries sold-agent added later, with the value that runs written before them behaved as (its
# train.checkpoint.LEGACY_DEFAULTS and train.loop._legacy_config): a run without the entry is not a variant of
# one that has it at this value. Filled in only where the run's config has that section at all.
ADDED_LATER = {
    "loop.pretrain_frames": "0",
    "savi.slot_gradient": '"full"',
    "loop.seed_policy": '"random"',
    "loop.scripted_every": "0",
    "loop.handoff_every": "0",
    "learn.actor_gradient": '"dynamics"',
    "learn.replay_actor_weight": "0.0",
    "learn.oracle_bc_weight": "0.0",
    "loop.actor_pretrain_updates": "0",
    "loop.actor_pretrain_lr": "0.001",
    "loop.actor_pretrain_batch": "32",
    "learn.oracle_bc_moving_weight": "1.0",
    "loop.seed_decoys": "0",
    "loop.actor_pretrain_windows": '"replay"',
    "loop.oracle_advice": "false",
}


def _with_legacy_defaults(flat: dict[str, str]) -> dict[str, str]:
    sections = {key.split(".", 1)[0] for key in flat if "." in key}
    missing = {k: v for k, v in ADDED_LATER.items() if k not in flat and k.split(".", 1)[0] in sections}
    return {**flat, **missing}


def label_variants(runs: list[Run]) -> list[str]:
    """Runs of one method and preset whose recorded configs differ (outside ``NOT_VARIANT``) are variants:
    each gets the method label ``method [key=value, ...]`` naming what differs from the other variants, so
    that they keep apart in the tables. -> one note per variant with every entry that differs."""
    groups: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for run in runs:
        if not is_bound(run):
            groups[(preset_of(run), run.info.method)].append(run)
    notes = []
    for (preset, method), group in sorted(groups.items()):
        flats = {id(run): _with_legacy_defaults(_flat(run.info.config)) for run in group}
        signatures = {id(run): json.dumps(flats[id(run)], sort_keys=True) for run in group}
        distinct = sorted(set(signatures.values()))
        if len(distinct) < 2:
            continue
        by_signature = {sig: next(flats[id(r)] for r in group if signatures[id(r)] == sig) for sig in distinct}
        keys = sorted(set().union(*by_signature.values()))
        differing = [k for k in keys if len({config.get(k) for config in by_signature.values()}) > 1]
        labels: dict[str, str] = {}
        for sig, config in by_signature.items():
            shown = ", ".join(f"{k}={config.get(k, 'unset')}" for k in differing[:SHOWN_DIFFERENCES])
            more = len(differing) - SHOWN_DIFFERENCES
            label = f"{method} [{shown}{f', +{more} more' if more > 0 else ''}]"
            while label in labels.values():
                label += "'"
            labels[sig] = label
            paths = sorted(relative_path(r.path) for r in group if signatures[id(r)] == sig)
            every = "; ".join(f"{k}={config.get(k, 'unset')}" for k in differing)
            notes.append(f"preset {preset}: {label} is {', '.join(paths)}: {every}")
        for run in group:
            run.info.method = labels[signatures[id(run)]]
    return notes + _label_checkpoint_variants(runs)


# NOT_VARIANT's pre-trained checkpoints: across tasks each run loads its own task's, so they make no variant;
# but two runs of one task and seed that differ only in the checkpoint they loaded (a better SAVi, say) are
PER_TASK_CHECKPOINTS = ("savi_checkpoint", "cnn_checkpoint")


def _label_checkpoint_variants(runs: list[Run]) -> list[str]:
    """Runs that share ``run_key`` after ``label_variants`` and differ in a pre-trained checkpoint get it named
    in their label (``method [savi_checkpoint=...]``); -> one note per run labelled. Checkpoints are told apart
    by the path the run recorded. Another seed of the same method and task that collides with nothing would
    keep the plain label and be pooled with the wrong variant, so that is refused: pass those runs' folders
    separately, or label them by a config entry."""
    by_key: dict[tuple[str, str, str, int], list[Run]] = defaultdict(list)
    for run in runs:
        if not is_bound(run):
            by_key[run_key(run)].append(run)
    notes = []
    for group in by_key.values():
        if len(group) < 2:
            continue
        for name in PER_TASK_CHECKPOINTS:
            values = {id(run): run.info.config.get(name) for run in group}
            if len(set(values.values())) < 2:
                continue
            for run in group:
                preset = preset_of(run)
                run.info.method = f"{run.info.method} [{name}={values[id(run)]}]"
                path = relative_path(run.path)
                notes.append(f"preset {preset}: {run.info.method} is {path}: {name}={values[id(run)]}")
            break
    cells: dict[tuple[str, str, str], list[Run]] = defaultdict(list)  # (preset, method, env) over seeds
    for (preset, _, env_id, _), group in by_key.items():
        for run in group:
            method = run.info.method
            if "_checkpoint=" in method:  # the label before this pass: the variant of label_variants
                method = method.rsplit(" [", 1)[0]
            cells[(preset, method, env_id)].append(run)
    for (_, method, env_id), cell in sorted(cells.items()):
        named = ["_checkpoint=" in run.info.method for run in cell]
        if any(named) and not all(named):
            plain = next(run for run, n in zip(cell, named, strict=True) if not n)
            raise AggregationError(
                f"{plain.path}: other seeds of {method!r} on {env_id} are told apart by their pre-trained "
                "checkpoint and this one is not, so it would be pooled with one of them by chance; aggregate "
                "the variants' folders separately"
            )
    return notes


def run_key(run: Run) -> tuple[str, str, str, int]:
    """``(preset, method, env_id, seed)``; the bounds are untrained, so their preset is not part of the key."""
    preset = "*" if is_bound(run) else preset_of(run)
    return preset, run.info.method, run.info.env_id, run.info.seed


def check_no_duplicates(runs: list[Run]) -> None:
    """Refuse two runs with the same ``(preset, method, env_id, seed)`` (after ``label_variants``: the same
    config too)."""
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


def _protocol_text(run: Run) -> str:
    return json.dumps(_field(run, "eval_protocol"), sort_keys=True)


def select_comparable(runs: list[Run], mixed_budgets: bool = False) -> tuple[list[Run], list[str]]:
    """The runs that may share a table, and a note for each run left out (or kept with ``mixed_budgets``).

    Per task row, the trained runs' ``(budget_env_steps, eval_protocol)`` that most runs share is the row's
    reference (a tie goes to the larger budget); a run of another method with a different budget or
    protocol is left out with a note, or kept with a note where ``mixed_budgets``. The untrained bounds
    (budget 0) are never compared. Seeds of one method that disagree are refused first (``check_comparable``).
    """
    check_comparable(runs)
    by_env: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        if not is_bound(run):
            by_env[run.info.env_id].append(run)
    left_out: set[int] = set()
    notes: list[str] = []
    for env_id, env_runs in sorted(by_env.items()):
        counts: Counter[tuple[int, str]] = Counter((r.info.budget_env_steps, _protocol_text(r)) for r in env_runs)
        if len(counts) == 1:
            continue
        reference = max(counts, key=lambda key: (counts[key], key[0]))
        ref_budget, ref_protocol = reference
        for run in sorted(env_runs, key=lambda r: (r.info.method, r.info.seed)):
            budget, protocol = run.info.budget_env_steps, _protocol_text(run)
            if (budget, protocol) == reference:
                continue
            what = []
            if budget != ref_budget:
                what.append(f"budget {budget:,} simulator steps against the row's {ref_budget:,}")
            if protocol != ref_protocol:
                what.append(f"evaluation protocol {protocol} against the row's {ref_protocol}")
            who = f"{run.info.method} on {env_id} seed {run.info.seed} ({relative_path(run.path)}): {'; '.join(what)}"
            if mixed_budgets:
                notes.append(f"kept with --mixed-budgets, not comparable step for step: {who}")
            else:
                left_out.add(id(run))
                notes.append(f"left out, {who}; pass --mixed-budgets to show it anyway")
    return [r for r in runs if id(r) not in left_out], notes
