"""``sold-envs``: list the tasks, play episodes into videos, draw the gallery, run the benchmark."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import sold_envs
from sold_envs.rollout import POLICIES, play_many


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


def _play(env_id: str, policy: str, episodes: int, seed: int, video: bool, size: int) -> tuple[list, float]:
    env = sold_envs.make(env_id, render_mode="rgb_array" if video else None, render_size=size)
    try:
        total = episodes * env.unwrapped.max_episode_steps
        with _progress(total, env_id) as bar:
            results = list(play_many(env, policy, episodes, seed, video=video, on_step=lambda: bar.update()))
        return results, env.metadata["render_fps"]
    finally:
        env.close()


def _summary(env_id: str, policy: str, results: list) -> dict:
    return {
        "env": env_id,
        "policy": policy,
        "episodes": len(results),
        "seeds": [r.seed for r in results],
        "success_rate": float(np.mean([r.success for r in results])),
        "mean_return": float(np.mean([r.episode_return for r in results])),
        "returns": [round(r.episode_return, 4) for r in results],
    }


def cmd_play(args: argparse.Namespace) -> int:
    from sold_envs.media import write_video

    if args.out is not None and Path(args.out).suffix.lower() != ".mp4":
        raise SystemExit(f"error: --out must be an .mp4 file, got {args.out}")
    results, fps = _play(args.env_id, args.policy, args.episodes, args.seed, args.out is not None, args.size)
    for r in results:
        print(f"seed {r.seed}: return {r.episode_return:.3f}, success {r.success}, {r.length} agent steps")
    summary = _summary(args.env_id, args.policy, results)
    print(f"success rate {summary['success_rate']:.2f}, mean return {summary['mean_return']:.3f}")
    if args.out is not None:
        path = write_video(args.out, [f for r in results for f in r.frames], fps=fps)
        print(f"wrote {path}")
    return 0


def gallery_image(seed: int = 0, size: int = 256) -> np.ndarray:
    """One labelled first frame per task, in a 4 x 2 grid."""
    from sold_envs.media import labelled_grid

    frames, labels = [], []
    for task in sold_envs.list_tasks():
        env = sold_envs.make(task.id, render_mode="rgb_array", render_size=size)
        env.reset(seed=seed)
        frames.append(env.render())
        labels.append(task.paper_name)
        env.close()
    return labelled_grid(frames, labels, columns=4)


def cmd_gallery(args: argparse.Namespace) -> int:
    from sold_envs.media import write_png

    print(f"wrote {write_png(args.out, gallery_image(args.seed, args.size))}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """A scripted-policy video of every task plus the gallery and a summary, into one run folder."""
    from sold_envs.media import write_png, write_video

    out = Path(args.out)
    if out.exists() and any(out.iterdir()) and not args.overwrite:
        raise SystemExit(f"error: {out} is not empty; pass --overwrite or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    summaries = []
    for task in sold_envs.list_tasks():
        results, fps = _play(task.id, "scripted", args.episodes, args.seed, True, args.size)
        name = task.id.split("/")[1]
        write_video(out / f"{name}.mp4", [f for r in results for f in r.frames], fps=fps)
        summaries.append(_summary(task.id, "scripted", results))
        print(f"{task.id}: success {summaries[-1]['success_rate']:.2f} -> {out / (name + '.mp4')}", flush=True)
    write_png(out / "gallery.png", gallery_image(args.seed, args.size))
    (out / "summary.json").write_text(json.dumps(summaries, indent=2))
    print(f"wrote {len(summaries)} videos, gallery.png and summary.json to {out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sold-envs", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="the registered task ids with one-line descriptions").set_defaults(fn=cmd_list)

    play = sub.add_parser("play", help="play episodes with a random or scripted policy, optionally into an mp4")
    play.add_argument("env_id")
    play.add_argument("--policy", choices=POLICIES, default="scripted")
    play.add_argument("--episodes", type=int, default=1)
    play.add_argument("--seed", type=int, default=0)
    play.add_argument("--out", help="write the episodes as one .mp4 video")
    play.add_argument("--size", type=int, default=256, help="video frame size in pixels")
    play.set_defaults(fn=cmd_play)

    gallery = sub.add_parser("gallery", help="one labelled frame per task as a PNG")
    gallery.add_argument("--out", required=True)
    gallery.add_argument("--seed", type=int, default=0)
    gallery.add_argument("--size", type=int, default=256)
    gallery.set_defaults(fn=cmd_gallery)

    demo = sub.add_parser("demo", help="a scripted-policy video of every task, the gallery and a summary")
    demo.add_argument("--out", required=True, help="run folder")
    demo.add_argument("--episodes", type=int, default=1)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--size", type=int, default=256)
    demo.add_argument("--overwrite", action="store_true", help="write into a non-empty folder")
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
    except sold_envs.UnknownEnvError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
