"""Time and peak memory of one SAVi pre-training step (issue 4, agent.md §17.5).

Every case runs in its own fresh process (peak RSS is per process): one warm-up step, then ``--reps``
timed steps (forward, backward, clipping, Adam) on random images. Printed side by side:

- ours, paper preset, batch 64 × 8 frames: in one pass, with checkpointed chunked decoding, and in
  micro-batches of 8 sequences with summed gradients (the same step);
- ours, paper preset, batches 4 and 8 (the per-sample figure);
- the peer: the same model with the first decoder conv run on the materialised broadcast, NCHW layout
  (what the reference does), at batches 4 and 8;
- ours, small preset, at its own batch (32 × 4) and at 64 × 8.

The reference's own figures (agent.md §17.5, measured on the same kind of 2-core machine, 2 threads):
3.55 CPU-s per sample + 4.7 s per step, about 41 GB at batch 64. Ratios are CPU time per step of ours
over the reference's fit at the same batch, and over the peer where the peer ran.

    python benchmarks/savi_step.py            # all cases (about 10 minutes on 2 cores)
    python benchmarks/savi_step.py --quick    # batches 4 and 8 only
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

REFERENCE_PER_SAMPLE, REFERENCE_PER_STEP = 3.55, 4.7  # CPU-s, agent.md §17.5


def run_case(preset_name: str, batch: int, seq: int, variant: str, reps: int, threads: int) -> dict:
    import torch
    import torch.nn.functional as F

    from sold_agent.config import preset
    from sold_agent.train.pretrain import train_step
    from sold_agent.world_model.savi.decoder import BroadcastConv
    from sold_agent.world_model.savi.model import SAVi

    torch.set_num_threads(threads)
    torch.manual_seed(0)
    config = preset(preset_name).savi
    micro = 8 if variant == "micro" else 0
    if variant == "chunked":
        config = dataclasses.replace(config, decode_chunk=max(1, batch * seq // 8))
    if variant == "peer":
        config = dataclasses.replace(config, channels_last=False)

        def materialised(self, slots):
            grid = self.position(self.grid).permute(2, 0, 1)[None]
            x = slots[:, :, None, None].expand(-1, -1, *grid.shape[-2:]) + grid
            return F.conv2d(x, self.conv.weight, self.conv.bias, padding=self.conv.padding)

        BroadcastConv.forward = materialised
    model = SAVi(config)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    images = torch.rand(batch, seq, 3, config.image_size, config.image_size)
    train_step(model, optimizer, images, 0.05, micro)  # warm-up
    walls, cpus = [], []
    for _ in range(reps):
        wall, cpu = time.perf_counter(), time.process_time()
        train_step(model, optimizer, images, 0.05, micro)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    peak_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    walls.sort()
    cpus.sort()
    return {"wall": walls[len(walls) // 2], "cpu": cpus[len(cpus) // 2], "peak_gb": peak_gb}


CASES = [  # (label, preset, batch, seq, variant)
    ("peer paper (materialised broadcast)", "paper", 4, 8, "peer"),
    ("ours paper", "paper", 4, 8, "ours"),
    ("peer paper (materialised broadcast)", "paper", 8, 8, "peer"),
    ("ours paper", "paper", 8, 8, "ours"),
    ("ours paper", "paper", 64, 8, "ours"),
    ("ours paper, chunked decoding", "paper", 64, 8, "chunked"),
    ("ours paper, micro-batches of 8", "paper", 64, 8, "micro"),
    ("ours small", "small", 32, 4, "ours"),
    ("ours small", "small", 64, 8, "ours"),
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reps", type=int, default=2)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="batches 4 and 8 only")
    parser.add_argument("--only", help="run only the cases whose label contains this text")
    parser.add_argument("--case", help=argparse.SUPPRESS)  # internal: preset,batch,seq,variant
    args = parser.parse_args()
    if args.case:
        name, batch, seq, variant = args.case.split(",")
        print(json.dumps(run_case(name, int(batch), int(seq), variant, args.reps, args.threads)))
        return
    cases = [c for c in CASES if (not args.quick or c[2] <= 8) and (not args.only or args.only in c[0])]
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, {args.threads} torch threads, "
        f"{args.reps} timed steps per case (median), fresh process per case"
    )
    header = (
        f"{'case':<38} {'batch':>7} {'wall s':>8} {'CPU s':>8} {'CPU s/sample':>12} {'peak GB':>8} "
        f"{'vs ref':>7} {'vs peer':>8}"
    )
    print(header)
    print("-" * len(header))
    peer_cpu: dict[tuple, float] = {}
    for label, name, batch, seq, variant in cases:
        r = run_in_fresh_process(__file__, f"{name},{batch},{seq},{variant}", args.reps, args.threads)
        if isinstance(r, str):
            print(f"{label:<38} {batch:>4}×{seq:<2} failed: {r}")
            continue
        if variant == "peer":
            peer_cpu[(name, batch, seq)] = r["cpu"]
        reference = REFERENCE_PER_SAMPLE * batch + REFERENCE_PER_STEP if name == "paper" and seq == 8 else None
        vs_ref = f"{r['cpu'] / reference:.2f}" if reference else "-"
        peer = peer_cpu.get((name, batch, seq))
        vs_peer = f"{r['cpu'] / peer:.2f}" if peer and variant != "peer" else "-"
        print(
            f"{label:<38} {batch:>4}×{seq:<2} {r['wall']:>8.1f} {r['cpu']:>8.1f} {r['cpu'] / batch:>12.2f} "
            f"{r['peak_gb']:>8.1f} {vs_ref:>7} {vs_peer:>8}"
        )
    print(
        f"reference (agent.md §17.5): {REFERENCE_PER_SAMPLE} CPU-s/sample + {REFERENCE_PER_STEP} s/step, "
        "≈41 GB at batch 64 (not runnable in 24 GB)"
    )


if __name__ == "__main__":
    main()
