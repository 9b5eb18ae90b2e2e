"""``sold-agent collect``: random-policy episodes from any registered id into episode shards.

Every episode's seed derives from (seed, split, shard, episode), so a shard's content does not depend on
the number of workers or on which shards already exist: rerunning an interrupted command fills in the
missing shards and keeps the existing ones.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sold_agent import envs
from sold_agent.data.episodes import (
    SPLITS,
    DatasetError,
    Manifest,
    read_manifest,
    read_shard,
    shard_path,
    write_manifest,
    write_shard,
)


def episode_seed(seed: int, split: str, shard: int, episode: int) -> int:
    """A 32-bit seed for one episode, independent of the others."""
    sequence = np.random.SeedSequence([seed, SPLITS.index(split), shard, episode])
    return int(sequence.generate_state(1)[0])


POLICIES = ("random", "thirds")
"""Collection policies: 'random' (uniform actions, the paper's pre-training data) or 'thirds' (decision S3,
ours): by episode index, a third each of random episodes, scripted-oracle episodes, and episodes that mix the
two per step (``episode_kind``)."""
KINDS = ("random", "scripted", "mixed")
MIX_PROBABILITY = 0.5  # 'mixed' episodes: chance per step of the scripted action (S3)
MIX_NOISE = 0.3  # ... plus N(0, 0.3) noise, clipped to the action box


def episode_kind(policy: str, index: int) -> str:
    """What plays episode ``index`` (0-based, within its split) of a dataset collected with ``policy``."""
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {list(POLICIES)}, got {policy!r}")
    return "random" if policy == "random" else KINDS[index % 3]


def seed_episode_kind(policy: str, index: int, decoys: int = 0) -> str:
    """The kind of seed episode ``index`` (0-based) of a train run: R12's ``episode_kind``, except that with
    R20's ``decoys`` = N > 0 every N-th of R12's random seed episodes (the j-th of them, j = index // 3, where
    j % N == N - 1; N = 1: all) is 'decoy': the env's oracle sent to another object than the target, so that
    the reward model sees the gripper at the wrong sphere (or the wrong block at the goal) earn nothing."""
    if decoys < 0:
        raise ValueError(f"decoys must be >= 0 (0: off), got {decoys}")
    kind = episode_kind(policy, index)
    if decoys and policy != "random" and kind == "random" and (index // 3) % decoys == decoys - 1:
        return "decoy"
    return kind


def oracle_episode_kind(index: int, every: int) -> str | None:
    """R13: 'scripted' or 'mixed', in turn, for the run's episode ``index`` (0-based, seed episodes counted)
    where ``index % every == every - 1``, else None (the actor plays it); ``every`` = 0 (off): always None.
    The caller applies it to episodes that start after the seed steps only."""
    if every < 0:
        raise ValueError(f"every must be >= 0, got {every}")
    if every == 0 or index % every != every - 1:
        return None
    return ("scripted", "mixed")[(index // every) % 2]


HANDOFF_SHARE = 0.5  # R16: the oracle plays at most this share of a hand-off episode's steps


def episode_player(
    index: int,
    start_step: int,
    seed_steps: int,
    seed_policy: str,
    every: int,
    handoff_every: int = 0,
    decoys: int = 0,
) -> tuple[str, str | None]:
    """Who plays episode ``index`` (0-based) of a train run, which starts at agent step ``start_step``:
    ('seed', kind) while it starts inside the seed steps (R12's kinds, with R20's decoys; 'random' without
    R12), ('oracle', 'scripted' | 'mixed') where R13 gives it to the oracle, ('handoff', None) where R16 lets the oracle
    start it (``index % handoff_every == handoff_every - 1``; R13 first), else ('actor', None)."""
    if handoff_every < 0:
        raise ValueError(f"handoff_every must be >= 0, got {handoff_every}")
    if start_step < seed_steps:
        return "seed", seed_episode_kind(seed_policy, index, decoys)
    kind = oracle_episode_kind(index, every)
    if kind:
        return "oracle", kind
    if handoff_every and index % handoff_every == handoff_every - 1:
        return "handoff", None
    return "actor", None


def handoff_steps(rng: np.random.Generator, episode_length: int) -> int:
    """R16: how many first steps of a hand-off episode the oracle plays, uniform on 0 .. HANDOFF_SHARE of
    ``episode_length`` (agent steps), one draw from ``rng``."""
    return int(rng.integers(0, int(HANDOFF_SHARE * episode_length) + 1))


def scripted_action(
    kind: str, oracle: Any, info: dict[str, Any], rng: np.random.Generator, low: np.ndarray, high: np.ndarray
) -> np.ndarray | None:
    """The action of one step of a ``kind`` episode where it comes from the oracle, else None (the caller
    then draws a uniform one). 'scripted': the oracle's; 'mixed' (S3): with probability MIX_PROBABILITY the
    oracle's plus N(0, MIX_NOISE) noise; 'random': None. Draws from ``rng`` only in 'mixed' episodes: one
    uniform per step, then the noise. -> float32, clipped to [low, high]."""
    if kind == "random" or (kind == "mixed" and rng.random() >= MIX_PROBABILITY):
        return None
    action = np.asarray(oracle(info), np.float64)
    if kind == "mixed":
        action = action + rng.normal(0.0, MIX_NOISE, action.shape)
    return np.clip(action, low, high).astype(np.float32)


def play_episode(
    env: Any, seed: int, steps: int, segmentation: bool, kind: str = "random", entities: bool = False
) -> dict[str, np.ndarray]:
    """One episode from ``reset(seed=seed)``, ``steps`` agent steps, in the replay layout.

    ``kind``: 'random' (uniform actions), 'scripted' (the env's oracle) or 'mixed' (per step, with
    probability MIX_PROBABILITY the oracle's action plus N(0, MIX_NOISE) noise, else a uniform one). Every
    draw comes from generators seeded with ``seed``. With ``entities`` the episode also holds the entity
    positions of every frame (``envs.entity_positions``): ``positions`` (T+1, 6, 3) in metres and ``pixels``
    (T+1, 6, 2), NaN for absent objects.
    """
    if kind not in KINDS:
        raise ValueError(f"episode kind must be one of {list(KINDS)}, got {kind!r}")
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    rng = np.random.default_rng(seed)
    oracle = envs.scripted_policy(env) if kind != "random" else None
    if oracle is not None:
        oracle.reset()
    low, high = env.action_space.low, env.action_space.high
    action_dim = int(np.prod(env.action_space.shape))
    frames = [obs]
    actions = [np.zeros(action_dim, np.float32)]
    rewards = [0.0]
    masks = [envs.segmentation(env)] if segmentation else []
    where = [envs.entity_positions(env, info)] if entities else []
    for step in range(steps):
        action = scripted_action(kind, oracle, info, rng, low, high)
        if action is None:
            action = env.action_space.sample()
        obs, reward, terminated, truncated, info = env.step(action)
        frames.append(obs)
        actions.append(np.asarray(action, np.float32).reshape(action_dim))
        rewards.append(float(reward))
        if segmentation:
            masks.append(envs.segmentation(env))
        if entities:
            where.append(envs.entity_positions(env, info))
        if (terminated or truncated) and step < steps - 1:
            raise DatasetError(f"the episode ended after {step + 1} agent steps, before the {steps} asked for")
    episode = {
        "frames": np.stack(frames).astype(np.uint8),
        "actions": np.stack(actions),
        "rewards": np.asarray(rewards, np.float32),
    }
    if segmentation:
        episode["segmentation"] = np.stack(masks)
    if entities:
        episode["positions"] = np.stack([w for w, _ in where]).astype(np.float32)
        episode["pixels"] = np.stack([p for _, p in where]).astype(np.float32)
    return episode


def random_episode(env: Any, seed: int, steps: int, segmentation: bool) -> dict[str, np.ndarray]:
    """One episode of uniform random actions (``play_episode`` with kind 'random')."""
    return play_episode(env, seed, steps, segmentation)


def collect_shard(root: str, manifest: Manifest, split: str, index: int) -> int:
    """Collect and write one shard; returns the number of episodes in it. Runs in a worker process."""
    env = envs.make_env(manifest.env_id, **manifest.env_kwargs)
    try:
        first = index * manifest.shard_size  # the shard's first episode index within its split
        episodes = [
            play_episode(
                env,
                episode_seed(manifest.seed, split, index, i),
                manifest.episode_steps,
                manifest.segmentation,
                episode_kind(manifest.policy if split == "train" else "random", first + i),
                manifest.entities,
            )
            for i in range(manifest.shard_episodes(split, index))
        ]
    finally:
        env.close()
    arrays = {name: np.stack([e[name] for e in episodes]) for name in episodes[0]}
    write_shard(shard_path(Path(root), split, index), arrays)
    return len(episodes)


def _collect_task(task: tuple[str, Manifest, str, int]) -> int:
    return collect_shard(*task)


def check_request(
    env_id: str,
    env_kwargs: dict[str, Any],
    steps: int | None,
    segmentation: bool,
    policy: str = "random",
    entities: bool = False,
) -> tuple[int, tuple, int]:
    """Make the env once: check the request and read image shape, action size and default length."""
    env = envs.make_env(env_id, **env_kwargs)
    try:
        if segmentation and not envs.has_segmentation(env):
            raise DatasetError(f"{env_id} renders no ground-truth segmentation; drop --segmentation")
        if entities and not envs.has_scene_state(env):
            raise DatasetError(f"{env_id} has no scene entities to record (the eight SOLD tasks do); drop --entities")
        if policy != "random":
            episode_kind(policy, 0)  # an unknown policy is refused by name
            try:
                envs.scripted_policy(env)
            except ValueError as error:
                raise DatasetError(f"--policy {policy} needs a scripted policy: {error}") from error
        limit = envs.episode_steps(env)
        steps = 25 if steps is None else steps  # agent.md §13.1: 25 agent steps for every task
        if limit is not None and steps > limit:
            raise DatasetError(f"{env_id} episodes last {limit} agent steps; --episode-steps {steps} is longer")
        shape = tuple(int(s) for s in env.observation_space.shape)
        return steps, shape, int(np.prod(env.action_space.shape))
    finally:
        env.close()


def collect(
    env_id: str,
    episodes: int,
    out: Path,
    workers: int = 1,
    segmentation: bool = False,
    val_episodes: int | None = None,
    seed: int = 0,
    shard_size: int = 50,
    episode_steps: int | None = None,
    env_kwargs: dict[str, Any] | None = None,
    progress: bool | None = None,
    policy: str = "random",
    entities: bool = False,
) -> Manifest:
    """Collect ``episodes`` training and ``val_episodes`` (default 5 %, at least 1) validation episodes.

    ``policy`` plays the training split ('random', or 'thirds': decision S3); validation episodes are always
    random. ``entities`` records the scene entities' positions with every frame (``play_episode``).
    """
    if episodes < 1 or shard_size < 1 or workers < 1:
        raise ValueError("--episodes, --shard-size and --workers must be >= 1")
    env_kwargs = dict(env_kwargs or {})
    val_episodes = max(1, episodes // 20) if val_episodes is None else val_episodes
    if val_episodes < 1:
        raise ValueError("--val-episodes must be >= 1 (pre-training scores the validation split)")
    out = Path(out)
    steps, shape, action_dim = check_request(env_id, env_kwargs, episode_steps, segmentation, policy, entities)
    manifest = Manifest(
        env_id=env_id,
        env_kwargs=env_kwargs,
        episode_steps=steps,
        seed=seed,
        shard_size=shard_size,
        episodes={"train": episodes, "val": val_episodes},
        segmentation=segmentation,
        image_shape=shape,
        action_dim=action_dim,
        policy=policy,
        entities=entities,
    )
    if (out / "manifest.json").exists():
        old = read_manifest(out)
        if old != manifest:
            diff = {k: (v, manifest.to_json()[k]) for k, v in old.to_json().items() if manifest.to_json()[k] != v}
            raise DatasetError(
                f"{out} holds a dataset collected with other settings {diff} (existing, asked); "
                "rerun with the same arguments to resume it, or choose a new --out"
            )
    elif out.exists() and any(out.iterdir()):
        raise DatasetError(f"{out} exists and is not a dataset folder; choose a new --out")
    write_manifest(out, manifest)
    tasks, done = [], 0
    for split in SPLITS:
        for index in range(manifest.num_shards(split)):
            path = shard_path(out, split, index)
            if path.exists():
                read_shard(path, manifest, manifest.shard_episodes(split, index))  # a damaged shard is reported
                done += manifest.shard_episodes(split, index)
            else:
                tasks.append((str(out), manifest, split, index))
    total = episodes + val_episodes
    with tqdm(total=total, initial=done, unit="episode", desc=f"collect {env_id}", disable=progress is False) as bar:
        for count in _run(tasks, workers):
            bar.update(count)
    return manifest


def _run(tasks: list[tuple[str, Manifest, str, int]], workers: int) -> Iterator[int]:
    if workers == 1 or len(tasks) <= 1:
        for task in tasks:
            yield _collect_task(task)
        return
    # spawn, not fork: every worker gets its own GL context and MuJoCo state
    pool = multiprocessing.get_context("spawn").Pool(min(workers, len(tasks)))
    try:
        yield from pool.imap_unordered(_collect_task, tasks)
        pool.close()  # all shards written: let the workers exit on their own
    finally:
        pool.terminate()
        pool.join()
