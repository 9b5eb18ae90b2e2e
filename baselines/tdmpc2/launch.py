"""Train the official TD-MPC2 on a sold-envs task and log in the shared results schema (baselines.md §3.3).

    python -m baselines.tdmpc2.launch --tdmpc2-dir CLONE [--out RUN_DIR] <hydra overrides>
    e.g. ... task=ours-SOLD/ReachSpecific-v0 obs=rgb model_size=5 seed=0 steps=50000 eval_freq=1500
         eval_episodes=5 enable_wandb=false

Checks the clone's commit against ``UPSTREAM_COMMIT``, the scale tier (``--preset``) and CUDA, patches
upstream's modules in memory (``patches``), then runs the clone's own ``train.py`` as ``__main__`` with the
overrides as its ``sys.argv`` (importing it as a module breaks Hydra's ``config_path='.'``). Needs CUDA, as
upstream does: without it the launcher stops before Hydra starts, saying so.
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
from baselines.tdmpc2.session import PAPER_MODEL_SIZE, TIERS, Session, TierError, resolve_tier


class CudaError(SystemExit):
    """No CUDA device; the message says what upstream needs."""


def cuda_status() -> str | None:
    """``None`` when torch sees a CUDA device, else why not (in words)."""
    try:
        import torch
    except ImportError:
        return "torch is not installed"
    if torch.cuda.is_available():
        return None
    if torch.version.cuda is None:
        return f"torch {torch.__version__} is a CPU-only build"
    return f"torch {torch.__version__} (CUDA {torch.version.cuda}) finds no CUDA device"


def require_cuda() -> None:
    """Stop with a message naming CUDA, where upstream's train.py would fail a bare assert inside Hydra."""
    why = cuda_status()
    if why is not None:
        raise CudaError(
            f"TD-MPC2 needs an NVIDIA GPU with CUDA, and {why}: the official train.py asserts "
            "torch.cuda.is_available() and puts its agent, buffer and scaler on cuda:0. Run it on a GPU machine "
            "with a CUDA build of torch (baselines/tdmpc2/README.md)."
        )


def override_value(overrides: list[str], key: str) -> str | None:
    """The value Hydra would take for ``key`` from the overrides (the last one wins), or ``None``."""
    value = None
    for item in overrides:
        name, eq, rest = item.partition("=")
        if eq and name.lstrip("+") == key:
            value = rest
    return value


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m baselines.tdmpc2.launch", description=__doc__.split("\n")[0])
    p.add_argument("--tdmpc2-dir", required=True, help="a clone of nicklashansen/tdmpc2 at UPSTREAM_COMMIT")
    p.add_argument("--out", help="run directory (default: runs/tdmpc2/<env id, path-safe>/seed<k>)")
    p.add_argument(
        "--preset",
        choices=TIERS,
        help=f"the scale tier run.json records (default: paper, for model_size={PAPER_MODEL_SIZE}); "
        "smoke: CI only, never a result",
    )
    p.add_argument("--env-kwargs", default="{}", help="JSON kwargs for gymnasium.make, e.g. '{\"fast_render\": true}'")
    p.add_argument("--seed-steps", type=int, help="override upstream's max(1000, 5 x episode length)")
    p.add_argument(
        "--keep-checkpoints", type=int, default=2, help="evaluation checkpoints kept, the newest (0: all; default 2)"
    )
    p.add_argument("--allow-other-commit", action="store_true", help="run a clone at another commit anyway")
    p.add_argument(
        "--skip-cuda-check",
        action="store_true",
        help="do not check for CUDA first (for the fake-upstream tests; the real train.py asserts it)",
    )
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
    try:
        tier = resolve_tier(args.preset, override_value(args.overrides, "model_size"))
    except TierError as error:
        cli.error(str(error))
    if args.keep_checkpoints < 0:
        cli.error("--keep-checkpoints must be >= 0")
    out = Path(args.out).resolve() if args.out else None
    if out is not None and (out / "run.json").exists():
        cli.error(f"{out} already holds a run; pass another --out or remove it")
    clone = find_clone(args.tdmpc2_dir, allow_other_commit=args.allow_other_commit)
    if not args.skip_cuda_check:
        require_cuda()  # before Hydra, whose output would bury upstream's bare AssertionError
    session = Session(
        commit=clone.commit,
        out=out,
        launch_cwd=Path.cwd(),
        overrides=list(args.overrides),
        env_kwargs=env_kwargs,
        preset=tier,
        seed_steps=args.seed_steps,
        keep_checkpoints=args.keep_checkpoints,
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
