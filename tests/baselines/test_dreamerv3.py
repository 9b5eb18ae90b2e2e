"""DreamerV3 through SheepRL (B1): a real smoke training run on a suite env writes a valid results folder,
and the evaluation script reproduces the evaluation done during training; the scale tiers, the refused
SheepRL action repeat and the evaluation numbering at the paper's 1M-step budget, without training.

In the baselines tox env (SOLD_REQUIRE_EXTRAS lists ``baselines``) a missing SheepRL is an error;
elsewhere this module is skipped.
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

if "baselines" in os.environ.get("SOLD_REQUIRE_EXTRAS", "").split(","):
    importlib.import_module("sheeprl")
else:
    pytest.importorskip("sheeprl", reason="needs baselines/dreamerv3/requirements.txt")

from baselines.dreamerv3.env import ContractCheck, make_env
from baselines.dreamerv3.evaluation import checkpoint_eval_index, planned_checkpoint_steps
from sold_envs.protocol import eval_index, read_run

ROOT = Path(__file__).resolve().parents[2]
ENV_ID = "SOLD/ReachSpecific-v0"


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory) -> Path:
    """``python -m baselines.dreamerv3.train --preset smoke``: 200 policy steps (400 simulator steps)."""
    out = tmp_path_factory.mktemp("dreamerv3") / "run"
    command = [sys.executable, "-m", "baselines.dreamerv3.train", "--env", ENV_ID, "--seed", "3"]
    command += ["--preset", "smoke", "--out", str(out), "+env.wrapper.env_kwargs.fast_render=true"]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return out


def test_smoke_run_writes_the_schema(smoke_run):
    run = read_run(smoke_run)
    info = run.info
    assert (info.method, info.preset, info.seed, info.env_id) == ("dreamerv3-sheeprl", "smoke", 3, ENV_ID)
    assert info.action_repeat == 2 and info.episode_length == 25 and info.budget_env_steps == 400
    assert info.end_time is not None and info.config_sha256 and info.git_sha
    # SheepRL must not repeat actions or add a time limit of its own (B1, baselines.md §2.2)
    assert info.config["env"]["action_repeat"] == 1 and info.config["env"]["max_episode_steps"] <= 0
    assert info.config["algo"]["name"] == "dreamer_v3_5" and info.config["seed"] == 3
    # no machine's path in run.json: the run folder is written <run>
    assert str(smoke_run) not in (smoke_run / "run.json").read_text()
    assert info.config["env"]["wrapper"]["run_dir"] == "<run>" and info.config["log_root"] == "<run>/sheeprl"
    # 200 policy steps = 8 Reach episodes of 25 agent steps, counted in simulator steps
    assert [e.env_steps for e in run.episodes] == [50 * (k + 1) for k in range(8)]
    assert all(e.length == 50 and e.success_final is not None for e in run.episodes)
    # a checkpoint (and its evaluation) every 100 policy steps = 200 simulator steps, as planned
    assert [e.env_steps for e in run.evals] == [200, 400] == [2 * s for s in planned_checkpoint_steps(200, 100)]
    assert info.eval_protocol.every_env_steps == 200 and info.eval_protocol.n_episodes == 2
    assert all(e.n_episodes == 2 and e.checkpoint.endswith(".ckpt") for e in run.evals)
    assert all((smoke_run / e.checkpoint).exists() for e in run.evals)


def test_evaluate_script_reproduces_the_training_evaluation(smoke_run, tmp_path):
    from baselines.dreamerv3 import evaluate

    records = evaluate.main([str(smoke_run), "--episodes", "2", "--out", str(tmp_path)])
    during = read_run(smoke_run).evals
    assert [r.env_steps for r in records] == [e.env_steps for e in during]
    for again, first in zip(records, during, strict=True):
        np.testing.assert_allclose(again.returns, first.returns, rtol=1e-5)
        assert again.successes_final == first.successes_final
    lines = (tmp_path / "evals.jsonl").read_text().splitlines()
    assert len(lines) == 2 and json.loads(lines[0])["n_episodes"] == 2


def test_evaluate_refuses_a_folder_without_checkpoints(tmp_path):
    from baselines.dreamerv3 import evaluate

    with pytest.raises(SystemExit, match="no SheepRL checkpoints"):
        evaluate.main([str(tmp_path)])


def test_train_refuses_a_non_empty_run_directory(tmp_path):
    from baselines.dreamerv3 import train

    (tmp_path / "run.json").write_text("{}")
    with pytest.raises(SystemExit, match="not empty"):
        train.main(["--env", ENV_ID, "--preset", "smoke", "--out", str(tmp_path)])


def test_env_factory_records_training_episodes(tmp_path):
    env = make_env(ENV_ID, rank=1, run_dir=str(tmp_path), num_envs=2, env_kwargs={"fast_render": True})
    try:
        obs, _ = env.reset(seed=0)
        assert obs.dtype == np.uint8 and obs.shape == (64, 64, 3)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(np.full(4, 5.0, np.float32))  # clipped, not refused
            assert not terminated
            done = truncated
    finally:
        env.close()
    record = json.loads((tmp_path / "episodes.jsonl").read_text())
    assert record["worker"] == 1 and record["length"] == 50 and record["env_steps"] == 100  # 2 lockstep envs


def test_contract_check_refuses_float_images():
    class FloatImages(gymnasium.Env):
        observation_space = gymnasium.spaces.Box(0, 1, (64, 64, 3), np.float32)
        action_space = gymnasium.spaces.Box(-1, 1, (4,), np.float32)

    with pytest.raises(TypeError, match="uint8 HWC"):
        ContractCheck(FloatImages())


def test_run_json_config_writes_run_folder_paths_as_run():
    from baselines.dreamerv3.train import portable

    run = Path("/data/runs/x")
    config = {"a": "/data/runs/x", "b": ["/data/runs/x/sheeprl/v0", "/data/runs/xy"], "c": {"d": 3, "e": "/elsewhere"}}
    assert portable(config, run) == {
        "a": "<run>",
        "b": ["<run>/sheeprl/v0", "/data/runs/xy"],
        "c": {"d": 3, "e": "/elsewhere"},
    }


def test_presets_are_the_scale_tiers_paper_by_default():
    from baselines.dreamerv3 import train

    assert list(train.PRESETS) == ["paper", "small", "smoke"]
    args, overrides = train.parse(["--env", ENV_ID, "algo.replay_ratio=0.25"])
    assert args.preset == "paper" and train.PRESETS["paper"] == "ours_dreamerv3_12m"
    assert overrides == ["algo.replay_ratio=0.25"]
    with pytest.raises(SystemExit):  # the old size names are not tiers
        train.parse(["--env", ENV_ID, "--preset", "12m"])


def test_small_tier_is_the_1m_model_with_the_stock_batch_and_the_paper_tiers_schedule():
    from omegaconf import OmegaConf

    from baselines.dreamerv3 import train

    def algo_and_checkpoint(preset):
        cfg = OmegaConf.to_container(train.compose([f"exp={train.PRESETS[preset]}"]), resolve=True)
        return cfg["algo"], cfg["checkpoint"], cfg["env"]

    paper, small = algo_and_checkpoint("paper"), algo_and_checkpoint("small")
    assert (paper[0]["dense_units"], small[0]["dense_units"]) == (256, 64)  # 12M vs SheepRL's dreamer_v3_5_1M
    assert small[0]["world_model"]["recurrent_model"]["recurrent_state_size"] == 512
    for algo, checkpoint, env in (paper, small):
        assert (algo["per_rank_batch_size"], algo["per_rank_sequence_length"]) == (16, 64)
        assert algo["replay_ratio"] == 0.5 and checkpoint["every"] == 1500 and env["action_repeat"] == 1


def test_a_sheeprl_action_repeat_other_than_1_is_refused_before_training(tmp_path):
    from baselines.dreamerv3 import train

    for repeat in (2, 0):
        out = tmp_path / f"repeat{repeat}"
        with pytest.raises(SystemExit, match=f"env.action_repeat={repeat} is refused: it must be 1 inside SheepRL"):
            train.main(["--env", ENV_ID, "--preset", "smoke", "--out", str(out), f"env.action_repeat={repeat}"])
        assert not (out / "run.json").exists()  # nothing written, SheepRL never started
    train.check_config({"env": {"action_repeat": 1, "num_envs": 1}})  # ours.yaml's value passes


def test_a_1m_step_budget_evaluates_at_999k_and_1m_with_indices_333_and_334():
    """The paper tier's schedule: 500,000 policy steps (x2 = 1,000,000 simulator steps), a checkpoint every 1,500.

    SheepRL checkpoints at every 1,500 policy steps and at the last one (save_last): 333 evaluations on the
    3,000-step grid, then the final one at 1,000,000, numbered as every method numbers it.
    """
    from omegaconf import OmegaConf

    from baselines.dreamerv3 import train

    cfg = OmegaConf.to_container(train.compose([f"exp={train.PRESETS['paper']}"]), resolve=True)
    total, every = cfg["algo"]["total_steps"], cfg["checkpoint"]["every"]
    assert (total, every, cfg["env"]["num_envs"], cfg["checkpoint"]["save_last"]) == (500_000, 1500, 1, True)
    env_steps = [2 * s for s in planned_checkpoint_steps(total, every, cfg["env"]["num_envs"])]
    assert env_steps == [3_000 * k for k in range(1, 334)] + [1_000_000]
    indices = [checkpoint_eval_index(s, every, repeat=2) for s in env_steps]
    assert indices[-2:] == [333, 334] and indices == list(range(1, 335))
    assert indices == [eval_index(s) for s in env_steps]  # the protocol's numbering, shared with every method
