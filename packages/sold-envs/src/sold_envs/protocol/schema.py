"""Records of the results schema (baselines.md §5) and a reader that validates them."""

from __future__ import annotations

import json
import math
from dataclasses import MISSING, asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

# The evaluation protocol every method follows (baselines.md §5).
EVAL_EVERY_ENV_STEPS = 3_000  # simulator steps between evaluations (SOLD's 1,500 agent steps at repeat 2)
EVAL_EPISODES = 5  # deterministic-policy episodes per evaluation
SEEDS = (0, 1, 2)  # the paper trains three seeds per task
SUCCESS_DEFINITION = "final"  # success = info['success'] at the last agent step (paper); 'any' is also kept
# A run's final score pools the episodes of its last FINAL_EVALS evaluations (15 episodes at the
# defaults). The paper does not say how its "final success rates" were taken; this choice is ours,
# fixed here before any run so every method is scored the same way.
FINAL_EVALS = 3
EVAL_SEED_BASE = 10_000  # evaluation k, episode i is reset with seed EVAL_SEED_BASE + 1_000 k + i


def eval_episode_seed(eval_index: int, episode: int) -> int:
    """The reset seed of episode ``episode`` of evaluation ``eval_index`` (0 = the first evaluation).

    The same for every method and training seed, so methods are compared on the same episodes; disjoint
    from the small training seeds for up to 1,000 episodes per evaluation.
    """
    if eval_index < 0 or not 0 <= episode < 1_000:
        raise ValueError(f"eval_index must be >= 0 and episode in [0, 1000), got {eval_index}, {episode}")
    return EVAL_SEED_BASE + 1_000 * eval_index + episode


