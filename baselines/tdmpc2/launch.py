"""Train the official TD-MPC2 on a sold-envs task and log in the shared results schema (baselines.md §3.3).

    python -m baselines.tdmpc2.launch --tdmpc2-dir CLONE [--out RUN_DIR] <hydra overrides>
    e.g. ... task=ours-SOLD/ReachSpecific-v0 obs=rgb model_size=5 seed=0 steps=50000 eval_freq=1500
         eval_episodes=5 enable_wandb=false

Checks the clone's commit against ``UPSTREAM_COMMIT``, patches upstream's modules in memory
(``patches``), then runs the clone's own ``train.py`` as ``__main__`` with the overrides as its
``sys.argv`` (importing it as a module breaks Hydra's ``config_path='.'``). Needs CUDA, as upstream does.
"""

from __future__ import annotations

import argparse
import json
import os
import runpy
import sys
from pathlib import Path

from baselines.tdmpc2 import patches
from baselines.tdmpc2.clone import find_clone
from baselines.tdmpc2.session import Session


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m baselines.tdmpc2.launch", description=__doc__.split("\n")[0])
    p.add_argument("--tdmpc2-dir", required=True, help="a clone of nicklashansen/tdmpc2 at UPSTREAM_COMMIT")
    p.add_argument("--out", help="run directory (default: runs/tdmpc2/<env id, path-safe>/seed<k>)")
    p.add_argument("--preset", help="preset name for run.json (default: model_size=<N>; use *_smoke for CI)")
    p.add_argument("--env-kwargs", default="{}", help="JSON kwargs for gymnasium.make, e.g. '{\"fast_render\": true}'")
    p.add_argument("--seed-steps", type=int, help="override upstream's max(1000, 5 x episode length)")
    p.add_argument("--allow-other-commit", action="store_true", help="run a clone at another commit anyway")
    p.add_argument("overrides", nargs="*", help="Hydra overrides for train.py, e.g. task=ours-SOLD/ReachSpecific-v0")
    return p


def main(argv: list[str] | None = None) -> int:
    """Run one training job; return its exit status (0 on success)."""
    cli = parser()
    args = cli.parse_intermixed_args(argv)
    try:
        env_kwargs = json.loads(args.env_kwargs)
    except json.JSONDecodeError:
        env_kwargs = None
    if not isinstance(env_kwargs, dict):
        cli.error(f"--env-kwargs must be a JSON object, got {args.env_kwargs!r}")
    out = Path(args.out).resolve() if args.out else None
    if out is not None and (out / "run.json").exists():
        cli.error(f"{out} already holds a run; pass another --out or remove it")
    clone = find_clone(args.tdmpc2_dir, allow_other_commit=args.allow_other_commit)
    session = Session(
        commit=clone.commit,
        out=out,
        launch_cwd=Path.cwd(),
        overrides=list(args.overrides),
        env_kwargs=env_kwargs,
        preset=args.preset,
        seed_steps=args.seed_steps,
    )
    os.environ.setdefault("MUJOCO_GL", "egl")  # as upstream's train.py, before anything imports mujoco
    saved_argv, saved_cwd = sys.argv, Path.cwd()
    try:
        patches.install(clone.code_dir, session)
        # Upstream is run from its own folder (its README: cd tdmpc2; python train.py), so its logs/ and
        # Hydra's outputs/ land in the clone; every path of ours is absolute by now.
        os.chdir(clone.code_dir)
        sys.argv = [str(clone.train_script), *args.overrides]
        try:
            runpy.run_path(str(clone.train_script), run_name="__main__")
        except SystemExit as exit_:  # Hydra exits 1 after reporting an error
            if exit_.code not in (0, None):
                return exit_.code if isinstance(exit_.code, int) else 1
    finally:
        sys.argv = saved_argv
        os.chdir(saved_cwd)
    session.finish()  # end_time marks a run that completed
    if session.writer is not None:
        print(f"results: {session.writer.path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
