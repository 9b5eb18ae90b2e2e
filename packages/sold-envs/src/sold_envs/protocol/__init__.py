"""The shared results protocol (decision B4): one schema and one evaluation protocol for every method.

A run directory holds ``run.json`` (what produced the run), ``episodes.jsonl`` (one line per training
episode) and ``evals.jsonl`` (one line per evaluation). The step key everywhere is ``env_steps``:
simulator steps = agent steps x action repeat, summed over lockstep vector envs. ``EpisodeRecorder``
writes training episodes from inside any Gymnasium env; ``read_run`` validates a run directory.
"""

from sold_envs.protocol.recorder import EpisodeRecorder, action_repeat_of
from sold_envs.protocol.schema import (
    EVAL_EPISODES,
    EVAL_EVERY_ENV_STEPS,
    FINAL_EVALS,
    SEEDS,
    SUCCESS_DEFINITION,
    EpisodeRecord,
    EvalProtocol,
    EvalRecord,
    Run,
    RunInfo,
    SchemaError,
    eval_episode_seed,
    eval_index,
    final_scores,
    read_run,
)
from sold_envs.protocol.writer import (
    RunWriter,
    config_sha256,
    cpu_description,
    git_sha,
    now,
    relative_path,
    run_dir_for,
)

__all__ = [
    "EVAL_EPISODES",
    "EVAL_EVERY_ENV_STEPS",
    "FINAL_EVALS",
    "SEEDS",
    "SUCCESS_DEFINITION",
    "EpisodeRecord",
    "EpisodeRecorder",
    "EvalProtocol",
    "EvalRecord",
    "Run",
    "RunInfo",
    "RunWriter",
    "SchemaError",
    "action_repeat_of",
    "config_sha256",
    "cpu_description",
    "eval_episode_seed",
    "eval_index",
    "final_scores",
    "git_sha",
    "now",
    "read_run",
    "relative_path",
    "run_dir_for",
]
