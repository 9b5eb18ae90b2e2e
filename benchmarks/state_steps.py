"""The eight SOLD tasks without frames (``pixels=False``, what R22's state runs use) against the same tasks
rendering their 64×64 observation (the default), printed as a table.

Usage: python benchmarks/state_steps.py [--steps N] [--repeats R] [--tasks ID ...]

Both contenders step the same seeded random actions, resets included, in interleaved blocks of N agent
steps; the table gives the median ms per agent step of each and their ratio.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import gymnasium
import numpy as np

import sold_envs  # noqa: F401  (registers the SOLD/... ids)
from sold_envs.tasks.catalog import TASKS


def block_ms(env: gymnasium.Env, actions: np.ndarray) -> float:
    """Mean ms per agent step over ``actions``, with a reset (timed) whenever an episode ends."""
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return 1000 * (time.perf_counter() - start) / len(actions)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=200, help="agent steps per timed block")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved blocks per contender")
    parser.add_argument("--tasks", nargs="*", default=[t.id for t in TASKS])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    import mujoco  # after sold_envs, which chooses the GL backend before mujoco loads

    if args.steps < 1 or args.repeats < 1:
        parser.error("--steps and --repeats must be >= 1")
    print(
        f"# state steps: {platform.node()} ({platform.machine()}, {platform.processor() or 'cpu'}), "
        f"mujoco {mujoco.__version__}, {args.repeats} x {args.steps} steps"
    )
    print("| task | pixels=False ms/step | pixels=True ms/step | speed-up |")
    print("|---|---:|---:|---:|")
    for task_id in args.tasks:
        envs = {pixels: gymnasium.make(task_id, pixels=pixels) for pixels in (False, True)}
        times: dict[bool, list[float]] = {False: [], True: []}
        rng = np.random.default_rng(args.seed)
        for env in envs.values():
            env.reset(seed=args.seed)
        for _ in range(args.repeats):
            actions = rng.uniform(-1, 1, (args.steps, 4)).astype(np.float32)
            for pixels, env in envs.items():  # the same actions for both, in turn
                times[pixels].append(block_ms(env, actions))
        for env in envs.values():
            env.close()
        blind, seeing = statistics.median(times[False]), statistics.median(times[True])
        print(f"| {task_id} | {blind:.2f} | {seeing:.2f} | {seeing / blind:.1f}x |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