def eval_index(env_steps: int, every_env_steps: int = EVAL_EVERY_ENV_STEPS) -> int:
    """The evaluation index of an evaluation taken after ``env_steps`` simulator steps.

    ``ceil(env_steps / every_env_steps)``: the evaluation at step 0 is index 0, the one at ``k x every`` is
    index ``k``, and a final evaluation at a budget off the grid (1,000,000 = 333 x 3,000 + 1,000) gets the
    next index (334) in every method, never the index of the grid point before it.
    """
    if env_steps < 0 or every_env_steps < 1:
        raise ValueError(f"env_steps must be >= 0 and every_env_steps >= 1, got {env_steps}, {every_env_steps}")
    return -(-env_steps // every_env_steps)


RUN_FILE, EPISODES_FILE, EVALS_FILE = "run.json", "episodes.jsonl", "evals.jsonl"


class SchemaError(ValueError):
    """A run file does not follow the schema; the message names the file, line and field."""


@dataclass(frozen=True)
class EvalProtocol:
    every_env_steps: int = EVAL_EVERY_ENV_STEPS
    n_episodes: int = EVAL_EPISODES
    success_def: str = SUCCESS_DEFINITION


@dataclass
class RunInfo:
    """``run.json``: everything needed to say what produced a run."""

    method: str
    method_version: str
    env_id: str
    seed: int
    action_repeat: int
    episode_length: int  # agent steps
    observation_shape: list[int]
    budget_env_steps: int
    config: dict[str, Any]
    config_sha256: str
    sold_envs_version: str
    preset: str | None = None  # e.g. 'paper', 'small', 'debug', 'smoke'; never mix presets in one table
    pretrain_env_steps: int = 0  # simulator steps behind a pre-training dataset (SOLD, w/o OCE)
    eval_protocol: EvalProtocol = field(default_factory=EvalProtocol)
    git_sha: str | None = None
    host: str | None = None
    device: str | None = None  # e.g. 'cpu (2 cores)', 'NVIDIA H100'
    start_time: str | None = None
    end_time: str | None = None


@dataclass
class EpisodeRecord:
    """One training episode (``episodes.jsonl``); ``return_`` is written as ``return``."""

    env_steps: int  # cumulative simulator steps at the end of the episode
    episode: int
    return_: float
    length: int  # simulator steps
    success_final: bool | None  # None where the env has no success signal (DMC)
    success_any: bool | None
    wall_time: float
    worker: int = 0


@dataclass
class EvalRecord:
    """One evaluation (``evals.jsonl``) with per-episode lists, so any statistic can be recomputed."""

    env_steps: int
    n_episodes: int
    returns: list[float]
    successes_final: list[bool] | None
    successes_any: list[bool] | None
    return_mean: float
    success_rate: float | None  # final-step success rate
    wall_time: float
    checkpoint: str | None = None

    @classmethod
    def from_episodes(
        cls,
        env_steps: int,
        returns: list[float],
        successes_final: list[bool] | None,
        successes_any: list[bool] | None,
        wall_time: float,
        checkpoint: str | None = None,
    ) -> EvalRecord:
        rate = None if successes_final is None else sum(successes_final) / len(successes_final)
        return cls(
            env_steps=env_steps,
            n_episodes=len(returns),
            returns=[float(r) for r in returns],
            successes_final=None if successes_final is None else [bool(s) for s in successes_final],
            successes_any=None if successes_any is None else [bool(s) for s in successes_any],
            return_mean=sum(returns) / len(returns),
            success_rate=rate,
            wall_time=wall_time,
            checkpoint=checkpoint,
        )


def to_json(record: Any) -> dict[str, Any]:
    data = asdict(record)
    if "return_" in data:
        data["return"] = data.pop("return_")
    return data


def _check(cond: bool, where: str, message: str) -> None:
    if not cond:
        raise SchemaError(f"{where}: {message}")


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _build(cls: type, data: Any, where: str) -> Any:
    """Instantiate the dataclass ``cls`` from a JSON object, refusing missing and unknown fields."""
    _check(isinstance(data, dict), where, f"expected a JSON object, got {type(data).__name__}")
    data = dict(data)
    if cls is EpisodeRecord and "return" in data:
        data["return_"] = data.pop("return")
    known = {f.name: f for f in fields(cls)}
    missing = sorted(
        ("return" if n == "return_" else n)
        for n, f in known.items()
        if n not in data and f.default is MISSING and f.default_factory is MISSING
    )
    _check(not missing, where, f"missing fields {missing}")
    unknown = sorted(set(data) - set(known))
    _check(not unknown, where, f"unknown fields {unknown}")
    return cls(**data)


def validate_episode(r: EpisodeRecord, where: str) -> None:
    _check(_is_int(r.env_steps) and r.env_steps >= 0, where, f"env_steps must be an int >= 0, got {r.env_steps!r}")
    _check(_is_int(r.episode) and r.episode >= 0, where, f"episode must be an int >= 0, got {r.episode!r}")
    _check(_is_num(r.return_), where, f"return must be a finite number, got {r.return_!r}")
    _check(_is_int(r.length) and r.length > 0, where, f"length must be an int > 0 (simulator steps), got {r.length!r}")
    _check(_is_int(r.worker) and r.worker >= 0, where, f"worker must be an int >= 0, got {r.worker!r}")
    _check(_is_num(r.wall_time), where, f"wall_time must be a number, got {r.wall_time!r}")
    both_none = r.success_final is None and r.success_any is None
    both_bool = isinstance(r.success_final, bool) and isinstance(r.success_any, bool)
    _check(both_none or both_bool, where, "success_final and success_any must both be booleans or both null")
    if both_bool:
        _check(r.success_any or not r.success_final, where, "success_final is true but success_any is false")


def validate_eval(r: EvalRecord, where: str) -> None:
    _check(_is_int(r.env_steps) and r.env_steps >= 0, where, f"env_steps must be an int >= 0, got {r.env_steps!r}")
    _check(_is_int(r.n_episodes) and r.n_episodes > 0, where, f"n_episodes must be an int > 0, got {r.n_episodes!r}")
    _check(isinstance(r.returns, list) and len(r.returns) == r.n_episodes, where, "returns must list n_episodes values")
    _check(all(_is_num(x) for x in r.returns), where, "returns must be finite numbers")
    _check(_is_num(r.return_mean) and abs(r.return_mean - sum(r.returns) / r.n_episodes) < 1e-6, where,
           "return_mean does not match returns")  # fmt: skip
    for name in ("successes_final", "successes_any"):
        value = getattr(r, name)
        ok = value is None or (
            isinstance(value, list) and len(value) == r.n_episodes and all(isinstance(x, bool) for x in value)
        )
        _check(ok, where, f"{name} must be null or a list of n_episodes booleans")
    if r.successes_final is None:
        _check(r.success_rate is None, where, "success_rate must be null when successes_final is null")
    else:
        expected = sum(r.successes_final) / r.n_episodes
        _check(_is_num(r.success_rate) and abs(r.success_rate - expected) < 1e-9, where,
               f"success_rate {r.success_rate!r} does not match successes_final ({expected})")  # fmt: skip


def validate_run_info(info: RunInfo, where: str) -> None:
    for name in ("method", "method_version", "env_id", "config_sha256", "sold_envs_version"):
        _check(
            isinstance(getattr(info, name), str) and getattr(info, name), where, f"{name} must be a non-empty string"
        )
    for name in ("seed", "action_repeat", "episode_length", "budget_env_steps", "pretrain_env_steps"):
        _check(_is_int(getattr(info, name)), where, f"{name} must be an int, got {getattr(info, name)!r}")
    _check(info.action_repeat >= 1 and info.episode_length >= 1, where, "action_repeat and episode_length must be >= 1")
    _check(isinstance(info.config, dict), where, "config must be an object")
    _check(isinstance(info.observation_shape, list) and all(_is_int(x) for x in info.observation_shape), where,
           "observation_shape must be a list of ints")  # fmt: skip


@dataclass
class Run:
    """A validated run directory: episodes and evaluations sorted by ``env_steps``."""

    path: Path
    info: RunInfo
    episodes: list[EpisodeRecord]
    evals: list[EvalRecord]


def _read_lines(path: Path, cls: type, validate) -> list:
    records = []
    if not path.exists():
        return records
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path}:{number}"
        try:
            data = json.loads(line)
        except json.JSONDecodeError as error:
            raise SchemaError(f"{where}: not valid JSON ({error.msg})") from error
        record = _build(cls, data, where)
        validate(record, where)
        records.append(record)
    return sorted(records, key=lambda r: r.env_steps)


