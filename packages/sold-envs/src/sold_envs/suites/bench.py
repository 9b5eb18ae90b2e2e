"""Wrapper throughput: our dm_control and Meta-World pixel envs against the stock pixel paths.

An agent step is two simulator steps and one 64x64 frame for everyone: the peers are given the cheapest
stock route to that (Meta-World: two ``step`` calls of ``gymnasium.make('Meta-World/MT1', ...,
render_mode='rgb_array', width=64, height=64)`` then one ``render()``; dm_control: one plain step of the
suite env and one step of ``dm_control.suite.wrappers.pixels.Wrapper`` at 64x64 from camera 0). Blocks
of agent steps alternate between ours and the peer; the table shows medians.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from collections.abc import Callable

import gymnasium
import numpy as np

MW_TASKS = ("button-press-v3", "hammer-v3")
DMC_TASKS = (("cartpole", "balance"), ("finger", "spin"))


def _rate(step: Callable[[], None], n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        step()
    return n / (time.perf_counter() - start)


def _ours(env_id: str, seed: int, **kwargs) -> Callable[[], None]:
    env = gymnasium.make(env_id, **kwargs)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        if terminated or truncated:
            env.reset()

    return step


def _stock_metaworld(task: str, seed: int) -> Callable[[], None]:
    import metaworld  # noqa: F401  (registers the Meta-World ids)

    env = gymnasium.make("Meta-World/MT1", env_name=task, seed=seed, render_mode="rgb_array", width=64, height=64)
    env.reset(seed=seed)
    env.render()
    viewer = env.unwrapped.mujoco_renderer.viewer
    rng = np.random.default_rng(seed)

    def step() -> None:
        action = rng.uniform(-1, 1, 4)
        for _ in range(2):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        viewer.make_context_current()  # Gymnasium's renderer does not; without it frames are wrong
        env.render()

    return step


def _stock_dmc(domain: str, task: str, seed: int) -> Callable[[], None]:
    from dm_control import suite
    from dm_control.suite.wrappers import pixels

    inner = suite.load(domain, task, task_kwargs={"random": seed})
    env = pixels.Wrapper(inner, pixels_only=True, render_kwargs={"height": 64, "width": 64, "camera_id": 0})
    env.reset()
    spec = env.action_spec()
    rng = np.random.default_rng(seed)

    def step() -> None:
        action = rng.uniform(spec.minimum, spec.maximum)
        inner.step(action)  # first simulator step of the repeat, no frame
        if env.step(action).last():  # second step renders the agent's frame
            env.reset()

    return step


def compare(name: str, ours: Callable[[], None], peer: Callable[[], None], steps: int, repeats: int) -> tuple:
    mine, theirs = [], []
    for _ in range(repeats):
        mine.append(_rate(ours, steps))
        theirs.append(_rate(peer, steps))
    a, b = statistics.median(mine), statistics.median(theirs)
    print(f"  {name}: ours {a:.1f}, stock {b:.1f} agent steps/s", flush=True)
    return name, a, b, a / b


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40, help="agent steps per timed block")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--suites", nargs="*", default=["metaworld", "dmc"], choices=["metaworld", "dmc"])
    args = parser.parse_args(argv)
    print(f"# wrapper throughput: {platform.node()} ({platform.machine()}), {args.repeats} x {args.steps} agent steps")
    rows = []
    if "metaworld" in args.suites:
        ids = {"button-press-v3": "SOLD/MW-ButtonPress-v0", "hammer-v3": "SOLD/MW-Hammer-v0"}
        for task in MW_TASKS:
            ours = _ours(ids[task], args.seed)
            rows.append(compare(f"Meta-World {task} ('fast')", ours, _stock_metaworld(task, args.seed),
                                args.steps, args.repeats))  # fmt: skip
        stock_quality = _ours(ids[MW_TASKS[0]], args.seed, render_quality="stock")
        rows.append(compare(f"Meta-World {MW_TASKS[0]} ('stock' quality)", stock_quality,
                            _stock_metaworld(MW_TASKS[0], args.seed), args.steps, args.repeats))  # fmt: skip
    if "dmc" in args.suites:
        for domain, task in DMC_TASKS:
            ours = _ours("SOLD/DMC-v0", args.seed, domain=domain, task=task)
            rows.append(compare(f"dm_control {domain}/{task}", ours, _stock_dmc(domain, task, args.seed),
                                args.steps, args.repeats))  # fmt: skip
    print("| env | ours agent steps/s | stock agent steps/s | ratio |\n|---|---|---|---|")
    for name, a, b, ratio in rows:
        print(f"| {name} | {a:.1f} | {b:.1f} | {ratio:.2f}x |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
