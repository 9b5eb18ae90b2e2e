"""The results protocol: simulator-step counting, success_final / success_any, JSON round trip, validation."""

from __future__ import annotations

import json

import gymnasium
import numpy as np
import pytest

from sold_envs.protocol import (
    EpisodeRecord,
    EpisodeRecorder,
    EvalRecord,
    RunInfo,
    RunWriter,
    SchemaError,
    config_sha256,
    eval_episode_seed,
    eval_index,
    final_scores,
    git_sha,
    read_run,
    relative_path,
    run_dir_for,
)


def _info(**overrides) -> RunInfo:
    config = {"lr": 1e-4, "preset": "debug"}
    values = dict(
        method="scripted",
        method_version="0.1.0",
        env_id="SOLD/ReachSpecific-v0",
        seed=0,
        action_repeat=2,
        episode_length=25,
        observation_shape=[64, 64, 3],
        budget_env_steps=1000,
        config=config,
        config_sha256=config_sha256(config),
        sold_envs_version="0.1.0",
        preset="debug",
    )
    values.update(overrides)
    return RunInfo(**values)


@pytest.mark.parametrize("repeat", [1, 2])
def test_recorder_counts_simulator_steps(tmp_path, repeat):
    writer = RunWriter(tmp_path)
    writer.write_run_info(_info(action_repeat=repeat, episode_length=50 // repeat))
    env = EpisodeRecorder(gymnasium.make("SOLD/ReachSpecific-v0", action_repeat=repeat, fast_render=True), writer)
    for episode in range(2):
        env.reset(seed=episode)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            done = terminated or truncated
    env.close()
    run = read_run(tmp_path)
    assert [e.env_steps for e in run.episodes] == [50, 100]  # 50 simulator steps per Reach episode
    assert all(e.length == 50 for e in run.episodes) and [e.episode for e in run.episodes] == [0, 1]


def test_success_final_and_any(tmp_path):
    writer = RunWriter(tmp_path)
    writer.write_run_info(_info())
    env = EpisodeRecorder(gymnasium.make("SOLD/ReachSpecific-v0", fast_render=True), writer)
    _, info = env.reset(seed=0)
    done, t = False, 0
    while not done:  # reach the target, then leave it: success at some step, not at the last
        toward = np.clip(20 * (info["target_pos"] - info["grip_pos"]), -1, 1)
        action = np.append(toward if t < 15 else np.array([0.0, 0.0, 1.0]), 0.0)
        _, _, terminated, truncated, info = env.step(action)
        done, t = terminated or truncated, t + 1
    record = read_run(tmp_path).episodes[0]
    assert record.success_any is True and record.success_final is False
    assert record.success_final == info["success"]


def test_lockstep_vector_count_and_no_success_signal(tmp_path):
    class NoSuccess(gymnasium.Wrapper):
        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            info = {k: v for k, v in info.items() if k not in ("success", "is_success")}
            return obs, reward, terminated, truncated, info

    writer = RunWriter(tmp_path)
    writer.write_run_info(_info())
    base = gymnasium.make("SOLD/ReachSpecific-v0", fast_render=True)
    env = EpisodeRecorder(NoSuccess(base), writer, worker=1, num_envs=4)
    env.reset(seed=0)
    for _ in range(25):
        env.step(env.action_space.sample())
    env.close()
    record = read_run(tmp_path).episodes[0]
    assert record.env_steps == 4 * 50 and record.worker == 1
    assert record.success_final is None and record.success_any is None


def test_json_round_trip(tmp_path):
    writer = RunWriter(tmp_path)
    info = _info()
    writer.write_run_info(info)
    episode = EpisodeRecord(env_steps=100, episode=1, return_=3.5, length=50, success_final=True,
                            success_any=True, wall_time=1.0)  # fmt: skip
    writer.episode(EpisodeRecord(env_steps=50, episode=0, return_=1.0, length=50, success_final=False,
                                 success_any=False, wall_time=0.5))  # fmt: skip
    writer.episode(episode)
    evaluation = EvalRecord.from_episodes(3000, [1.0, 2.0], [True, False], [True, True], 2.0, checkpoint="c.pt")
    writer.eval(evaluation)
    writer.finish()
    run = read_run(tmp_path)
    assert run.info.config == info.config and run.info.end_time is not None
    assert run.episodes[-1] == episode and run.evals == [evaluation]
    assert evaluation.success_rate == 0.5 and evaluation.return_mean == 1.5
    line = json.loads((tmp_path / "episodes.jsonl").read_text().splitlines()[1])
    assert line["return"] == 3.5 and "return_" not in line


def test_run_dir_and_hash():
    assert str(run_dir_for("runs", "sold", "SOLD/PickDistinct-v0", 2)) == "runs/sold/SOLD-PickDistinct-v0/seed2"
    assert config_sha256({"a": 1, "b": 2}) == config_sha256({"b": 2, "a": 1})


@pytest.mark.parametrize(
    "line, message",
    [
        ("{not json", "not valid JSON"),
        ('{"env_steps": 1}', "missing fields"),
        ('{"env_steps": -5, "episode": 0, "return": 1.0, "length": 50, "success_final": true, '
         '"success_any": true, "wall_time": 1.0}', "env_steps must be an int >= 0"),
        ('{"env_steps": 5, "episode": 0, "return": 1.0, "length": 50, "success_final": true, '
         '"success_any": false, "wall_time": 1.0}', "success_any is false"),
        ('{"env_steps": 5, "episode": 0, "return": 1.0, "length": 50, "success_final": true, '
         '"success_any": null, "wall_time": 1.0}', "must both be booleans or both null"),
        ('{"env_steps": 5, "episode": 0, "return": 1.0, "length": 50, "success_final": null, '
         '"success_any": null, "wall_time": 1.0, "extra": 1}', "unknown fields"),
    ],
)  # fmt: skip
def test_malformed_episode_lines_are_rejected(tmp_path, line, message):
    RunWriter(tmp_path).write_run_info(_info())
    (tmp_path / "episodes.jsonl").write_text(line + "\n")
    with pytest.raises(SchemaError, match=message) as error:
        read_run(tmp_path)
    assert "episodes.jsonl:1" in str(error.value)


def test_malformed_eval_and_run_info_are_rejected(tmp_path):
    writer = RunWriter(tmp_path)
    with pytest.raises(SchemaError, match="action_repeat"):
        writer.write_run_info(_info(action_repeat=0))
    writer.write_run_info(_info())
    bad = EvalRecord(env_steps=10, n_episodes=2, returns=[1.0, 2.0], successes_final=[True, True],
                     successes_any=[True, True], return_mean=1.5, success_rate=0.5, wall_time=1.0)  # fmt: skip
    with pytest.raises(SchemaError, match="success_rate"):
        writer.eval(bad)
    assert not (tmp_path / "evals.jsonl").exists()  # nothing was written
    with pytest.raises(SchemaError, match=r"no run\.json"):
        read_run(tmp_path / "missing")


def test_final_scores_pool_the_last_evaluations(tmp_path):
    writer = RunWriter(tmp_path)
    writer.write_run_info(_info())
    assert final_scores(read_run(tmp_path)) is None  # no evaluations yet: no score, never a zero
    for steps, successes in [(0, [False, False]), (3000, [True, False]), (6000, [True, True]), (9000, [False, True])]:
        writer.eval(EvalRecord.from_episodes(steps, [float(sum(successes))] * 2, successes, successes, 0.0))
    run = read_run(tmp_path)
    # the last three evaluations: 4 successes of 6 episodes; returns 1, 1, 2, 2, 1, 1
    assert final_scores(run) == {"env_steps": 9000, "n_episodes": 6, "return_mean": 8 / 6, "success_rate": 4 / 6}
    assert final_scores(run, last=1)["success_rate"] == 0.5
    with pytest.raises(ValueError, match="last must be >= 1"):
        final_scores(run, last=0)


def test_eval_seeds_are_shared_and_disjoint():
    assert [eval_episode_seed(0, i) for i in range(3)] == [10_000, 10_001, 10_002]
    assert eval_episode_seed(2, 4) == 12_004
    with pytest.raises(ValueError):
        eval_episode_seed(0, 1_000)  # would collide with the next evaluation's seeds


def test_eval_index_is_the_ceiling_so_an_off_grid_final_evaluation_gets_its_own_index():
    assert [eval_index(s) for s in (0, 1, 2_999, 3_000, 3_001, 999_000)] == [0, 1, 1, 1, 2, 333]
    # the paper's 1M budget is 333 x 3,000 + 1,000: the final evaluation is 334 in every method
    assert eval_index(1_000_000) == 334
    assert eval_index(400, every_env_steps=200) == 2
    with pytest.raises(ValueError, match="every_env_steps"):
        eval_index(10, every_env_steps=0)


def test_git_sha_of_a_folder_outside_git(tmp_path):
    assert git_sha(tmp_path) is None


def test_relative_path_keeps_paths_outside_the_base(tmp_path):
    inside = tmp_path / "run" / "checkpoints" / "latest.pt"
    assert relative_path(inside, tmp_path / "run") == "checkpoints/latest.pt"
    assert relative_path("/elsewhere/savi.pt", tmp_path) == "/elsewhere/savi.pt"
