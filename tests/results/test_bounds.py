"""results.bounds: the random and scripted-oracle runs match sold_envs.rollout and follow the results schema."""

from __future__ import annotations

import json

import pytest

import sold_envs
from results import bounds
from sold_envs.protocol import read_run, run_dir_for
from sold_envs.rollout import make_policy, play

FAST = json.dumps({"fast_render": True})
REACH = "SOLD/ReachSpecific-v0"


def _run(tmp_path, policy: str, env_id: str, episodes: int, seed: int, *extra: str):
    bounds.main(["--policy", policy, "--env", env_id, "--episodes", str(episodes), "--seed", str(seed),
                 "--out", str(tmp_path), "--env-kwargs", FAST, "--no-progress", *extra])  # fmt: skip
    return read_run(run_dir_for(tmp_path, bounds.POLICY_METHODS[policy], env_id, seed))


@pytest.mark.parametrize(("policy", "env_id", "episodes"), [("random", REACH, 3), ("random", "SOLD/PushSpecific-v0", 2),
                                                            ("scripted", REACH, 3)])  # fmt: skip
def test_results_match_rollout_play(tmp_path, policy, env_id, episodes):
    run = _run(tmp_path, policy, env_id, episodes, seed=7)
    env = sold_envs.make(env_id, fast_render=True)
    actor = make_policy(env, policy, seed=7)  # one policy for all episodes, as results.bounds plays them
    expected = [play(env, actor, seed) for seed in range(7, 7 + episodes)]
    env.close()
    (record,) = run.evals
    assert record.env_steps == 0 and record.n_episodes == episodes
    assert record.returns == pytest.approx([e.episode_return for e in expected], abs=1e-12)
    assert record.successes_final == [e.success for e in expected]
    assert record.successes_any == [e.success_any for e in expected]
    assert run.episodes == []


def test_scripted_oracle_succeeds_on_reach_specific(tmp_path):
    run = _run(tmp_path, "scripted", REACH, 4, seed=0)
    assert run.evals[0].success_rate == 1.0


def test_run_json(tmp_path):
    info = _run(tmp_path, "scripted", REACH, 2, seed=3).info
    assert (info.method, info.env_id, info.seed) == ("scripted-oracle", REACH, 3)
    assert info.method_version == info.sold_envs_version == sold_envs.__version__
    assert info.budget_env_steps == 0 and info.pretrain_env_steps == 0 and info.preset == bounds.PRESET
    assert (info.action_repeat, info.episode_length, info.observation_shape) == (2, 25, [64, 64, 3])
    assert info.eval_protocol.n_episodes == 2
    assert info.start_time and info.end_time and info.host and info.device.startswith("cpu")
    assert info.config["episode_seeds"] == [3, 4] and info.config["env_kwargs"] == {"fast_render": True}
    assert "--policy" in info.config["argv"]


def test_refuses_to_overwrite_a_finished_run(tmp_path):
    run = _run(tmp_path, "random", REACH, 2, seed=0)
    mtime = (run.path / "run.json").stat().st_mtime_ns
    with pytest.raises(SystemExit, match="--overwrite"):
        _run(tmp_path, "random", REACH, 2, seed=0)
    assert (run.path / "run.json").stat().st_mtime_ns == mtime
    again = _run(tmp_path, "random", REACH, 3, 0, "--overwrite")
    assert len(again.evals) == 1 and again.evals[0].n_episodes == 3


def test_replaces_an_unfinished_run(tmp_path):
    run = _run(tmp_path, "random", REACH, 2, seed=0)
    info = json.loads((run.path / "run.json").read_text())
    info["end_time"] = None
    (run.path / "run.json").write_text(json.dumps(info))
    (run.path / "other.txt").write_text("kept")
    again = _run(tmp_path, "random", REACH, 2, seed=0)
    assert again.info.end_time is not None and len(again.evals) == 1
    assert (run.path / "other.txt").read_text() == "kept"


def test_unknown_env_is_refused(tmp_path):
    with pytest.raises(SystemExit, match="Valid ids"):
        bounds.main(["--policy", "random", "--env", "SOLD/NoSuchTask-v0", "--out", str(tmp_path)])
    assert not any(tmp_path.iterdir())


def test_an_env_without_a_success_signal_records_none_not_failures(tmp_path, monkeypatch):
    # dm_control ids have no info["success"]; the extra is not installed here, so the played episodes are
    # replaced by ones without a signal, as sold_envs.rollout returns them for those ids
    from sold_envs.rollout import Episode

    def no_signal(env, policy, episodes, seed):
        return [Episode(seed=seed + i, episode_return=float(i), length=25) for i in range(episodes)]

    monkeypatch.setattr(bounds, "play_many", no_signal)
    run = _run(tmp_path, "random", REACH, 3, seed=0)
    (record,) = run.evals
    assert record.success_rate is None and record.successes_final is None and record.successes_any is None
    assert record.returns == [0.0, 1.0, 2.0]
    line = bounds.summary_line(run.path)
    assert "success n/a" in line and "return     1.00" in line
