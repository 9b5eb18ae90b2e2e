"""Time, peak memory and FLOPs of one SOLD update (issue 5, agent.md §7, §17).

Each case runs in a fresh process (peak RSS is per process) on a random replay window: one warm-up update,
then ``--reps`` timed updates (all seven phases of agent.md §7 with their five optimiser steps). The FLOP
count (matmuls and convolutions, forward + backward) comes from ``torch.utils.flop_counter`` on one more
update. The reference's figures (agent.md §17.5, same kind of 2-core machine, 2 threads): about 154 CPU-s
per update at batch 8 × 18 (a linear fit; the batch-8 run itself was OOM-killed at 17.7 GB), about
19–20 GB, about 6 TFLOP. The ratio column is our CPU time over the reference's at the same batch.

The ``small`` row is the CPU preset with the slot cache (README R2: frozen SAVi, slots stored while acting,
no SAVi pass in the update); ``small before the CPU recipe`` rebuilds the small preset as it was before the
recipe (SAVi fine-tuning and the image loss through the decoder in every update, token width 128, 8
imagination starts), and the ratio column of those rows is its wall time over theirs. ``small, state
slots`` is the sold-state agent (README R5) on the same models.

    python benchmarks/update_step.py           # paper 8×18 (also with chunked decoding), the small cases
    python benchmarks/update_step.py --quick   # the small cases and debug only
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import resource
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fresh_process import run_in_fresh_process

REFERENCE_CPU_PER_SAMPLE = 154.0 / 8  # CPU-s, agent.md §17.5 (19.7 per sample by the linear fit)


def legacy_small():
    """The small preset as it was before the CPU recipe (commit 9816a2a): paper recipe, width 128."""
    from sold_agent.config import DynamicsConfig, LearnConfig, LoopConfig, SATConfig, preset

    small = preset("small")
    return dataclasses.replace(
        small,
        dynamics=DynamicsConfig(dim=128, heads=4, layers=2, ffn=256),
        sat=SATConfig(dim=128, heads=4, layers=2, ffn=256, head_hidden=256),
        learn=LearnConfig(),
        loop=LoopConfig(),
    )


def run_case(name: str, batch: int, chunk: int, reps: int, threads: int) -> dict:
    import numpy as np
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from sold_agent.agent import SOLDAgent
    from sold_agent.config import preset
    from sold_agent.data.replay import Window
    from sold_agent.world_model.state_slots import FEATURES

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    if name == "small-legacy":
        chosen = legacy_small()
    elif name == "small-state":
        chosen = preset("small", "state")
    else:
        chosen = preset(name)
    chosen = dataclasses.replace(
        chosen,
        # behavior_after 0: every timed update is a full one (R4 would hold actor and critic back)
        learn=dataclasses.replace(chosen.learn, batch_size=batch, behavior_after=0),
        savi=dataclasses.replace(chosen.savi, decode_chunk=chunk),
    )
    agent = SOLDAgent(chosen, action_dim=4)
    t = chosen.learn.seq_len
    rng = np.random.default_rng(0)
    first = np.zeros((batch, t), bool)
    first[:, 0] = True
    window = Window(
        rng.integers(0, 256, (batch, t, 64, 64, 3), dtype=np.uint8),
        rng.uniform(-1, 1, (batch, t, 4)).astype(np.float32),
        rng.normal(size=(batch, t)).astype(np.float32),
        first,
        np.zeros((batch, t), bool),
    )
    if agent.uses_slot_cache:
        shape = (7, FEATURES) if chosen.learn.autoencoder == "state" else (chosen.savi.num_slots, chosen.savi.slot_dim)
        window.slots = rng.normal(size=(batch, t, *shape)).astype(np.float32)
    agent.train_step(window)
    walls, cpus = [], []
    for _ in range(reps):
        wall, cpu = time.perf_counter(), time.process_time()
        agent.train_step(window)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    with FlopCounterMode(display=False) as counter:
        agent.train_step(window)
    params = sum(
        p.numel()
        for g in ("autoencoder", "dynamics", "reward", "actor", "critic")
        for p in getattr(agent, g).parameters()
        if p.requires_grad and (g != "autoencoder" or not agent.uses_slot_cache)
    )
    return {
        "wall": sorted(walls)[len(walls) // 2],
        "cpu": sorted(cpus)[len(cpus) // 2],
        "peak_gb": peak,
        "tflop": counter.get_total_flops() / 1e12,
        "params": params,
    }


CASES = [  # (label, preset, batch, decode chunk)
    ("paper", "paper", 8, 0),
    ("paper, chunked decoding (16 frames)", "paper", 8, 16),
    ("small before the CPU recipe", "small-legacy", 8, 0),
    ("small (slot cache)", "small", 8, 0),
    ("small, state slots", "small-state", 8, 0),
    ("debug", "debug", 2, 0),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reps", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case:
        name, batch, chunk = args.case.split(",")
        print(json.dumps(run_case(name, int(batch), int(chunk), args.reps, args.threads)))
        return
    cases = [c for c in CASES if not args.quick or c[1] != "paper"]
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, {args.threads} torch threads, "
        f"{args.reps} timed updates per case (median), fresh process per case"
    )
    header = (
        f"{'case':<36} {'batch':>6} {'params':>8} {'wall s':>7} {'CPU s':>7} {'peak GB':>8} {'TFLOP':>6} "
        f"{'vs ref CPU / small before':>26}"
    )
    print(header)
    print("-" * len(header))
    legacy_wall = None
    for label, name, batch, chunk in cases:
        r = run_in_fresh_process(__file__, f"{name},{batch},{chunk}", args.reps, args.threads)
        if isinstance(r, str):
            print(f"{label:<36} {batch:>4}×18 failed: {r}")
            continue
        if name == "small-legacy":
            legacy_wall = r["wall"]
        ratio = "-"
        if name == "paper":
            ratio = f"{r['cpu'] / (REFERENCE_CPU_PER_SAMPLE * batch):.2f}"
        elif name in ("small", "small-state") and legacy_wall:
            ratio = f"{legacy_wall / r['wall']:.1f}x faster"
        print(
            f"{label:<36} {batch:>6} {r['params'] / 1e6:>7.2f}M {r['wall']:>7.2f} {r['cpu']:>7.2f} "
            f"{r['peak_gb']:>8.1f} {r['tflop']:>6.2f} {ratio:>26}"
        )
    print(
        "reference (agent.md §17.5): ≈154 CPU-s per update at batch 8 × 18, ≈19–20 GB (OOM-killed in 24 GB), "
        "≈5.98 TFLOP (reference config: 3 SAT layers, no registers, fine-tuning off)"
    )


if __name__ == "__main__":
    main()
