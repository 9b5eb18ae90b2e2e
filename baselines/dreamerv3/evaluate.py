"""Play N evaluation episodes from SheepRL DreamerV3 checkpoints into ``evals.jsonl`` (baselines.md §2.3).

    python -m baselines.dreamerv3.evaluate RUN_DIR_OR_CHECKPOINT [--episodes N] [--out DIR] [--accelerator cpu]

A run directory (``baselines.dreamerv3.train``'s ``--out``) means every checkpoint it kept. Records go to
``<out>/evals.jsonl`` (default ``<run>/evaluate``), keyed by simulator steps, with the same episode seeds
as the evaluation during training, and a line per checkpoint is printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from baselines.dreamerv3.evaluation import checkpoint_policy_step, evaluate_state, load_run_config


def find_checkpoints(path: Path) -> list[Path]:
    """A checkpoint file itself, or every ``ckpt_*.ckpt`` under a run directory, oldest policy step first."""
    if path.is_file():
        return [path]
    found = sorted(path.rglob("ckpt_*_0.ckpt"), key=checkpoint_policy_step)
    if not found:
        raise SystemExit(f"{path}: no SheepRL checkpoints (ckpt_<step>_0.ckpt) found")
    return found


def run_root(checkpoint: Path) -> Path:
    """The run directory of a checkpoint ``<run>/sheeprl/<root>/<name>/version_<n>/checkpoint/<ckpt>``."""
    for parent in checkpoint.parents:
        if (parent / "run.json").exists():
            return parent
    return checkpoint.parent


def main(argv: list[str] | None = None) -> list:
    from lightning import Fabric
    from sheeprl.utils import fs

    from sold_envs.protocol import RunWriter

    parser = argparse.ArgumentParser(prog="python -m baselines.dreamerv3.evaluate", description=__doc__.split("\n")[0])
    parser.add_argument("path", type=Path, help="a run directory or a checkpoint file")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None, help="folder for evals.jsonl (default <run>/evaluate)")
    parser.add_argument("--accelerator", default="cpu", help="cpu or cuda")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    checkpoints = find_checkpoints(args.path.resolve())
    out = args.out or run_root(checkpoints[0]) / "evaluate"
    writer = RunWriter(out)
    fabric = Fabric(accelerator=args.accelerator, devices=1)
    records = []
    for checkpoint in checkpoints:
        cfg = load_run_config(checkpoint)
        state = fs.load_checkpoint(fabric, str(checkpoint), weights_only=False)
        record = evaluate_state(
            fabric, cfg, state, checkpoint_policy_step(checkpoint), args.episodes, str(checkpoint.name)
        )
        writer.eval(record)
        records.append(record)
        rate = "-" if record.success_rate is None else f"{record.success_rate:.2f}"
        print(f"{checkpoint.name}: {record.env_steps} env steps, return {record.return_mean:.3f}, success {rate}")
    print(f"{len(records)} evaluations in {out / 'evals.jsonl'}")
    return records


if __name__ == "__main__":
    main()