def read_run(path: str | Path) -> Run:
    """Read and validate a run directory; raise ``SchemaError`` naming the first problem found."""
    path = Path(path)
    run_file = path / RUN_FILE
    if not run_file.exists():
        raise SchemaError(f"{path}: no {RUN_FILE}; not a run directory")
    try:
        data = json.loads(run_file.read_text())
    except json.JSONDecodeError as error:
        raise SchemaError(f"{run_file}: not valid JSON ({error.msg})") from error
    info = _build(RunInfo, data, str(run_file))
    if isinstance(info.eval_protocol, dict):
        info.eval_protocol = _build(EvalProtocol, info.eval_protocol, f"{run_file}: eval_protocol")
    validate_run_info(info, str(run_file))
    episodes = _read_lines(path / EPISODES_FILE, EpisodeRecord, validate_episode)
    evals = _read_lines(path / EVALS_FILE, EvalRecord, validate_eval)
    return Run(path=path, info=info, episodes=episodes, evals=evals)


def final_scores(run: Run, last: int = FINAL_EVALS) -> dict[str, Any] | None:
    """Pooled score of the run's last ``last`` evaluations, or ``None`` for a run without evaluations.

    Returns ``env_steps`` (of the last evaluation), ``n_episodes``, ``return_mean`` and ``success_rate``
    (final-step successes over all pooled episodes; ``None`` for envs without a success signal).
    """
    if last < 1:
        raise ValueError(f"last must be >= 1, got {last}")
    if not run.evals:
        return None
    pooled = run.evals[-last:]
    returns = [r for e in pooled for r in e.returns]
    finals = None if any(e.successes_final is None for e in pooled) else [s for e in pooled for s in e.successes_final]
    return {
        "env_steps": pooled[-1].env_steps,
        "n_episodes": len(returns),
        "return_mean": sum(returns) / len(returns),
        "success_rate": None if finals is None else sum(finals) / len(finals),
    }
