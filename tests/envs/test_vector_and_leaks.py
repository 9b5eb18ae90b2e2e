"""Vector envs (sync, and async with spawn) work; create/close cycles leak no memory or GL contexts."""

from __future__ import annotations

import gc
import os
import threading

import gymnasium
import numpy as np
import pytest

from sold_envs.core import rendering


@pytest.mark.parametrize("mode, kwargs", [("sync", {}), ("async", {"context": "spawn"})])
def test_vector_envs_step_and_reset(mode, kwargs):
    envs = gymnasium.make_vec(
        "SOLD/ReachSpecific-v0", num_envs=2, vectorization_mode=mode, vector_kwargs=kwargs, fast_render=True
    )
    try:
        obs, info = envs.reset(seed=[0, 1])
        assert obs.shape == (2, 64, 64, 3) and obs.dtype == np.uint8
        assert not np.array_equal(obs[0], obs[1])
        counts = {tuple(info["num_objects"])}
        envs.action_space.seed(0)
        for _ in range(3 * 26):  # three episodes each, through autoreset, with varying object counts
            obs, reward, terminated, _, info = envs.step(envs.action_space.sample())
            assert reward.shape == (2,) and not terminated.any()
            counts.add(tuple(info["num_objects"]))
        assert info["success"].shape == (2,) and info["object_pos"].shape == (2, 5, 3)
        assert len({n for pair in counts for n in pair}) > 1
        again, _ = envs.reset(seed=[0, 1])
        single = gymnasium.make("SOLD/ReachSpecific-v0", fast_render=True)
        np.testing.assert_array_equal(again[0], single.reset(seed=0)[0])
        single.close()
    finally:
        envs.close()


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS")


def _fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def test_create_close_cycles_leak_nothing():
    def cycle(i: int) -> None:
        env = gymnasium.make("SOLD/PickDistinct-v0" if i % 2 else "SOLD/ReachSpecific-v0", render_mode="rgb_array")
        env.reset(seed=i)
        env.step(env.action_space.sample())
        env.render()
        env.unwrapped.render_segmentation()
        env.close()

    for i in range(20):  # warm up caches, the GL driver and the allocator
        cycle(i)
    gc.collect()
    rss, fds, threads = _rss_mb(), _fds(), threading.active_count()
    for i in range(20, 200):
        cycle(i)
    gc.collect()
    assert rendering.live_renderers() == 0
    assert _fds() <= fds + 2
    assert threading.active_count() <= threads
    assert _rss_mb() - rss < 60, f"RSS grew by {_rss_mb() - rss:.0f} MB over 180 create/close cycles"


def test_closing_twice_and_using_a_closed_env():
    env = gymnasium.make("SOLD/ReachSpecific-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    before = rendering.live_renderers()
    env.close()
    env.close()
    assert rendering.live_renderers() == before - 2  # the observation and the render() renderers
    for use in (lambda: env.reset(seed=0), env.render):
        with pytest.raises(RuntimeError, match="closed"):
            use()
    assert rendering.live_renderers() == before - 2  # no GL context was created again
