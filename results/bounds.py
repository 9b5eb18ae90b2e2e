"""The lower and upper bounds of Table 1: the random policy and the scripted oracle, written in the results schema.

``python -m results.bounds --policy random|scripted --env ID [--env ID ...|--all-tasks] --episodes 100 --seed 0
--out ROOT`` plays ``--episodes`` episodes per env from the seeds ``seed, seed + 1, ...`` (the random policy is seeded
with ``seed`` too, as in ``sold_envs.rollout.play_many``) and writes one run directory per (policy, env),
``run_dir_for(ROOT, method, env, seed)`` with method ``random`` or ``scripted-oracle``: ``run.json``, no training
episodes and one evaluation at ``env_steps`` 0. The scripted oracle reads privileged state from ``info``; it is our
hand-written policy, not a learned one.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

import sold_envs
from sold_envs.protocol import (
    EvalProtocol,
    EvalRecord,
    RunInfo,
    RunWriter,
    SchemaError,
    action_repeat_of,
    config_sha256,
    cpu_description,
    git_sha,
    now,
    read_run,
    run_dir_for,
)
from sold_envs.protocol.schema import EPISODES_FILE, EVALS_FILE, RUN_FILE
from sold_envs.rollout import play_many

POLICY_METHODS = {"random": "random", "scripted": "scripted-oracle"}  # --policy -> the results' method name
PRESET = "none"  # no training, no preset; keeps these runs out of any training table by construction
REPO_ROOT = Path(__file__).resolve().parents[1]


def is_finished(run_dir: Path) -> bool:
    """A run directory that ``read_run`` validates and whose ``run.json`` has ``end_time`` set."""
    try:
        return read_run(run_dir).info.end_time is not None
    except SchemaError:
        return False


def clear_run_files(run_dir: Path) -> None:
    """Remove the schema files of an earlier attempt (other files in the directory are left alone)."""
    for name in (RUN_FILE, EPISODES_FILE, EVALS_FILE):
        (run_dir / name).unlink(missing_ok=True)


def measure(
    env_id: str,
    policy: str,
    episodes: int,
    seed: int,
    out: Path,
    env_kwargs: dict[str, Any] | None = None,
    config: dict[str, Any] | None = None,
    progress: bool | None = None,
) -> Path:
    """Play ``episodes`` episodes of ``policy`` on ``env_id`` and write them as one run directory; return its path."""
    if policy not in POLICY_METHODS:
        raise ValueError(f"policy must be one of {sorted(POLICY_METHODS)}, got {policy!r}")
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    method = POLICY_METHODS[policy]
    env_kwargs = dict(env_kwargs or {})
    run_dir = run_dir_for(out, method, env_id, seed)
    env = sold_envs.make(env_id, **env_kwargs)
    try:
        config = {
            "policy": policy,
            "env_id": env_id,
            "episodes": episodes,
            "seed": seed,
            "episode_seeds": [seed, seed + episodes - 1],
            "env_kwargs": env_kwargs,
            **(config or {}),
        }
        repeat = action_repeat_of(env)
        info = RunInfo(
            method=method,
            method_version=sold_envs.__version__,
            env_id=env_id,
            seed=seed,
            action_repeat=repeat,
            episode_length=int(getattr(env.unwrapped, "max_episode_steps", None) or env.spec.max_episode_steps),
            observation_shape=[int(x) for x in env.observation_space.shape],
            budget_env_steps=0,
            config=config,
            config_sha256=config_sha256(config),
            sold_envs_version=sold_envs.__version__,
            preset=PRESET,
            eval_protocol=EvalProtocol(every_env_steps=0, n_episodes=episodes),
            git_sha=git_sha(REPO_ROOT),
            host=platform.node(),
            device=cpu_description(),
            start_time=now(),
        )
        clear_run_files(run_dir)
        writer = RunWriter(run_dir)
        writer.write_run_info(info)
        returns, finals, anys = [], [], []
        disable = not sys.stderr.isatty() if progress is None else not progress
        with tqdm(total=episodes, desc=f"{method} {env_id}", unit="ep", disable=disable) as bar:
            for episode in play_many(env, policy, episodes, seed):
                returns.append(episode.episode_return)
                finals.append(episode.success)
                anys.append(episode.success_any)
                bar.update()
        signal = any(f is not None for f in finals)  # dm_control has no success signal: None, never "all failed"
        writer.eval(
            EvalRecord.from_episodes(0, returns, finals if signal else None, anys if signal else None, time.time())
        )
        writer.finish()
    finally:
        env.close()
    return run_dir


def summary_line(run_dir: Path) -> str:
    """One line: method, env, final and any-step success rates and the mean return ± std of a bounds run."""
    run = read_run(run_dir)
    record = run.evals[-1]
    n = record.n_episodes
    mean = record.return_mean
    std = (sum((r - mean) ** 2 for r in record.returns) / max(n - 1, 1)) ** 0.5
    if record.success_rate is None:
        success = "success n/a".ljust(31)
    else:
        anys = sum(record.successes_any) / n if record.successes_any is not None else float("nan")
        success = f"success final {record.success_rate:6.1%} any {anys:6.1%}"
    who = f"{run.info.method:16s} {run.info.env_id:30s} n={n:<4d}"
    return f"{who} {success}  return {mean:8.2f} ± {std:.2f}  -> {run_dir}"


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m results.bounds", description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy", required=True, choices=sorted(POLICY_METHODS))
    envs = parser.add_mutually_exclusive_group(required=True)
    envs.add_argument("--env", action="append", metavar="ID", help="a registered id; repeat for several")
    envs.add_argument("--all-tasks", action="store_true", help="the eight SOLD tasks")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0, help="first episode seed; episodes use seed, seed + 1, ...")
    parser.add_argument(
        "--out", type=Path, required=True, help="results root; run dirs go to ROOT/<method>/<env>/seed<k>"
    )
    parser.add_argument(
        "--env-kwargs", default="{}", help="JSON object of constructor kwargs, e.g. '{\"fast_render\": true}'"
    )
    parser.add_argument("--overwrite", action="store_true", help="replace finished run directories")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (a line per env is printed)")
    args = parser.parse_args(argv)
    try:
        args.env_kwargs = json.loads(args.env_kwargs)
    except json.JSONDecodeError as error:
        parser.error(f"--env-kwargs is not valid JSON: {error}")
    if not isinstance(args.env_kwargs, dict):
        parser.error("--env-kwargs must be a JSON object")
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    return args


def main(argv: Sequence[str] | None = None) -> None:
    """The command line (``python -m results.bounds --help``)."""
    args = parse_args(argv)
    env_ids = [task.id for task in sold_envs.TASKS] if args.all_tasks else list(dict.fromkeys(args.env))
    for env_id in env_ids:
        try:
            sold_envs.registration.check_id(env_id)
        except sold_envs.UnknownEnvError as error:
            raise SystemExit(f"results.bounds: error: {error}") from error
    method = POLICY_METHODS[args.policy]
    finished = [d for d in (run_dir_for(args.out, method, e, args.seed) for e in env_ids) if is_finished(d)]
    if finished and not args.overwrite:
        listed = "\n  ".join(str(d) for d in finished)
        raise SystemExit(f"results.bounds: error: finished run directories exist (pass --overwrite):\n  {listed}")
    config = {"argv": list(sys.argv[1:] if argv is None else argv)}
    progress = False if args.no_progress else None
    for env_id in env_ids:
        start = time.time()
        run_dir = measure(env_id, args.policy, args.episodes, args.seed, args.out, args.env_kwargs, config, progress)
        print(f"{summary_line(run_dir)}  ({time.time() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
