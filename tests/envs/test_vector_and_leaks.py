"""Vector envs (sync, async with spawn, async with fork) work or fail clearly, never hang; create/close cycles
leak no memory or GL contexts."""

from __future__ import annotations

import gc
import os
import subprocess
import sys
import textwrap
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


def _python(code: str, timeout: float = 240) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter, killed after ``timeout`` seconds (a hang fails the test)."""
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=timeout, check=False
    )


FORK_SCRIPT = """
    import gymnasium, numpy as np, sold_envs
    from sold_envs.core.rendering import ForkedRenderingError

    def make():
        return gymnasium.make("SOLD/ReachSpecific-v0", fast_render=True)

    if {render_first}:  # an evaluation env in the parent, as a training loop has
        parent = make()
        parent.reset(seed=0)
    envs = gymnasium.vector.AsyncVectorEnv([make, make], context="fork")
    try:
        obs, _ = envs.reset(seed=[0, 1])
        obs, *_ = envs.step(np.zeros((2, 4), np.float32))
        print("stepped", obs.shape)
    except ForkedRenderingError as error:
        print("refused:", error)
    finally:
        envs.close()
    if {render_first}:
        print("parent renders", parent.reset(seed=1)[0].std() > 10)
"""


def test_fork_after_the_parent_rendered_fails_clearly_instead_of_hanging():
    """The GL driver state a forked worker inherits cannot render (it hangs in Mesa): the worker refuses,
    naming context='spawn', and the parent goes on rendering."""
    result = _python(FORK_SCRIPT.format(render_first=True))
    assert result.returncode == 0, result.stderr[-3000:]
    assert "refused:" in result.stdout and "context='spawn'" in result.stdout, result.stdout
    assert "parent renders True" in result.stdout


def test_fork_before_the_parent_rendered_works():
    result = _python(FORK_SCRIPT.format(render_first=False))
    assert result.returncode == 0, result.stderr[-3000:]
    assert "stepped (2, 64, 64, 3)" in result.stdout, result.stdout


def test_a_forked_child_drops_inherited_renderers_without_touching_them():
    """A plain os.fork child: the inherited env refuses to render, closing it and exiting do not hang."""
    code = """
        import os, sys, gymnasium, sold_envs
        from sold_envs.core import rendering
        env = gymnasium.make("SOLD/PickDistinct-v0", render_mode="rgb_array")
        env.reset(seed=0)
        env.render()
        pid = os.fork()
        if pid == 0:
            try:
                env.render()
            except rendering.ForkedRenderingError:
                print("child refused", rendering.live_renderers(), flush=True)
            env.close()
            sys.exit(0)  # a normal exit: atexit hooks and interpreter teardown run in the child
        _, status = os.waitpid(pid, 0)
        print("child status", status, "parent", env.render().std() > 10, rendering.live_renderers())
    """
    result = _python(code, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "child refused 0" in result.stdout and "child status 0 parent True 2" in result.stdout, result.stdout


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
