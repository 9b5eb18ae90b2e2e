"""Pure samplers for the per-episode scene layout (envs.md §3.1); every draw comes from ``rng``.

Rejection loops are bounded: up to ``MAX_TRIES`` draws per object, then the whole layout restarts, and
after ``MAX_RESTARTS`` restarts a ``RuntimeError`` is raised (never observed with the suite's ranges).
"""

from __future__ import annotations

import numpy as np

from sold_envs.core.scene import BLOCK_HALF_SIZE, SPHERE_RADIUS

SAMPLE_RANGE = 0.15  # objects and goals: grip start +- 15 cm per axis
SPHERE_MIN_DIST = 2 * SPHERE_RADIUS  # 0.08: spheres may touch, never overlap (3-D centre distance)
BLOCK_MIN_DIST = 2 * np.sqrt(2) * BLOCK_HALF_SIZE  # 0.1273: xy distance at which no yaw can overlap
GOAL_MIN_DIST = SPHERE_RADIUS + np.sqrt(2) * BLOCK_HALF_SIZE  # 0.1036: goal marker clear of every block
AIR_PROBABILITY = 0.5  # Pick: nominal share of goals lifted above the table
AIR_MAX_HEIGHT = 0.30
MAX_TRIES = 100
MAX_RESTARTS = 100


def sample_count(rng: np.random.Generator, low: int, high: int) -> int:
    """An integer in [low, high], inclusive."""
    return int(rng.integers(low, high + 1))


def _place(rng: np.random.Generator, n: int, draw, far_enough) -> np.ndarray:
    for _ in range(MAX_RESTARTS + 1):
        placed: list[np.ndarray] = []
        for _ in range(n):
            for _ in range(MAX_TRIES):
                candidate = draw()
                if all(far_enough(candidate, other) for other in placed):
                    placed.append(candidate)
                    break
            else:
                break  # this object found no room: restart the whole layout
        if len(placed) == n:
            return np.array(placed).reshape(n, 3)
    raise RuntimeError(f"could not place {n} objects without overlap after {MAX_RESTARTS} restarts")


def sample_spheres(rng: np.random.Generator, n: int, center: np.ndarray, min_z: float) -> np.ndarray:
    """(n, 3) Reach sphere centres: uniform in the box around ``center``, z clamped up to ``min_z``.

    Row 0 (the target) is unconstrained; later spheres keep a 3-D distance of at least 0.08 m to all
    earlier ones.
    """

    def draw() -> np.ndarray:
        pos = center + rng.uniform(-SAMPLE_RANGE, SAMPLE_RANGE, size=3)
        pos[2] = max(pos[2], min_z)
        return pos

    return _place(rng, n, draw, lambda a, b: np.linalg.norm(a - b) >= SPHERE_MIN_DIST)


def sample_blocks(rng: np.random.Generator, n: int, center: np.ndarray, rest_height: float) -> np.ndarray:
    """(n, 3) block centres on the table: xy uniform around ``center``, pairwise xy distance >= 0.1273."""

    def draw() -> np.ndarray:
        xy = center[:2] + rng.uniform(-SAMPLE_RANGE, SAMPLE_RANGE, size=2)
        return np.array([xy[0], xy[1], rest_height])

    return _place(rng, n, draw, lambda a, b: np.linalg.norm(a[:2] - b[:2]) >= BLOCK_MIN_DIST)


def sample_goal(
    rng: np.random.Generator,
    center: np.ndarray,
    rest_height: float,
    blocks: np.ndarray,
    air: bool,
    exact_air_probability: bool = False,
) -> np.ndarray:
    """(3,) goal position at least 0.1036 m (3-D) from every block centre.

    Without ``air`` the goal lies at block-centre height on the table (Push). With ``air`` (Pick) each
    draw lifts it by U(0, 0.3) with probability 0.5 before the distance test: the reference procedure,
    under which table goals are rejected more often, so the effective air share exceeds 0.5 (envs.md
    §3.1, decision E5). ``exact_air_probability`` draws the air/table decision once instead.
    """
    lifted = air and exact_air_probability and rng.random() < AIR_PROBABILITY
    for _ in range(MAX_TRIES * MAX_RESTARTS):
        xy = center[:2] + rng.uniform(-SAMPLE_RANGE, SAMPLE_RANGE, size=2)
        goal = np.array([xy[0], xy[1], rest_height])
        if air and (lifted if exact_air_probability else rng.random() < AIR_PROBABILITY):
            goal[2] += rng.uniform(0.0, AIR_MAX_HEIGHT)
        if np.all(np.linalg.norm(blocks - goal, axis=1) >= GOAL_MIN_DIST):
            return goal
    raise RuntimeError("could not place the goal away from the blocks")
