"""Throughput benchmark: SOLD tasks against gymnasium-robotics' Fetch, side by side in one run.

Per task: agent steps per second (action repeat 2, one observation render per agent step, random
actions, resets included), the median ``reset()`` time (with and without the first frame's render), and
our overhead over the raw MuJoCo calls a step makes (two ``mj_step(nstep=20)`` and one render), timed
inside ``step()`` on the same trajectory. The peer is ``FetchPickAndPlaceDense-v4`` stepping once and
rendering 64x64 per step. Blocks of steps alternate between the contenders so that machine noise hits
both alike.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import gymnasium
import mujoco
import numpy as np

from sold_envs.suites.catalog import WRAPPERS
from sold_envs.tasks.catalog import TASKS

PEER_ID = "FetchPickAndPlaceDense-v4"


@dataclass
class Row:
    task: str
    steps_per_s: float
    peer_steps_per_s: float
    ratio: float
    reset_ms: float
    reset_state_ms: float
    raw_ms: float
    step_ms: float
    overhead: float


def _rate(fn: Callable[[], None], n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - start)


def _stepper(env: gymnasium.Env, seed: int, render: bool) -> Callable[[], None]:
    """One agent step per call with seeded random actions; resets (included) at episode ends."""
    env.reset(seed=seed)
    rng, shape = np.random.default_rng(seed), env.action_space.shape

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, size=shape).astype(np.float32))
        if render:
            # Gymnasium's MujocoRenderer does not make its GL context current before rendering, so after
            # another env rendered it would draw into that env's context (envs.md §8.6): wrong frames, and
            # wrong timings. Make it current, as a correct user of several envs must.
            env.unwrapped.mujoco_renderer.viewer.make_context_current()
            env.render()
        if terminated or truncated:
            env.reset()

    return step


def _step_overhead(env: gymnasium.Env, n: int, seed: int) -> tuple[float, float]:
    """(ms per ``step()``, ms of it inside the raw MuJoCo calls), on the same trajectory, resets untimed.

    The raw calls are the two ``mujoco.mj_step(nstep=20)`` and the observation render (scene update,
    GL render, pixel read and flip), timed by wrapping them for the duration of the measurement.
    """
    inner = env.unwrapped
    renderer = inner._renderer(*inner._obs_key)
    raw = [0.0]

    def timed(fn: Callable) -> Callable:
        def call(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                raw[0] += time.perf_counter() - start

        return call

    actions = np.random.default_rng(seed).uniform(-1, 1, size=(n, 4)).astype(np.float32)
    original_step, original_render = mujoco.mj_step, renderer.render
    mujoco.mj_step, renderer.render = timed(original_step), timed(original_render)
    try:
        elapsed, done = 0.0, True
        for action in actions:
            if done:  # resets are not part of the step: drop the raw time they spend
                before = raw[0]
                env.reset()
                raw[0] = before
            start = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(action)
            elapsed += time.perf_counter() - start
            done = terminated or truncated
    finally:
        mujoco.mj_step, renderer.render = original_step, original_render
    env.reset()  # leave a fresh episode for the next timed block
    return 1000 * elapsed / n, 1000 * raw[0] / n


def _peer() -> gymnasium.Env:
    import gymnasium_robotics

    gymnasium.register_envs(gymnasium_robotics)
    env = gymnasium.make(PEER_ID, render_mode="rgb_array", width=64, height=64)
    env.reset(seed=0)
    env.render()  # creates the viewer and its GL context
    return env


def _median_ms(fn: Callable[[], object], n: int) -> float:
    times = []
    for _ in range(n):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def bench_task(task_id: str, peer_step: Callable[[], None], steps: int, repeats: int, seed: int, **kwargs) -> Row:
    env = gymnasium.make(task_id, **kwargs)
    inner = env.unwrapped
    step = _stepper(env, seed, render=False)
    ours, peers, overheads = [], [], []
    for _ in range(repeats):  # interleaved blocks
        ours.append(_rate(step, steps))
        peers.append(_rate(peer_step, steps))
        overheads.append(_step_overhead(env, steps, seed))
    reset_ms = _median_ms(lambda: env.reset(), 5 * repeats)

    # Everything reset() does except rendering the first observation.
    reset_state_ms = _median_ms(lambda: inner.new_episode(*inner.distractor_range), 5 * repeats)
    env.close()
    rate, peer_rate = statistics.median(ours), statistics.median(peers)
    step_ms = statistics.median(o[0] for o in overheads)
    raw_ms = statistics.median(o[1] for o in overheads)
    return Row(
        task=task_id,
        steps_per_s=rate,
        peer_steps_per_s=peer_rate,
        ratio=rate / peer_rate,
        reset_ms=reset_ms,
        reset_state_ms=reset_state_ms,
        raw_ms=raw_ms,
        step_ms=step_ms,
        overhead=statistics.median(o[0] / o[1] - 1.0 for o in overheads),
    )


def reset_profile(task_id: str, repeats: int = 40) -> dict[str, float]:
    """Median ms of each part of ``reset()``: the scene draw, then the render split into scene update,
    GL command submission, rasterisation (``glFinish``) and pixel read-back; with and without MSAA."""
    from OpenGL import GL

    out: dict[str, float] = {}
    for fast in (False, True):
        env = gymnasium.make(task_id, fast_render=fast)
        inner = env.unwrapped
        env.reset(seed=0)
        renderer = inner._renderer(*inner._obs_key)
        parts: dict[str, list[float]] = {k: [] for k in ("scene", "update", "submit", "rasterise", "read")}
        for _ in range(repeats):
            t0 = time.perf_counter()
            inner.new_episode(*inner.distractor_range)
            t1 = time.perf_counter()
            mujoco.mjv_updateScene(
                inner.model, inner.data, renderer._option, renderer._perturb, renderer._camera,
                mujoco.mjtCatBit.mjCAT_ALL, renderer._scene,
            )  # fmt: skip
            renderer._gl.make_current()
            t2 = time.perf_counter()
            mujoco.mjr_render(renderer._rect, renderer._scene, renderer._con)
            t3 = time.perf_counter()
            GL.glFinish()
            t4 = time.perf_counter()
            mujoco.mjr_readPixels(renderer._buffer, None, renderer._rect, renderer._con)
            renderer._buffer[::-1].copy()
            t5 = time.perf_counter()
            for key, a, b in (("scene", t0, t1), ("update", t1, t2), ("submit", t2, t3), ("rasterise", t3, t4),
                              ("read", t4, t5)):  # fmt: skip
                parts[key].append(1000 * (b - a))
        label = "no MSAA" if fast else "4x MSAA"
        out.update({f"{label} {k}": statistics.median(v) for k, v in parts.items()})
        env.close()
    return out


def format_table(rows: list[Row], peer_reset_ms: float) -> str:
    lines = [
        "| task | agent steps/s | Fetch peer steps/s | ratio | reset ms (median) | reset w/o render ms | "
        "raw MuJoCo ms/step | our step() ms | overhead |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.task} | {r.steps_per_s:.1f} | {r.peer_steps_per_s:.1f} | {r.ratio:.2f}x | {r.reset_ms:.2f} | "
            f"{r.reset_state_ms:.2f} | {r.raw_ms:.2f} | {r.step_ms:.2f} | {100 * r.overhead:+.1f} % |"
        )
    lines.append(f"\nFetch peer ({PEER_ID}, 64x64 render every step): median reset {peer_reset_ms:.2f} ms (no render)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sold-envs bench", description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100, help="agent steps per timed block")
    parser.add_argument("--repeats", type=int, default=5, help="interleaved blocks per contender")
    parser.add_argument("--tasks", nargs="*", default=[t.id for t in TASKS])
    parser.add_argument("--fast-render", action="store_true", help="benchmark with MSAA off")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="also write the rows to this JSON file")
    parser.add_argument("--profile-reset", metavar="TASK", help="only print where reset() spends its time")
    args = parser.parse_args(argv)
    task_ids = [t.id for t in TASKS]
    for env_id in [*args.tasks, *([args.profile_reset] if args.profile_reset else [])]:
        if env_id in task_ids:
            continue
        if env_id in (w.id for w in WRAPPERS):
            parser.error(
                f"{env_id} is a dm_control / Meta-World id: this benchmark compares the eight SOLD tasks with "
                "gymnasium-robotics' Fetch. The wrappers have their own, against the stock pixel paths: "
                "python -m sold_envs.suites.bench (benchmarks/wrapper_throughput.py)"
            )
        parser.error(f"unknown task {env_id!r}; the tasks: {', '.join(task_ids)}")
    if args.profile_reset:
        for key, value in reset_profile(args.profile_reset).items():
            print(f"{key:<22} {value:7.3f} ms")
        return 0

    peer = _peer()
    peer_step = _stepper(peer, args.seed, render=True)
    peer_reset_ms = _median_ms(lambda: peer.reset(), 5 * args.repeats)
    print(
        f"# env throughput: {platform.node()} ({platform.machine()}, {platform.processor() or 'cpu'}), "
        f"mujoco {mujoco.__version__}, gymnasium {gymnasium.__version__}, "
        f"{'MSAA off' if args.fast_render else '4x MSAA'}, {args.repeats} x {args.steps} steps",
        flush=True,
    )
    rows = []
    try:
        for task_id in args.tasks:
            row = bench_task(task_id, peer_step, args.steps, args.repeats, args.seed, fast_render=args.fast_render)
            rows.append(row)
            print(f"  {task_id}: {row.steps_per_s:.1f} agent steps/s", flush=True)
    finally:
        peer.close()
    print(format_table(rows, peer_reset_ms))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": [asdict(r) for r in rows], "peer_reset_ms": peer_reset_ms}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
