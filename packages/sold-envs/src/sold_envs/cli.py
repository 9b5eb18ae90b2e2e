"""``sold-envs``: list the tasks, play episodes into videos, draw the gallery, run the benchmark.

``play``, ``gallery`` and ``demo`` take every id ``sold-envs list`` prints (the generic ``SOLD/DMC-v0`` and
``SOLD/MW-v0`` with ``--env-kwargs``); success is shown as n/a where an env has none (dm_control).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

import sold_envs
from sold_envs.policies import has_scripted_policy
from sold_envs.rollout import POLICIES, Episode, default_policy, play_many

# The generic wrapper ids need kwargs to name a task.
GENERIC_EXAMPLES = {"SOLD/DMC-v0": '{"domain": "walker", "task": "walk"}', "SOLD/MW-v0": '{"task": "drawer-open-v3"}'}


class CliError(Exception):
    """A user error: printed as ``error: ...`` with exit status 2."""


def _env_kwargs(text: str) -> dict[str, Any]:
    """A JSON object of constructor kwargs, e.g. '{"domain": "walker", "task": "walk"}'."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"--env-kwargs must be a JSON object: {error}") from error
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"--env-kwargs must be a JSON object, got {text}")
    return value


def _make(env_id: str, **kwargs: Any) -> gymnasium.Env:
    """``sold_envs.make`` with the env's own argument errors turned into CLI errors (no traceback)."""
    try:
        return sold_envs.make(env_id, **kwargs)
    except sold_envs.UnknownEnvError:
        raise
    except (ValueError, TypeError, gymnasium.error.Error) as error:
        example = GENERIC_EXAMPLES.get(env_id)
        hint = f" (on the command line: --env-kwargs '{example}')" if example and isinstance(error, ValueError) else ""
        raise CliError(f"{env_id}: {error}{hint}") from error


def _success_text(success: bool | None) -> str:
    return "n/a" if success is None else str(success)


def _rate_text(rate: float | None) -> str:
    return "n/a" if rate is None else f"{rate:.2f}"


def _progress(total: int, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="step", disable=None, leave=False)


def cmd_list(args: argparse.Namespace) -> int:
    width = max(len(t.id) for t in (*sold_envs.list_tasks(), *sold_envs.list_wrappers()))
    for task in sold_envs.list_tasks():
        print(f"{task.id:<{width}}  {task.description}")
    for wrapper in sold_envs.list_wrappers():
        print(f"{wrapper.id:<{width}}  {wrapper.description} [needs sold-envs[{wrapper.extra}]]")
    return 0


def _play(
    env_id: str,
    policy: str | None,
    episodes: int,
    seed: int,
    video: bool,
    size: int,
    env_kwargs: dict[str, Any] | None = None,
) -> tuple[list[Episode], float, str]:
    """Play ``episodes`` episodes; returns them, the video fps and the policy used (``None``: the env's
    scripted policy where it has one, else random)."""
    env = _make(env_id, render_mode="rgb_array" if video else None, render_size=size, **(env_kwargs or {}))
    try:
        policy = default_policy(env) if policy is None else policy
        if policy == "scripted" and not has_scripted_policy(env):
            raise CliError(f"{env_id} has no scripted policy (dm_control has none): use --policy random")
        total = episodes * env.unwrapped.max_episode_steps
        with _progress(total, env_id) as bar:
            results = list(play_many(env, policy, episodes, seed, video=video, on_step=lambda: bar.update()))
        return results, env.metadata["render_fps"], policy
    finally:
        env.close()


def _summary(env_id: str, policy: str, results: list[Episode]) -> dict[str, Any]:
    """One env's summary; ``success_rate`` is None for envs without a success signal (dm_control)."""
    has_success = all(r.success is not None for r in results)
    return {
        "env": env_id,
        "policy": policy,
        "episodes": len(results),
        "seeds": [r.seed for r in results],
        "success_rate": float(np.mean([r.success for r in results])) if has_success else None,
        "mean_return": float(np.mean([r.episode_return for r in results])),
        "returns": [round(r.episode_return, 4) for r in results],
    }


def cmd_play(args: argparse.Namespace) -> int:
    from sold_envs.media import write_video

    if args.out is not None and Path(args.out).suffix.lower() != ".mp4":
        raise SystemExit(f"error: --out must be an .mp4 file, got {args.out}")
    results, fps, policy = _play(
        args.env_id, args.policy, args.episodes, args.seed, args.out is not None, args.size, args.env_kwargs
    )
    if args.policy is None:
        print(f"policy: {policy}")
    for r in results:
        print(
            f"seed {r.seed}: return {r.episode_return:.3f}, success {_success_text(r.success)}, {r.length} agent steps"
        )
    summary = _summary(args.env_id, policy, results)
    print(f"success rate {_rate_text(summary['success_rate'])}, mean return {summary['mean_return']:.3f}")
    if args.out is not None:
        path = write_video(args.out, [f for r in results for f in r.frames], fps=fps)
        print(f"wrote {path}")
    return 0


