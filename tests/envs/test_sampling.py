"""Layouts: documented boxes, separations, distractor counts, air goals; resets build no model."""

from __future__ import annotations

import collections

import mujoco
import numpy as np
import pytest
from envs_helpers import BLOCK_IDS, PICK_IDS, PUSH_IDS, REACH_IDS, active

from sold_envs.core import sampling, scene

G = np.array([1.3419, 0.7491, 0.5348])  # grip start after the settle (envs.md §3)
SEEDS = range(200)


def test_settled_start_matches_the_reference_scene():
    for kind in ("sphere", "block"):
        np.testing.assert_allclose(scene.scene_template(kind).grip0, G, atol=1e-4)
    assert 0.4440 < scene.scene_template("block").rest_height < 0.4450


@pytest.mark.parametrize("env_id", REACH_IDS)
def test_reach_spheres_in_box_and_apart(make_env, env_id):
    env = make_env(env_id, fast_render=True)
    on_table = n_spheres = 0
    for seed in SEEDS:
        _, info = env.reset(seed=seed)
        pos = active(info, "object_pos")
        n_spheres += len(pos)
        assert np.all(pos[:, :2] >= G[:2] - 0.15 - 1e-9) and np.all(pos[:, :2] <= G[:2] + 0.15 + 1e-9)
        assert np.all(pos[:, 2] >= 0.44) and np.all(pos[:, 2] <= G[2] + 0.15 + 1e-9)
        on_table += int(np.sum(pos[:, 2] == 0.44))
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)[np.triu_indices(len(pos), 1)]
        assert np.all(d >= 0.08)
    # z is clamped up to the table: about 18 % of the spheres rest on it (envs.md §3.1)
    assert 0.10 < on_table / n_spheres < 0.26


@pytest.mark.parametrize("env_id", BLOCK_IDS)
def test_blocks_and_goal_in_box_and_apart(make_env, env_id):
    env = make_env(env_id, fast_render=True)
    rest = scene.scene_template("block").rest_height
    for seed in SEEDS:
        _, info = env.reset(seed=seed)
        pos, goal = active(info, "object_pos"), info["goal_pos"]
        assert np.all(np.abs(pos[:, :2] - G[:2]) <= 0.15 + 1e-9)
        np.testing.assert_allclose(pos[:, 2], rest)
        dxy = np.linalg.norm(pos[:, None, :2] - pos[None, :, :2], axis=-1)[np.triu_indices(len(pos), 1)]
        assert np.all(dxy >= 2 * np.sqrt(2) * 0.045)
        assert np.all(np.linalg.norm(pos - goal, axis=1) >= 0.04 + np.sqrt(2) * 0.045)
        assert np.all(np.abs(goal[:2] - G[:2]) <= 0.15 + 1e-9)
        if env_id in PUSH_IDS:
            assert goal[2] == rest
        else:
            assert rest <= goal[2] <= rest + 0.30
            assert info["goal_in_air"] == (goal[2] > rest)


@pytest.mark.parametrize(
    ("env_id", "low", "high"),
    [("SOLD/ReachSpecific-v0", 0, 4), ("SOLD/PushDistinct-v0", 2, 4), ("SOLD/ReachDistinctGroups-v0", 4, 4)],
)
def test_distractor_count_distribution(make_env, env_id, low, high):
    env = make_env(env_id, fast_render=True)
    counts = collections.Counter(env.reset(seed=s)[1]["num_distractors"] for s in range(400))
    assert set(counts) == set(range(low, high + 1))
    expected = 400 / (high - low + 1)
    chi2 = sum((counts[k] - expected) ** 2 / expected for k in counts)
    assert chi2 < 18.5  # uniform: p > 0.001 for up to 4 degrees of freedom


def test_distractor_count_overrides(make_env):
    env = make_env("SOLD/PickSpecific-v0", fast_render=True, num_distractors=(1, 2))
    assert {env.reset(seed=s)[1]["num_distractors"] for s in range(40)} == {1, 2}
    assert env.reset(seed=0, options={"num_distractors": 4})[1]["num_distractors"] == 4
    assert env.reset(seed=0, options={"num_distractors": (0, 0)})[1]["num_distractors"] == 0
    assert make_env("SOLD/ReachSpecific-v0", num_distractors=3).reset(seed=1)[1]["num_distractors"] == 3


def _air_share(n_blocks: int, exact: bool, trials: int) -> float:
    rng = np.random.default_rng(n_blocks)
    rest = 0.445
    air = 0
    for _ in range(trials):
        blocks = sampling.sample_blocks(rng, n_blocks, G, rest)
        goal = sampling.sample_goal(rng, G, rest, blocks, air=True, exact_air_probability=exact)
        air += goal[2] > rest
    return air / trials


@pytest.mark.parametrize(("n_blocks", "share"), [(1, 0.57), (3, 0.74), (5, 0.91)])
def test_pick_air_goal_share(n_blocks, share):
    # Rejection sampling rejects table goals more often (envs.md §3.1 table, decision E5).
    assert _air_share(n_blocks, exact=False, trials=3000) == pytest.approx(share, abs=0.03)
    assert _air_share(n_blocks, exact=True, trials=3000) == pytest.approx(0.5, abs=0.03)


def test_exact_air_probability_through_the_env(make_env):
    env = make_env(PICK_IDS[1], fast_render=True, exact_air_probability=True)
    share = np.mean([env.reset(seed=s)[1]["goal_in_air"] for s in range(300)])
    assert share == pytest.approx(0.5, abs=0.1)


def test_sampler_gives_up_loudly():
    rng = np.random.default_rng(0)
    with pytest.raises(RuntimeError, match="could not place"):
        sampling.sample_blocks(rng, 40, G, 0.445)  # 40 blocks cannot fit in 30 x 30 cm


def test_reset_builds_no_model(make_env, monkeypatch):
    env = make_env("SOLD/PickDistinct-v0")
    env.reset(seed=0)

    def forbidden(*args, **kwargs):
        raise AssertionError("reset must not compile a model or create a renderer")

    monkeypatch.setattr(mujoco.MjSpec, "compile", forbidden)
    monkeypatch.setattr(mujoco, "MjrContext", forbidden)
    monkeypatch.setattr(mujoco, "MjModel", forbidden)
    for seed in range(20):
        env.reset(seed=seed)


def test_parked_objects_stay_out_of_the_way(make_env):
    env = make_env("SOLD/PushSpecific-v0", fast_render=True)
    env.reset(seed=0, options={"num_distractors": 0})
    parked = env.ids.object_bodies[1:]
    start = env.data.xpos[parked].copy()
    for _ in range(env.max_episode_steps):
        env.step(env.action_space.sample())
    np.testing.assert_allclose(env.data.xpos[parked], start, atol=1e-6)  # gravity compensated, no contacts
    assert np.all(env.model.geom_contype[env.ids.object_geoms[1:]] == 0)