def _task_ids() -> list[str]:
    return [task.id for task in sold_envs.list_tasks()]


def gallery_image(
    seed: int = 0, size: int = 256, ids: list[str] | None = None, env_kwargs: dict[str, Any] | None = None
) -> np.ndarray:
    """One labelled first frame per id (default: the eight tasks, in a 4 x 2 grid)."""
    from sold_envs.media import labelled_grid

    names = {task.id: task.paper_name for task in sold_envs.list_tasks()}
    frames, labels = [], []
    for env_id in ids or _task_ids():
        env = _make(env_id, render_mode="rgb_array", render_size=size, **(env_kwargs or {}))
        try:
            env.reset(seed=seed)
            frames.append(env.render())
        finally:
            env.close()
        labels.append(names.get(env_id, env_id.removeprefix("SOLD/")))
    return labelled_grid(frames, labels, columns=min(4, len(frames)))


def cmd_gallery(args: argparse.Namespace) -> int:
    from sold_envs.media import write_png

    print(f"wrote {write_png(args.out, gallery_image(args.seed, args.size, args.ids, args.env_kwargs))}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """A scripted-policy video of every task (or of ``--ids``; random where an env has no scripted policy)
    plus the gallery and a summary, into one run folder."""
    from sold_envs.media import write_png, write_video

    out = Path(args.out)
    if out.exists() and any(out.iterdir()) and not args.overwrite:
        raise SystemExit(f"error: {out} is not empty; pass --overwrite or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    summaries = []
    ids = args.ids or _task_ids()
    for env_id in ids:
        results, fps, policy = _play(env_id, None, args.episodes, args.seed, True, args.size, args.env_kwargs)
        name = env_id.split("/")[1]
        write_video(out / f"{name}.mp4", [f for r in results for f in r.frames], fps=fps)
        summaries.append(_summary(env_id, policy, results))
        rate = _rate_text(summaries[-1]["success_rate"])
        print(f"{env_id} ({policy}): success {rate} -> {out / (name + '.mp4')}", flush=True)
    write_png(out / "gallery.png", gallery_image(args.seed, args.size, ids, args.env_kwargs))
    (out / "summary.json").write_text(json.dumps(summaries, indent=2))
    print(f"wrote {len(summaries)} videos, gallery.png and summary.json to {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sold-envs", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="the registered task ids with one-line descriptions").set_defaults(fn=cmd_list)

    env_kwargs = {
        "type": _env_kwargs,
        "default": {},
        "help": f"constructor kwargs as a JSON object, e.g. '{GENERIC_EXAMPLES['SOLD/DMC-v0']}' for SOLD/DMC-v0",
    }
    play = sub.add_parser("play", help="play episodes with a random or scripted policy, optionally into an mp4")
    play.add_argument("env_id", help="any id of `sold-envs list`")
    play.add_argument(
        "--policy",
        choices=POLICIES,
        default=None,
        help="default: scripted where the env has one (the eight tasks, Meta-World), else random (dm_control)",
    )
    play.add_argument("--env-kwargs", **env_kwargs)
    play.add_argument("--episodes", type=int, default=1)
    play.add_argument("--seed", type=int, default=0)
    play.add_argument("--out", help="write the episodes as one .mp4 video")
    play.add_argument("--size", type=int, default=256, help="video frame size in pixels")
    play.set_defaults(fn=cmd_play)

    gallery = sub.add_parser("gallery", help="one labelled frame per task as a PNG")
    gallery.add_argument("--out", required=True)
    gallery.add_argument("--ids", nargs="+", metavar="ID", help="these ids instead of the eight tasks")
    gallery.add_argument("--env-kwargs", **env_kwargs)
    gallery.add_argument("--seed", type=int, default=0)
    gallery.add_argument("--size", type=int, default=256)
    gallery.set_defaults(fn=cmd_gallery)

    demo = sub.add_parser("demo", help="a scripted-policy video of every task, the gallery and a summary")
    demo.add_argument("--out", required=True, help="run folder")
    demo.add_argument("--episodes", type=int, default=1)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--size", type=int, default=256)
    demo.add_argument("--overwrite", action="store_true", help="write into a non-empty folder")
    demo.add_argument("--ids", nargs="+", metavar="ID", help="these ids instead of the eight tasks")
    demo.add_argument("--env-kwargs", **env_kwargs)
    demo.set_defaults(fn=cmd_demo)

    sub.add_parser(
        "bench", help="throughput against gymnasium-robotics' Fetch (sold-envs bench --help)", add_help=False
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bench"]:  # the benchmark parses its own options
        from sold_envs import bench

        return bench.main(argv[1:])
    args = build_parser().parse_args(argv)
    if getattr(args, "episodes", 1) < 1:
        raise SystemExit("error: --episodes must be at least 1")
    try:
        return args.fn(args)
    except (sold_envs.UnknownEnvError, CliError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
