"""`sold-agent train` end to end on CPU with the debug preset: outputs, resume, bad inputs, gradient flow."""

from __future__ import annotations

import json
import shutil

import pytest
import torch

from sold_agent.agent import SOLDAgent
from sold_agent.config import preset
from sold_agent.train.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from sold_agent.train.evaluate import EvaluateRun, evaluate
from sold_agent.train.loop import TrainRun, train
from sold_agent.train.pretrain import PretrainRun, pretrain

ENV = "SOLD/ReachSpecific-v0"


@pytest.fixture(scope="module")
def debug_savi(tiny_data, tmp_path_factory):
    out = tmp_path_factory.mktemp("savi") / "run"
    pretrain(
        PretrainRun(
            data=tiny_data,
            out=out,
            steps=10,
            preset="debug",
            device="cpu",
            tensorboard=False,
            val_episodes=2,
            progress=False,
        )
    )
    return out / "checkpoints" / "latest.pt"


def run(out, savi, **changes) -> TrainRun:
    settings = {
        "env": ENV,
        "steps": 200,
        "preset": "debug",
        "device": "cpu",
        "out": out,
        "savi": savi,
        "tensorboard": False,
        "progress": False,
    }
    return TrainRun(**{**settings, **changes})


def records(path, name):
    """A jsonl file without its wall-clock fields."""
    lines = [json.loads(line) for line in (path / name).read_text().splitlines()]
    return [{k: v for k, v in line.items() if k != "wall_time"} for line in lines]


def test_smoke_run_writes_metrics_checkpoint_videos_pngs_and_the_results_schema(debug_savi, tmp_path):
    from sold_envs.protocol import read_run

    out = tmp_path / "run"
    last = train(run(out, debug_savi))
    assert set(last) == {"eval/episode_return", "eval/success_rate"}
    result = read_run(out)  # validates run.json, episodes.jsonl, evals.jsonl
    assert result.info.preset == "debug" and result.info.method == "sold"
    assert [e.env_steps for e in result.evals] == [0, 200, 400]  # every 100 agent steps, action repeat 2
    assert len(result.episodes) == 8 and result.episodes[-1].env_steps == 400
    metrics = records(out, "metrics.jsonl")
    trained = [m for m in metrics if "train/dynamics_loss" in m]
    assert trained and all(m["env_steps"] == 2 * m["step"] for m in metrics)
    assert {"train/actor_loss", "train/critic_loss", "train/reward_loss", "gradients/actor"} <= set(trained[0])
    assert sorted(p.name for p in (out / "videos").iterdir()) == ["eval_0.mp4", "eval_200.mp4", "eval_400.mp4"]
    names = {p.name.rsplit("_", 1)[0] for p in (out / "images").iterdir()}
    assert names == {
        "autoencoder_reconstruction",
        "dynamics_prediction",
        "reward_prediction",
        "reward_predictor_attention",
        "actor_attention",
        "latent_imagination",
    }
    assert (out / "checkpoints" / "latest.pt").exists()
    scored = evaluate(EvaluateRun(checkpoint=out, episodes=2, device="cpu", video=True))
    assert len(scored["returns"]) == 2 and 0.0 <= scored["success_rate"] <= 1.0
    assert (out / "evaluate" / "evals.jsonl").exists() and (out / "evaluate" / "eval_400.mp4").exists()
    record = json.loads((out / "evaluate" / "evals.jsonl").read_text())
    assert record["checkpoint"] == "checkpoints/latest.pt"  # relative to the run folder, not this machine's path


def test_resume_after_an_interruption_gives_the_same_run(debug_savi, tmp_path, monkeypatch):
    straight, interrupted = tmp_path / "straight", tmp_path / "interrupted"
    train(run(straight, debug_savi, steps=125))
    real = SOLDAgent.train_step
    calls = {"n": 0}

    def step_then_die(self, window):
        calls["n"] += 1
        if calls["n"] == 7:  # updates happen at steps 50, 75, 100, 125: this is step 125, after the step-100 checkpoint
            raise KeyboardInterrupt
        return real(self, window)

    monkeypatch.setattr(SOLDAgent, "train_step", step_then_die)
    with pytest.raises(KeyboardInterrupt):
        train(run(interrupted, debug_savi, steps=125))
    monkeypatch.setattr(SOLDAgent, "train_step", real)
    train(run(interrupted, debug_savi, steps=125, resume=True))
    for name in ("metrics.jsonl", "episodes.jsonl", "evals.jsonl"):
        assert records(straight, name) == records(interrupted, name), name
    a = torch.load(straight / "checkpoints" / "latest.pt", weights_only=True)
    b = torch.load(interrupted / "checkpoints" / "latest.pt", weights_only=True)
    for key, tensor in a["agent"]["model"].items():
        assert torch.equal(tensor, b["agent"]["model"][key]), key


def test_num_slots_trains_with_a_savi_of_that_many_slots_and_refuses_the_others(tiny_data, debug_savi, tmp_path):
    """S6: --num-slots sets the agent's SAVi slot count; a checkpoint of another count is refused, and the
    flag has no meaning for state slots."""
    five = tmp_path / "savi5"
    pretrain(
        PretrainRun(
            data=tiny_data,
            out=five,
            steps=2,
            preset="debug",
            device="cpu",
            tensorboard=False,
            val_episodes=2,
            progress=False,
            num_slots=5,
        )
    )
    out = tmp_path / "run5"
    train(run(out, five / "checkpoints" / "latest.pt", steps=60, num_slots=5))
    assert json.loads((out / "config.json").read_text())["savi"]["num_slots"] == 5
    weights = load_checkpoint(out / "checkpoints" / "latest.pt")["agent"]["model"]
    assert [tuple(v.shape) for k, v in weights.items() if k.endswith("initializer.slots")] == [(1, 5, 32)]
    with pytest.raises(CheckpointError, match="num_slots 3 does not match the debug preset's 5"):
        train(run(tmp_path / "a", debug_savi, num_slots=5))
    with pytest.raises(ValueError, match="--num-slots"):
        train(run(tmp_path / "b", None, autoencoder="state", num_slots=5))


def test_bad_inputs_give_clear_errors(debug_savi, tmp_path):
    with pytest.raises(KeyError, match="SOLD/ReachSpecific-v0"):
        train(run(tmp_path / "a", debug_savi, env="SOLD/Reach-v9"))
    with pytest.raises(CheckpointError, match="num_slots 3 does not match the small preset's 7"):
        train(run(tmp_path / "b", debug_savi, preset="small"))
    other = load_checkpoint(debug_savi)
    other["config"] = {**other["config"], "savi.image_size": 32}
    save_checkpoint(tmp_path / "savi32.pt", {k: v for k, v in other.items() if k != "format"})
    with pytest.raises(CheckpointError, match="image_size 32 does not match the debug preset's 64"):
        train(run(tmp_path / "b2", tmp_path / "savi32.pt"))
    if not torch.cuda.is_available():
        with pytest.raises(RuntimeError, match="no CUDA device"):
            train(run(tmp_path / "c", debug_savi, device="cuda"))
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "keep.txt").write_text("mine")
    with pytest.raises(FileExistsError, match=r"--resume .* --overwrite"):
        train(run(busy, debug_savi))
    assert (busy / "keep.txt").read_text() == "mine"


def test_imagination_gradients_reach_only_the_actor():
    from sold_agent.behavior.imagination import frozen, imagine

    torch.manual_seed(0)
    agent = SOLDAgent(preset("debug"), action_dim=4)
    slots = torch.randn(2, 2, 3, 32)
    with frozen(agent.dynamics, agent.reward, agent.critic):
        rollout = imagine(agent.dynamics, agent.actor, slots, torch.zeros(2, 1, 4), horizon=3)
        agent.reward(rollout.slots, start=2).mean.sum().backward()
    assert all(
        p.grad is None for m in (agent.dynamics, agent.reward, agent.critic, agent.autoencoder) for p in m.parameters()
    )
    assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.actor.parameters())
    assert all(p.requires_grad for p in agent.dynamics.parameters())  # unfrozen afterwards


def test_an_update_with_chunked_decoding_matches_one_pass():
    """Checkpointed decoding inside the update (decoder frozen for the image loss) gives the same losses."""
    import dataclasses

    import numpy as np

    from sold_agent.data.replay import Window

    rng = np.random.default_rng(0)
    first = np.zeros((2, 5), bool)
    first[:, 0] = True
    window = Window(
        rng.integers(0, 256, (2, 5, 64, 64, 3), dtype=np.uint8),
        rng.uniform(-1, 1, (2, 5, 4)).astype(np.float32),
        rng.normal(size=(2, 5)).astype(np.float32),
        first,
        np.zeros((2, 5), bool),
    )
    results = []
    for chunk in (0, 2):
        chosen = preset("debug")
        chosen = dataclasses.replace(chosen, savi=dataclasses.replace(chosen.savi, decode_chunk=chunk))
        torch.manual_seed(0)
        agent = SOLDAgent(chosen, action_dim=4)
        results.append(agent.train_step(window))
    for key in ("train/reconstruction_loss", "train/image_loss", "train/dynamics_loss", "gradients/dynamics"):
        assert results[0][key] == pytest.approx(results[1][key], rel=1e-5), key


def test_wo_oce_smoke_run_writes_the_same_results_schema(tmp_path):
    """The w/o-OCE ablation (B3, `--autoencoder cnn --from-scratch`: the CNN trained online from its
    initialisation) writes a results folder the shared reader accepts."""
    from sold_envs.protocol import read_run

    out = tmp_path / "wo-oce"
    train(run(out, None, autoencoder="cnn", from_scratch=True, steps=50))  # one update round: 28M parameters
    result = read_run(out)
    assert result.info.method == "sold-wo-oce" and result.info.preset == "debug"
    assert result.info.config["learn"]["autoencoder"] == "cnn" and result.info.pretrain_env_steps == 0
    assert result.info.config["autoencoder_init"] == "scratch" and result.info.config["cnn_checkpoint"] is None
    assert [e.env_steps for e in result.evals] == [0, 100] and len(result.episodes) == 2
    assert not (out / "pretrain").exists()


@pytest.fixture(scope="module")
def debug_cnn(tiny_data, tmp_path_factory):
    """A CNN autoencoder pre-trained for 2 steps by `sold-agent pretrain --autoencoder cnn`."""
    out = tmp_path_factory.mktemp("cnn") / "run"
    pretrain(
        PretrainRun(
            data=tiny_data,
            out=out,
            steps=2,
            preset="debug",
            autoencoder="cnn",
            device="cpu",
            tensorboard=False,
            val_episodes=2,
            progress=False,
        )
    )
    return out / "checkpoints" / "latest.pt"


def test_wo_oce_starts_from_the_pretrained_cnn(debug_cnn, tmp_path):
    """`train --autoencoder cnn --cnn PATH`: the agent's autoencoder is the checkpoint's, exactly, and run.json
    says so (autoencoder_init, the checkpoint, the simulator steps behind its data)."""
    from sold_agent.train.loop import OnlineLoop
    from sold_envs.protocol import read_run

    out = tmp_path / "pretrained"
    loop = OnlineLoop(run(out, None, autoencoder="cnn", cnn=debug_cnn, steps=50))
    try:
        saved = load_checkpoint(debug_cnn)["model"]
        loaded = loop.agent.autoencoder.state_dict()
        assert loaded.keys() == saved.keys()
        for name, tensor in loaded.items():  # weights and BatchNorm running statistics
            assert torch.equal(tensor, saved[name]), name
    finally:
        loop.close()
    info = read_run(out).info
    assert info.method == "sold-wo-oce" and info.config["autoencoder_init"] == "pretrained"
    assert info.config["cnn_checkpoint"].endswith("checkpoints/latest.pt") and info.config["savi_checkpoint"] is None
    assert info.pretrain_env_steps == 6 * 8 * 2  # the tiny data's 6 train episodes of 8 agent steps, repeat 2


def test_a_checkpoint_of_the_other_autoencoder_is_refused(debug_savi, debug_cnn, tmp_path):
    with pytest.raises(CheckpointError, match=r"holds a pre-trained SAVi, but this run's autoencoder is the CNN"):
        train(run(tmp_path / "a", None, autoencoder="cnn", cnn=debug_savi))
    with pytest.raises(CheckpointError, match=r"holds a pre-trained CNN autoencoder \(w/o-OCE\), but .* SAVi"):
        train(run(tmp_path / "b", debug_cnn))
    with pytest.raises(ValueError, match="--autoencoder cnn loads a pre-trained CNN autoencoder with --cnn PATH"):
        train(run(tmp_path / "c", debug_savi, autoencoder="cnn"))
    with pytest.raises(ValueError, match="pass --autoencoder cnn with it"):
        train(run(tmp_path / "d", None, cnn=debug_cnn))
    with pytest.raises(ValueError, match="--from-scratch is an option of --autoencoder cnn"):
        train(run(tmp_path / "e", None, from_scratch=True))
    with pytest.raises(ValueError, match="drop --cnn"):
        train(run(tmp_path / "f", None, autoencoder="cnn", cnn=debug_cnn, from_scratch=True))


def test_wo_oce_without_a_checkpoint_pretrains_its_cnn_first(tmp_path):
    """`train --autoencoder cnn` alone does what SOLD does without --savi: collect, pre-train the CNN with
    `sold-agent pretrain`'s recipe, then train; the method stays sold-wo-oce."""
    from sold_envs.protocol import read_run

    out = tmp_path / "e2e"
    train(run(out, None, autoencoder="cnn", steps=25, pretrain_episodes=2, pretrain_steps=2))  # no update yet
    assert (out / "pretrain" / "cnn" / "checkpoints" / "best.pt").exists()
    assert json.loads((out / "pretrain" / "cnn" / "config.json").read_text())["autoencoder"] == "cnn"
    result = read_run(out)
    assert result.info.method == "sold-wo-oce" and result.info.config["autoencoder_init"] == "pretrained"
    assert result.info.config["cnn_checkpoint"] == "pretrain/cnn/checkpoints/best.pt"
    assert result.info.pretrain_env_steps == 2 * 25 * 2 and [e.env_steps for e in result.evals] == [0, 50]


def test_a_wo_oce_run_from_before_the_pretrained_cnn_resumes_as_scratch(tmp_path):
    """Checkpoints of w/o-OCE runs written before autoencoder_init existed were all from scratch."""
    from sold_agent.train.loop import OnlineLoop

    out = tmp_path / "old"
    train(run(out, None, autoencoder="cnn", from_scratch=True, steps=25))
    path = out / "checkpoints" / "latest.pt"
    state = load_checkpoint(path)
    state["config"] = {k: v for k, v in state["config"].items() if k not in ("autoencoder_init", "cnn_checkpoint")}
    save_checkpoint(path, {k: v for k, v in state.items() if k != "format"})
    with pytest.raises(CheckpointError, match=r"its CNN was scratch: resume with --from-scratch"):
        train(run(out, None, autoencoder="cnn", steps=50, resume=True))
    loop = OnlineLoop(run(out, None, autoencoder="cnn", from_scratch=True, steps=50, resume=True))
    loop.close()
    assert loop.step == 25 and loop.config["autoencoder_init"] == "scratch"


def test_default_run_directories_keep_the_two_methods_apart(tmp_path, monkeypatch):
    from sold_agent.train.run import run_dir

    monkeypatch.chdir(tmp_path)
    sold = run_dir(TrainRun(env=ENV, seed=1))
    ablation = run_dir(TrainRun(env=ENV, seed=1, autoencoder="cnn"))
    assert sold == tmp_path.joinpath("runs/sold/SOLD-ReachSpecific-v0/seed1").relative_to(tmp_path)
    assert ablation.parts[:2] == ("runs", "sold-wo-oce") and ablation.is_dir()


def test_resume_with_a_larger_budget_continues_the_run(debug_savi, tmp_path):
    """The replay capacity follows --steps; a resumed run given more steps loads the smaller buffer."""
    from sold_envs.protocol import read_run

    out = tmp_path / "grow"
    train(run(out, debug_savi, steps=100))
    last = train(run(out, debug_savi, steps=150, resume=True))
    assert set(last) == {"eval/episode_return", "eval/success_rate"}
    result = read_run(out)
    assert [e.env_steps for e in result.evals] == [0, 200, 300] and result.episodes[-1].env_steps == 300
    assert result.info.budget_env_steps == 300 and result.info.config["steps"] == 150  # run.json follows
    state = torch.load(out / "checkpoints" / "latest.pt", weights_only=True)
    assert state["counters"][0] == 150 and state["replay"]["capacity"] > 100 + 100 // 25 + 2


def test_state_slot_run_writes_sold_state_results(tmp_path):
    """--autoencoder state: no images in the update, method sold-state, the slots cached in the replay."""
    from sold_envs.protocol import read_run

    out = tmp_path / "state"
    train(run(out, None, autoencoder="state", steps=100))
    result = read_run(out)
    assert result.info.method == "sold-state" and result.info.config["learn"]["autoencoder"] == "state"
    assert result.info.config["savi_checkpoint"] is None and result.info.pretrain_env_steps == 0
    trained = [m for m in records(out, "metrics.jsonl") if "train/slot_loss" in m]
    assert trained and "train/image_loss" not in trained[0] and "imagine/return" in trained[0]
    replay = torch.load(out / "checkpoints" / "latest.pt", weights_only=True)["replay"]
    assert replay["arrays"]["slots"].shape[1:] == (6, 14)  # gripper + 5 objects (Reach: no separate goal)
    assert not (out / "images").exists()  # nothing to decode
    with pytest.raises(ValueError, match="no use with --autoencoder state"):
        train(run(tmp_path / "x", debug_savi_path(tmp_path), autoencoder="state"))


def test_a_run_from_before_the_slot_gradient_setting_resumes(tmp_path):
    """Checkpoints written before S4 carry no savi.slot_gradient; they passed the full gradient, the only
    behaviour then, so they resume; another recorded value is still refused."""
    from sold_agent.train.loop import OnlineLoop, _legacy_config

    out = tmp_path / "old"
    train(run(out, None, autoencoder="state", steps=25))
    path = out / "checkpoints" / "latest.pt"
    state = {k: v for k, v in load_checkpoint(path).items() if k != "format"}
    state["config"]["savi"].pop("slot_gradient")
    save_checkpoint(path, state)
    loop = OnlineLoop(run(out, None, autoencoder="state", steps=50, resume=True))
    loop.close()
    assert loop.step == 25
    assert _legacy_config({"savi": {"num_slots": 7}})["savi"] == {"num_slots": 7, "slot_gradient": "full"}
    assert _legacy_config({"savi": {"slot_gradient": "last"}})["savi"]["slot_gradient"] == "last"
    state["config"]["savi"]["slot_gradient"] = "last"
    save_checkpoint(path, state)
    with pytest.raises(CheckpointError, match=r"different configuration \(\['savi'\]\)"):
        OnlineLoop(run(out, None, autoencoder="state", steps=50, resume=True))


def debug_savi_path(tmp_path):
    path = tmp_path / "not-used.pt"
    path.write_bytes(b"")
    return path


def test_debug_preset_end_to_end_with_its_own_pretraining(tmp_path):
    """`sold-agent train --preset debug` without --savi: collect, pre-train, train, evaluate (≈1 min here)."""
    from sold_envs.protocol import read_run

    out = tmp_path / "e2e"
    train(run(out, None, steps=100))
    assert (out / "pretrain" / "savi" / "checkpoints" / "best.pt").exists()
    result = read_run(out)
    assert result.info.pretrain_env_steps == 16 * 25 * 2 and [e.env_steps for e in result.evals] == [0, 200]


def test_the_world_model_burst_runs_once_before_behaviour_learning(tmp_path, monkeypatch):
    """R4: at the first training point `world_model_updates` extra updates, without actor or critic."""
    import dataclasses

    from sold_agent.train import loop as loop_module

    def with_burst(name, autoencoder="savi"):
        chosen = preset(name, autoencoder)
        return dataclasses.replace(
            chosen,
            loop=dataclasses.replace(chosen.loop, world_model_updates=3),
            learn=dataclasses.replace(chosen.learn, behavior_after=3),
        )

    monkeypatch.setattr(loop_module, "preset", with_burst)
    calls = []
    real = SOLDAgent.train_step

    def counting(self, window):
        calls.append(self.updates)
        return real(self, window)

    monkeypatch.setattr(SOLDAgent, "train_step", counting)
    out = tmp_path / "burst"
    train(run(out, None, autoencoder="state", steps=100))  # training points at agent steps 50, 75, 100
    assert calls == list(range(9))  # 2 + 3 at step 50, then 2 and 2
    steps = torch.load(out / "checkpoints" / "latest.pt", weights_only=True)["agent"]["steps"]
    assert steps["dynamics"] == 9 and steps["actor"] == 6 and steps["critic"] == 6


def evaluation_indices(monkeypatch) -> list[int]:
    """Record the index of every evaluation the loop runs, from the reset seed of its first episode."""
    from sold_agent.train import loop as loop_module
    from sold_envs.protocol import eval_episode_seed

    indices: list[int] = []
    real = loop_module.evaluate_policy

    def recording(agent, env, episodes, seed, video):
        indices.append((seed - eval_episode_seed(0, 0)) // (eval_episode_seed(1, 0) - eval_episode_seed(0, 0)))
        return real(agent, env, episodes, seed, video)

    monkeypatch.setattr(loop_module, "evaluate_policy", recording)
    return indices


def test_evaluations_are_numbered_by_their_simulator_steps(tmp_path, monkeypatch):
    """B4 (issue 13, item 4): an evaluation's index is ceil(env_steps / every) (sold_envs.protocol.eval_index),
    not a count of evaluations, so a final evaluation off the grid and one that waited for an episode
    boundary get the index every method gives them; an interrupted and resumed run numbers the same."""
    from sold_agent.train import loop as loop_module

    indices = evaluation_indices(monkeypatch)
    train(run(tmp_path / "straight", None, autoencoder="state", steps=125))  # off the grid of 100
    assert indices == [0, 1, 2]  # env steps 0, 200, 250 with every 200: the final one is ceil(250 / 200)

    indices.clear()
    real = SOLDAgent.train_step
    calls = {"n": 0}

    def step_then_die(self, window):
        calls["n"] += 1
        if calls["n"] == 7:  # at step 125, after the step-100 evaluation and checkpoint
            raise KeyboardInterrupt
        return real(self, window)

    monkeypatch.setattr(SOLDAgent, "train_step", step_then_die)
    with pytest.raises(KeyboardInterrupt):
        train(run(tmp_path / "interrupted", None, autoencoder="state", steps=125))
    monkeypatch.setattr(SOLDAgent, "train_step", real)
    train(run(tmp_path / "interrupted", None, autoencoder="state", steps=125, resume=True))
    assert indices == [0, 1, 2]

    def every_60(name, autoencoder="savi"):  # not a multiple of Reach's 25-step episodes
        import dataclasses

        chosen = preset(name, autoencoder)
        return dataclasses.replace(chosen, loop=dataclasses.replace(chosen.loop, eval_every=60))

    monkeypatch.setattr(loop_module, "preset", every_60)
    indices.clear()
    train(run(tmp_path / "late", None, autoencoder="state", steps=125))
    # due at 0, 60, 120 agent steps, run at the episode boundaries 0, 75, 125: env steps 0, 150, 250 with
    # every 120 -> 0, ceil(1.25) = 2, ceil(2.08) = 3 (a count would say 0, 1, 2)
    assert indices == [0, 2, 3]


def test_the_paper_budget_of_1m_simulator_steps_ends_on_index_334():
    """B4 at the paper's scale: the paper preset evaluates every 1,500 agent steps (3,000 simulator steps at
    the suite's repeat of 2); its 999,000-step evaluation is index 333 and the final one at 1,000,000 is 334,
    the indices the DreamerV3 and TD-MPC2 launchers give (tests/baselines); the loop computes exactly this."""
    from sold_envs.protocol import eval_index

    every = preset("paper").loop.eval_every * 2
    assert every == 3_000
    due = [*range(0, 500_000, preset("paper").loop.eval_every), 500_000]  # agent steps, final included
    indices = [eval_index(step * 2, every) for step in due]
    assert indices[-2:] == [333, 334] and indices == sorted(set(indices))


def _comparable_metrics(out):
    """metrics.jsonl without wall-clock fields, as (step, sorted items) rows."""
    rows = []
    for line in (out / "metrics.jsonl").read_text().splitlines():
        record = json.loads(line)
        rows.append(
            {k: v for k, v in record.items() if "time" not in k and "per_second" not in k and "seconds" not in k}
        )
    return rows


@pytest.mark.parametrize(
    ("first", "budget"),
    [pytest.param(100, 150, marks=pytest.mark.slow), (60, 100)],  # on the grid: the case (slow, 90 s)
)
def test_a_split_run_equals_the_uninterrupted_one(debug_savi, tmp_path, first, budget):
    """Issue 20, item 5: `--steps first`, then `--resume --steps budget`, against `--steps budget` straight.
    Off the evaluation grid (60: the first part ends at the episode boundary 75) the split run has one extra
    evaluation there; the rest is equal. (The issue's case, 200 then 400 steps, is the first kind.)"""
    straight, split = tmp_path / "straight", tmp_path / "split"
    train(run(straight, debug_savi, steps=budget, seed=1))
    train(run(split, debug_savi, steps=first, seed=1))
    train(run(split, debug_savi, steps=budget, seed=1, resume=True))
    a = torch.load(straight / "checkpoints" / "latest.pt", weights_only=True)
    b = torch.load(split / "checkpoints" / "latest.pt", weights_only=True)
    extra_evals = 0 if first % 100 == 0 else 1
    step, next_eval, evals_done, last_eval = a["counters"]
    assert b["counters"] == [step, next_eval, evals_done + extra_evals, last_eval]  # evals_done only counts
    for name, tensor in a["agent"]["model"].items():
        assert torch.equal(tensor, b["agent"]["model"][name]), name
    evals_a = [json.loads(x) for x in (straight / "evals.jsonl").read_text().splitlines()]
    evals_b = [json.loads(x) for x in (split / "evals.jsonl").read_text().splitlines()]
    extra = [e for e in evals_b if e["env_steps"] not in {x["env_steps"] for x in evals_a}]
    assert len(extra) == extra_evals
    kept = [e for e in evals_b if e not in extra]
    assert [e["returns"] for e in kept] == [e["returns"] for e in evals_a]
    metrics_a, metrics_b = _comparable_metrics(straight), _comparable_metrics(split)
    extra_steps = {e["env_steps"] // 2 for e in extra}  # agent steps (action repeat 2)
    metrics_b = [r for r in metrics_b if not (r["step"] in extra_steps and any(k.startswith("eval/") for k in r))]
    assert metrics_a == metrics_b


def test_the_replay_holds_every_episode_up_to_the_first_boundary_after_the_budget():
    from sold_agent.train.loop import replay_capacity

    assert replay_capacity(10**6, 110, 25) == 5 * 26  # the run ends at step 125: 5 episodes of 26 steps
    assert replay_capacity(10**6, 200, 25) == 8 * 26
    assert replay_capacity(100, 200, 25) == 100  # the preset's capacity caps it


def test_r12_seed_episodes_play_random_scripted_and_mixed_in_turn(tmp_path):
    """R12 (--seed-policy thirds): seed episode k is random, scripted or mixed as k mod 3. The scripted one
    is the oracle's episode (it succeeds, as the oracle does on every Reach reset), the random one is not;
    after the seed steps the actor plays. The default keeps the seeded uniform stream of before R12."""
    import numpy as np

    from sold_envs.protocol import read_run

    out = tmp_path / "r12"
    train(run(out, None, autoencoder="state", steps=100, seed_policy="thirds", seed_steps=75))
    config = read_run(out).info.config["loop"]
    assert config["seed_policy"] == "thirds" and config["seed_steps"] == 75
    episodes = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    random_, scripted, mixed = episodes[:3]
    assert scripted["success_final"] and scripted["return"] > 30.0  # the oracle: ~47.6 on Reach
    assert not random_["success_final"] and random_["return"] < scripted["return"] / 3
    assert mixed["return"] > random_["return"]
    # the same flags give the same seed episodes
    again = tmp_path / "r12-again"
    train(run(again, None, autoencoder="state", steps=100, seed_policy="thirds", seed_steps=75))
    assert records(again, "episodes.jsonl") == records(out, "episodes.jsonl")

    # default: random seed steps, drawn from the run's seeded generator exactly as before R12
    plain = tmp_path / "plain"
    train(run(plain, None, autoencoder="state", steps=25))
    assert read_run(plain).info.config["loop"]["seed_policy"] == "random"
    actions = torch.load(plain / "checkpoints" / "latest.pt", weights_only=True)["replay"]["arrays"]["action"]
    rng = np.random.default_rng(0)
    expected = np.stack([rng.uniform(-1.0, 1.0, 4).astype(np.float32) for _ in range(25)])
    np.testing.assert_array_equal(np.asarray(actions[1:26]), expected)  # row 0: the first frame's zero action


def test_r13_oracle_episodes_by_index_by_hand():
    from sold_agent.data.collect import oracle_episode_kind

    kinds = [oracle_episode_kind(k, 3) for k in range(12)]
    assert kinds == [None, None, "scripted", None, None, "mixed", None, None, "scripted", None, None, "mixed"]
    assert {oracle_episode_kind(k, 0) for k in range(10)} == {None}
    with pytest.raises(ValueError, match="every must be >= 0"):
        oracle_episode_kind(0, -2)
    # who plays: the seed kinds while an episode starts inside the seed steps, then R13's oracle or the actor
    from sold_agent.data.collect import episode_player

    rules = (75, "thirds", 3)  # 75 seed steps of 25-step episodes, then every third episode the oracle's
    played = [episode_player(k, 25 * k, *rules) for k in range(6)]
    assert played == [
        ("seed", "random"),
        ("seed", "scripted"),
        ("seed", "mixed"),
        ("actor", None),
        ("actor", None),
        ("oracle", "mixed"),
    ]
    assert episode_player(2, 50, 75, "random", 0) == ("seed", "random")


def test_r13_the_oracle_plays_every_nth_episode_after_the_seeds_and_resumes_exactly(tmp_path):
    """R13 (--scripted-every 2): after the seed steps, episodes 3, 5, 7, ... are the oracle's, mixed and
    scripted in turn (3: mixed, 5: scripted, 7: mixed); the seed episodes and the actor's stay as without R13. A run
    split by --resume plays the same episodes as one straight run."""
    from sold_envs.protocol import read_run

    out = tmp_path / "r13"
    train(run(out, None, autoencoder="state", steps=200, seed_steps=50, scripted_every=2))
    assert read_run(out).info.config["loop"]["scripted_every"] == 2
    episodes = records(out, "episodes.jsonl")
    assert len(episodes) == 8  # 25 agent steps each
    scripted, actor = episodes[5], [episodes[k] for k in (2, 4, 6)]
    assert scripted["success_final"] and scripted["return"] > 30.0  # the oracle: ~47.6 on Reach
    assert all(e["return"] < scripted["return"] / 3 for e in actor)
    # the seed episodes (random, k = 0, 1) are those of a run without R13: the same seeded stream
    plain = tmp_path / "plain"
    train(run(plain, None, autoencoder="state", steps=50, seed_steps=50))
    assert records(plain, "episodes.jsonl") == episodes[:2]
    # split at step 100 and resumed: the same episodes as straight through
    split = tmp_path / "split"
    train(run(split, None, autoencoder="state", steps=100, seed_steps=50, scripted_every=2))
    train(run(split, None, autoencoder="state", steps=200, seed_steps=50, scripted_every=2, resume=True))
    assert records(split, "episodes.jsonl") == episodes
    # results/episode_kinds.py tells the episodes apart by the same rules: the oracle's success is its own
    from results.episode_kinds import summary

    rows = {row["kind"]: row for row in summary(out, per=8)}
    assert {k: r["n"] for k, r in rows.items()} == {
        "seed random": 2,
        "actor": 3,
        "oracle mixed": 2,
        "oracle scripted": 1,
    }
    assert rows["oracle scripted"]["success_final"] == 100.0 and rows["oracle scripted"]["return"] == scripted["return"]
    assert rows["actor"]["return"] == pytest.approx(sum(episodes[k]["return"] for k in (2, 4, 6)) / 3)


def test_r16_handoff_players_and_steps_by_hand():
    import numpy as np

    from sold_agent.data.collect import episode_player, handoff_steps

    rules = (50, "random", 3)  # 50 seed steps of 25-step episodes, R13 every third episode
    played = [episode_player(k, 25 * k, *rules, 2) for k in range(8)]
    assert played == [
        ("seed", "random"),
        ("seed", "random"),
        ("oracle", "scripted"),  # R13 first: k % 3 == 2
        ("handoff", None),  # then R16 where k % 2 == 1
        ("actor", None),
        ("oracle", "mixed"),  # k = 5: R16's index too, but R13 has it
        ("actor", None),
        ("handoff", None),
    ]
    assert [episode_player(k, 25 * k, *rules) for k in range(8)] == [
        episode_player(k, 25 * k, *rules, 0) for k in range(8)
    ]
    with pytest.raises(ValueError, match="handoff_every must be >= 0"):
        episode_player(3, 75, 50, "random", 0, -1)
    from sold_agent.config import LoopConfig

    for shared in (3, 6):  # R13 would take every (3) or half (6) of R16's indices: refused
        with pytest.raises(ValueError, match="must be coprime with scripted_every"):
            LoopConfig(scripted_every=3, handoff_every=shared)
    assert LoopConfig(scripted_every=3, handoff_every=4).handoff_every == 4 and LoopConfig(handoff_every=3)
    # with coprime N and R13's E, R16 takes exactly every N-th of the episodes R13 leaves
    players = [episode_player(k, 25 * k, 0, "random", 3, 4)[0] for k in range(120)]
    left = [p for p in players if p != "oracle"]
    assert len(left) == 80 and left.count("handoff") == 20
    draws = [handoff_steps(np.random.default_rng(k), 50) for k in range(400)]
    assert min(draws) == 0 and max(draws) == 25  # uniform on 0 .. half the episode, both ends included
    assert handoff_steps(np.random.default_rng(7), 50) == handoff_steps(np.random.default_rng(7), 50)


def test_r16_handoff_episodes_start_with_the_oracle_then_the_actor_and_resume_exactly(tmp_path):
    """R16 (--handoff-every 2): after the seed steps, episodes 3, 5, 7 begin with the oracle's actions for a
    drawn number of steps (at most half of the 25), then the actor's samples; the other episodes have no
    oracle prefix. Checked by replaying the run's envs and its oracle on the recorded actions."""
    import numpy as np

    from sold_agent import envs
    from sold_agent.config import LoopConfig
    from sold_agent.train.loop import _legacy_config

    with pytest.raises(ValueError, match="--handoff-every -1: handoff_every must be >= 0"):
        train(run(tmp_path / "bad", None, autoencoder="state", handoff_every=-1))
    with pytest.raises(
        ValueError, match=r"--handoff-every 6: handoff_every \(6\) must be coprime with scripted_every \(3\)"
    ):
        train(run(tmp_path / "bad", None, autoencoder="state", scripted_every=3, handoff_every=6))
    assert not (tmp_path / "bad").exists()
    with pytest.raises(ValueError, match="handoff_every must be >= 0"):
        LoopConfig(handoff_every=-2)
    assert _legacy_config({"loop": {"seed_steps": 250}})["loop"]["handoff_every"] == 0
    out = tmp_path / "r16"
    train(run(out, None, autoencoder="state", steps=200, seed_steps=50, handoff_every=2))
    assert json.loads((out / "config.json").read_text())["loop"]["handoff_every"] == 2
    actions = np.asarray(torch.load(out / "checkpoints" / "latest.pt", weights_only=True)["replay"]["arrays"]["action"])
    env = envs.make_env(ENV)
    oracle = envs.scripted_policy(env)
    low, high = env.action_space.low, env.action_space.high
    leads = []  # per episode: how many first actions are the oracle's
    try:
        for e in range(8):
            _, info = env.reset(seed=0 if e == 0 else None)
            oracle.reset()
            lead, following = 0, True
            for j in range(25):
                taken = actions[26 * e + 1 + j]  # row 0 of each episode: its first frame's zero action
                advice = np.clip(np.asarray(oracle(info), np.float64), low, high).astype(np.float32)
                following = following and np.array_equal(taken, advice)
                lead += following
                _, _, _, _, info = env.step(taken)
            leads.append(lead)
    finally:
        env.close()
    assert [leads[k] for k in (0, 1, 2, 4, 6)] == [0] * 5  # seeds (random) and the actor's own
    assert all(0 <= leads[k] <= 12 for k in (3, 5, 7)) and max(leads[k] for k in (3, 5, 7)) > 0
    assert any(0 < leads[k] < 25 for k in (3, 5, 7))  # ... and then the actor, not the oracle, finishes
    episodes = records(out, "episodes.jsonl")
    split = tmp_path / "split"
    train(run(split, None, autoencoder="state", steps=100, seed_steps=50, handoff_every=2))
    train(run(split, None, autoencoder="state", steps=200, seed_steps=50, handoff_every=2, resume=True))
    assert records(split, "episodes.jsonl") == episodes
    from results.episode_kinds import summary

    assert {row["kind"]: row["n"] for row in summary(out, per=8)} == {"seed random": 2, "actor": 3, "handoff": 3}
    _a_checkpoint_without_resumes(tmp_path, "loop.handoff_every", {"handoff_every": 2})


def test_r17_flags_mark_exactly_the_oracle_steps_and_a_split_run_resumes_them(tmp_path):
    """R17 (--oracle-bc-weight): the replay's oracle flag is set exactly at the steps whose action is the
    oracle's own (R12's scripted seed episode, R13's scripted one, R16's hand-off prefixes), never at
    random, mixed or actor steps; checked by replaying the run's envs and oracle on the recorded actions. A
    run split in two stores the same flags and episodes; bad flags are refused."""
    import numpy as np

    from sold_agent import envs
    from sold_agent.train.loop import _legacy_config

    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="--oracle-bc-weight must be >= 0"):
            train(run(tmp_path / "bad", None, autoencoder="state", oracle_bc_weight=bad))
    with pytest.raises(ValueError, match=r"none would be played \(seed policy random"):
        train(run(tmp_path / "bad", None, autoencoder="state", oracle_bc_weight=1.0))
    with pytest.raises(
        ValueError, match=r"none would be played \(seed policy thirds, 25 seed steps of episodes of 25\)"
    ):
        train(
            run(tmp_path / "bad", None, autoencoder="state", oracle_bc_weight=1.0, seed_policy="thirds", seed_steps=25)
        )
    assert not (tmp_path / "bad").exists()
    assert _legacy_config({"learn": {"entropy": 3e-4}})["learn"]["oracle_bc_weight"] == 0.0
    flags = {"seed_policy": "thirds", "seed_steps": 75, "scripted_every": 3, "handoff_every": 2}
    out = tmp_path / "r17"
    train(run(out, None, autoencoder="state", steps=250, oracle_bc_weight=1.0, **flags))
    assert json.loads((out / "config.json").read_text())["learn"]["oracle_bc_weight"] == 1.0
    arrays = torch.load(out / "checkpoints" / "latest.pt", weights_only=True)["replay"]["arrays"]
    actions, flagged = np.asarray(arrays["action"]), np.asarray(arrays["oracle"])
    env = envs.make_env(ENV)
    oracle = envs.scripted_policy(env)
    low, high = env.action_space.low, env.action_space.high
    followed = np.zeros_like(flagged)
    try:
        for e in range(10):
            _, info = env.reset(seed=0 if e == 0 else None)
            oracle.reset()
            for j in range(25):
                taken = actions[26 * e + 1 + j]  # row 0 of each episode: its first frame's zero action
                advice = np.clip(np.asarray(oracle(info), np.float64), low, high).astype(np.float32)
                followed[26 * e + 1 + j] = np.array_equal(taken, advice)
                _, _, _, _, info = env.step(taken)
    finally:
        env.close()
    assert np.array_equal(flagged, followed)
    per_episode = flagged.reshape(10, 26).sum(1)
    assert per_episode[1] == 25 and per_episode[[0, 2]].sum() == 0  # seeds: random, scripted, mixed
    assert per_episode[3:].sum() > 25 and not flagged[::26].any()  # R13's and R16's, never a first frame
    split = tmp_path / "split"
    train(run(split, None, autoencoder="state", steps=125, oracle_bc_weight=1.0, **flags))
    train(run(split, None, autoencoder="state", steps=250, oracle_bc_weight=1.0, resume=True, **flags))
    again = torch.load(split / "checkpoints" / "latest.pt", weights_only=True)["replay"]["arrays"]["oracle"]
    assert np.array_equal(np.asarray(again), flagged)
    assert records(split, "episodes.jsonl") == records(out, "episodes.jsonl")
    _a_checkpoint_without_resumes(tmp_path, "learn.oracle_bc_weight", {"oracle_bc_weight": 1.0}, flags)


def test_r18_clones_the_oracle_seed_steps_once_at_the_first_update_and_a_split_run_resumes_exactly(tmp_path):
    """R18 (--actor-pretrain N): N behaviour-cloning updates of the actor alone, once, right after the seed
    steps; the imitation error falls over them; the actor then differs from R17's alone; a run split inside
    the seed steps resumes to the same episodes; bad flags are refused."""
    from sold_agent.config import LoopConfig
    from sold_agent.train.loop import _legacy_config

    for bad in ({"actor_pretrain_updates": -1}, {"actor_pretrain_batch": 0}, {"actor_pretrain_lr": 0.0}):
        with pytest.raises(ValueError, match="actor_pretrain_updates must be >= 0"):
            LoopConfig(**bad)
    thirds = {"seed_policy": "thirds", "seed_steps": 75}
    with pytest.raises(ValueError, match=r"--actor-pretrain \(R18\) clones the oracle's seed steps"):
        train(run(tmp_path / "bad", None, autoencoder="state", actor_pretrain=10, **thirds))
    with pytest.raises(ValueError, match=r"--actor-pretrain \(R18\) clones"):
        train(
            run(tmp_path / "bad", None, autoencoder="state", actor_pretrain=10, oracle_bc_weight=1.0, scripted_every=3)
        )
    with pytest.raises(ValueError, match="--actor-pretrain -1: actor_pretrain_updates must be >= 0"):
        train(run(tmp_path / "bad", None, autoencoder="state", actor_pretrain=-1, oracle_bc_weight=1.0, **thirds))
    assert not (tmp_path / "bad").exists()
    assert _legacy_config({"loop": {"seed_steps": 250}})["loop"]["actor_pretrain_updates"] == 0
    flags = {"oracle_bc_weight": 1.0, **thirds}
    out, plain = tmp_path / "r18", tmp_path / "r17"
    train(run(out, None, autoencoder="state", steps=150, actor_pretrain=60, **flags))
    train(run(plain, None, autoencoder="state", steps=150, **flags))
    rows = [r for r in records(out, "metrics.jsonl") if "pretrain/actor_bc_loss_first" in r]
    assert len(rows) == 1 and rows[0]["step"] <= 100  # once, in the log line after the seed steps
    assert rows[0]["pretrain/actor_bc_loss_last"] < rows[0]["pretrain/actor_bc_loss_first"]
    assert not any("pretrain/actor_bc_loss_first" in r for r in records(plain, "metrics.jsonl"))
    assert json.loads((out / "config.json").read_text())["loop"]["actor_pretrain_updates"] == 60
    actors = [torch.load(p / "checkpoints" / "latest.pt", weights_only=True)["agent"]["model"] for p in (out, plain)]
    assert any(not torch.equal(actors[0][k], actors[1][k]) for k in actors[0] if k.startswith("actor."))
    split = tmp_path / "split"
    train(run(split, None, autoencoder="state", steps=50, actor_pretrain=60, **flags))
    train(run(split, None, autoencoder="state", steps=150, actor_pretrain=60, resume=True, **flags))
    assert records(split, "episodes.jsonl") == records(out, "episodes.jsonl")
    _a_checkpoint_without_resumes(tmp_path, "loop.actor_pretrain_updates", {"actor_pretrain": 10}, flags)


def test_r19_flag_is_checked_recorded_and_a_checkpoint_from_before_resumes(tmp_path):
    """R19 (--oracle-bc-moving-weight W): refused without R17 or when not > 0; recorded in config.json; a
    checkpoint from before R19 resumes as W = 1 and refuses another W."""
    from sold_agent.train.loop import _legacy_config

    thirds = {"seed_policy": "thirds", "seed_steps": 75}
    with pytest.raises(ValueError, match=r"--oracle-bc-moving-weight \(R19\) weighs R17's loss"):
        train(run(tmp_path / "bad", None, autoencoder="state", oracle_bc_moving_weight=10.0, **thirds))
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match=r"--oracle-bc-moving-weight .*: oracle_bc_moving_weight must be > 0"):
            train(run(tmp_path / "bad", None, autoencoder="state", oracle_bc_weight=1.0, oracle_bc_moving_weight=bad))
    assert not (tmp_path / "bad").exists()
    assert _legacy_config({"learn": {"entropy": 3e-4}})["learn"]["oracle_bc_moving_weight"] == 1.0
    flags = {"oracle_bc_weight": 1.0, **thirds}
    out = tmp_path / "r19"
    train(run(out, None, autoencoder="state", steps=100, actor_pretrain=20, oracle_bc_moving_weight=10.0, **flags))
    assert json.loads((out / "config.json").read_text())["learn"]["oracle_bc_moving_weight"] == 10.0
    _a_checkpoint_without_resumes(tmp_path, "learn.oracle_bc_moving_weight", {"oracle_bc_moving_weight": 10.0}, flags)


def test_r21_flag_is_checked_recorded_changes_the_cloned_actor_and_a_checkpoint_from_before_resumes(tmp_path):
    """R21 (--actor-pretrain-windows oracle): refused without R18 or with an unknown value; recorded; R18's
    cloning on its windows gives another actor than on the replay's, and its error falls; a checkpoint from
    before R21 resumes as 'replay' and refuses 'oracle'."""
    from sold_agent.config import LoopConfig
    from sold_agent.train.loop import _legacy_config

    thirds = {"seed_policy": "thirds", "seed_steps": 75, "oracle_bc_weight": 1.0}
    with pytest.raises(ValueError, match=r"--actor-pretrain-windows \(R21\) draws R18's cloning windows"):
        train(run(tmp_path / "bad", None, autoencoder="state", actor_pretrain_windows="oracle", **thirds))
    with pytest.raises(ValueError, match="--actor-pretrain-windows must be one of"):
        train(run(tmp_path / "bad", None, autoencoder="state", actor_pretrain=10, actor_pretrain_windows="x", **thirds))
    with pytest.raises(ValueError, match="actor_pretrain_windows must be one of"):
        LoopConfig(actor_pretrain_windows="episodes")
    short = {**thirds, "seed_steps": 30}  # R12's scripted seed episode 1 would not be stored by step 30
    with pytest.raises(ValueError, match=r"--actor-pretrain \(R18\) clones the oracle's stored seed episodes.*>= 50"):
        train(run(tmp_path / "bad", None, autoencoder="state", actor_pretrain=10, **short))
    assert not (tmp_path / "bad").exists()
    assert _legacy_config({"loop": {"seed_steps": 250}})["loop"]["actor_pretrain_windows"] == "replay"
    flags = {"actor_pretrain": 60, "oracle_bc_moving_weight": 10.0, **thirds}
    actors = {}
    for windows in ("replay", "oracle"):
        out = tmp_path / windows
        train(run(out, None, autoencoder="state", steps=100, actor_pretrain_windows=windows, **flags))
        assert json.loads((out / "config.json").read_text())["loop"]["actor_pretrain_windows"] == windows
        (row,) = [r for r in records(out, "metrics.jsonl") if "pretrain/actor_bc_loss_first" in r]
        assert row["pretrain/actor_bc_loss_last"] < row["pretrain/actor_bc_loss_first"]
        actors[windows] = torch.load(out / "checkpoints" / "latest.pt", weights_only=True)["agent"]["model"]
    assert any(
        not torch.equal(actors["replay"][k], actors["oracle"][k]) for k in actors["oracle"] if k.startswith("actor.")
    )
    _a_checkpoint_without_resumes(
        tmp_path, "loop.actor_pretrain_windows", {"actor_pretrain_windows": "oracle"}, {"actor_pretrain": 10, **thirds}
    )


def test_r23_asks_the_oracle_once_a_step_stores_its_answers_changes_no_seed_step_and_resumes(tmp_path, monkeypatch):
    """R23 (--oracle-advice): refused without R17; the oracle is asked once at every step whoever acts, the
    replay keeps its answers in order (zeros at resets, the action itself where the oracle acted); the seed
    steps are those of a run without it (Reach's oracle has no memory), the actor trained on them differs; a
    split run replays the straight one; a checkpoint from before R23 resumes as off and refuses it on."""
    import numpy as np

    from sold_agent import envs

    thirds = {"seed_policy": "thirds", "seed_steps": 75, "oracle_bc_weight": 1.0, "scripted_every": 3}
    with pytest.raises(ValueError, match=r"--oracle-advice \(R23\) relabels R17's imitation targets"):
        train(run(tmp_path / "bad", None, autoencoder="state", oracle_advice=True, seed_policy="thirds"))
    assert not (tmp_path / "bad").exists()
    answers, real = [], envs.scripted_policy

    def recording(env):
        oracle = real(env)

        class Recorded:
            def reset(self) -> None:
                oracle.reset()

            def __call__(self, info):
                answers.append(np.clip(np.asarray(oracle(info), np.float64), -1.0, 1.0).astype(np.float32))
                return answers[-1]

        return Recorded()

    monkeypatch.setattr(envs, "scripted_policy", recording)
    advised, plain = tmp_path / "advised", tmp_path / "plain"
    train(run(advised, None, autoencoder="state", steps=150, actor_pretrain=20, oracle_advice=True, **thirds))
    assert len(answers) == 150  # once a step, whoever acted
    monkeypatch.setattr(envs, "scripted_policy", real)
    train(run(plain, None, autoencoder="state", steps=150, actor_pretrain=20, **thirds))
    assert json.loads((advised / "config.json").read_text())["loop"]["oracle_advice"] is True
    replay = torch.load(advised / "checkpoints" / "latest.pt", weights_only=True)["replay"]["arrays"]
    first, advice = replay["is_first"].numpy(), replay["advice"].numpy()
    assert np.array_equal(advice[~first], np.stack(answers)) and not advice[first].any()
    by_oracle = replay["oracle"].numpy()
    assert by_oracle.any() and np.array_equal(advice[by_oracle], replay["action"].numpy()[by_oracle])
    assert not np.allclose(advice[~first & ~by_oracle], replay["action"].numpy()[~first & ~by_oracle])
    seeds = [e for e in records(advised, "episodes.jsonl") if e["env_steps"] <= 2 * 75]
    assert seeds and seeds == [e for e in records(plain, "episodes.jsonl") if e["env_steps"] <= 2 * 75]
    actors = [
        torch.load(p / "checkpoints" / "latest.pt", weights_only=True)["agent"]["model"] for p in (advised, plain)
    ]
    assert any(not torch.equal(actors[0][k], actors[1][k]) for k in actors[0] if k.startswith("actor."))
    split, flags = tmp_path / "split", {"actor_pretrain": 20, "oracle_advice": True, **thirds}
    train(run(split, None, autoencoder="state", steps=100, **flags))
    train(run(split, None, autoencoder="state", steps=150, resume=True, **flags))
    assert records(split, "episodes.jsonl") == records(advised, "episodes.jsonl")
    _a_checkpoint_without_resumes(tmp_path, "loop.oracle_advice", {"oracle_advice": True}, thirds)


def test_r22_state_runs_render_no_frames_train_the_same_and_a_run_from_before_resumes_rendering(tmp_path, monkeypatch):
    """R22: a state run's envs are made with pixels=False (empty observations in the replay and run.json,
    no eval video) and it trains exactly as with frames: the same episodes, evaluations and metrics. A run
    whose run.json records frames (begun before R22) resumes rendering, its frames replay loads, and it
    continues as a straight run does. Pixel runs and the non-task envs keep their frames."""
    import sold_agent.train.loop as loop_module
    from sold_agent import envs
    from sold_agent.train.loop import env_kwargs

    flags = {"autoencoder": "state", "seed_policy": "thirds", "seed_steps": 75, "oracle_bc_weight": 1.0}
    blind, seeing = tmp_path / "blind", tmp_path / "seeing"
    train(run(blind, None, steps=150, **flags))
    real = loop_module.env_kwargs
    monkeypatch.setattr(loop_module, "env_kwargs", lambda run: {})  # as before R22
    train(run(seeing, None, steps=150, **flags))
    for name in ("episodes.jsonl", "evals.jsonl", "metrics.jsonl"):
        assert records(blind, name) == records(seeing, name), name
    assert json.loads((blind / "run.json").read_text())["observation_shape"] == [0]
    assert json.loads((seeing / "run.json").read_text())["observation_shape"] == [64, 64, 3]
    replays = [torch.load(p / "checkpoints" / "latest.pt", weights_only=True)["replay"] for p in (blind, seeing)]
    assert replays[0]["arrays"]["obs"].shape[1:] == (0,) and replays[1]["arrays"]["obs"].shape[1:] == (64, 64, 3)
    assert torch.equal(replays[0]["arrays"]["slots"], replays[1]["arrays"]["slots"])
    assert not (blind / "videos").exists() and any((seeing / "videos").iterdir())
    old = tmp_path / "old"
    train(run(old, None, steps=50, **flags))  # still patched: a run from before R22
    monkeypatch.setattr(loop_module, "env_kwargs", real)
    assert env_kwargs(run(old, None, steps=150, resume=True, **flags)) == {}
    train(run(old, None, steps=150, resume=True, **flags))
    assert records(old, "episodes.jsonl") == records(seeing, "episodes.jsonl")
    assert env_kwargs(run(blind, None, steps=200, resume=True, **flags)) == {"pixels": False}
    assert env_kwargs(run(tmp_path / "px", None)) == {}  # a SAVi run sees frames
    dmc = run(tmp_path / "dmc", None, env="SOLD/DMC-CartpoleBalance-v0", autoencoder="state")
    assert not envs.is_task(dmc.env) and envs.is_task(ENV) and env_kwargs(dmc) == {}  # no pixels flag there


def test_bc_offline_trains_the_actor_on_the_oracle_steps_alone_and_refuses_runs_without_flags(tmp_path, monkeypatch):
    """results/bc_offline.py on a small R17 run: scores before the first update and every ``every``, its
    imitation error falls, ``--fresh`` starts from another actor, and a run without R17's flags is refused."""
    import sys

    import results.bc_offline as bc_offline

    flags = {"seed_policy": "thirds", "seed_steps": 75, "scripted_every": 3}
    out = tmp_path / "r17"
    train(run(out, None, autoencoder="state", steps=150, oracle_bc_weight=1.0, **flags))
    rows = {}
    for fresh in (False, True):
        target = tmp_path / f"bc{fresh}.json"
        argv = [str(out), "--updates", "40", "--every", "20", "--episodes", "1", "--lr", "1e-2", "--out", str(target)]
        monkeypatch.setattr(sys, "argv", ["bc_offline", *argv, *(["--fresh"] if fresh else [])])
        bc_offline.main()
        summary = json.loads(target.read_text())
        rows[fresh] = summary["rows"]
        assert [r["updates"] for r in rows[fresh]] == [0, 20, 40] and rows[fresh][0]["bc_loss"] is None
        assert rows[fresh][2]["bc_loss"] < rows[fresh][1]["bc_loss"]
        assert summary["oracle_steps"] == 25  # seed episode 1; R13's episode 5 is a mixed one (5 // 3 odd)
    assert rows[True][1]["bc_loss"] != rows[False][1]["bc_loss"]
    plain = tmp_path / "plain"
    train(run(plain, None, autoencoder="state", steps=25))
    monkeypatch.setattr(sys, "argv", ["bc_offline", str(plain)])
    with pytest.raises(SystemExit, match="has no oracle flags"):
        bc_offline.main()


def test_bc_scaling_clones_fresh_actors_on_the_oracles_episodes_by_count(tmp_path, monkeypatch):
    """results/bc_scaling.py: the oracle's episodes are recorded with slots and oracle flags on every step
    but the reset step; each size gets a fresh actor, scored before the first update and every ``every``,
    whose imitation error falls; the same seeds give the same rows; overlapping seed ranges are refused."""
    import sys

    import results.bc_scaling as bc_scaling
    from results.state_run import load_state_run

    out = tmp_path / "state"
    train(run(out, None, autoencoder="state", steps=25))
    agent, _, env = load_state_run(out)
    try:
        played = bc_scaling.oracle_episodes(agent, env, 2, 8_900_000)
    finally:
        env.close()
    replay = bc_scaling.filled_replay(played)
    steps = sum(len(episode) for episode in played)
    assert replay.size == steps and replay.num_episodes == 2
    assert int(replay.arrays["oracle"].sum()) == steps - 2  # all but the two reset steps
    assert replay.arrays["slots"].shape[1:] == played[0][0]["slots"].shape
    profile = bc_scaling.action_profile(played)
    assert profile["steps"] == steps - 2 and profile["moving_steps_by_index"][0] == 2  # both start by moving
    assert profile["share_still"] > 0  # and then hold on the target
    summaries = []
    for name in ("a", "b"):
        target = tmp_path / f"{name}.json"
        argv = ["--sizes", "1", "2", "--updates", "30", "--every", "15", "--episodes", "1", "--lr", "1e-2"]
        monkeypatch.setattr(sys, "argv", ["bc_scaling", str(out), *argv, "--out", str(target)])
        bc_scaling.main()
        summaries.append(json.loads(target.read_text()))
    rows = summaries[0]["rows"]
    assert [(r["oracle_episodes"], r["updates"]) for r in rows] == [(1, 0), (1, 15), (1, 30), (2, 0), (2, 15), (2, 30)]
    assert rows[0]["bc_loss"] is None and rows[2]["bc_loss"] < rows[1]["bc_loss"]
    assert rows[0]["return"] == rows[3]["return"]  # both sizes start from the same fresh actor
    assert summaries[1]["rows"] == [{**r, "cpu_s": s["cpu_s"]} for r, s in zip(rows, summaries[1]["rows"], strict=True)]
    weighted = tmp_path / "w.json"  # R19's --moving-weight reaches the loss: the same seeds, other updates
    monkeypatch.setattr(sys, "argv", ["bc_scaling", str(out), *argv, "--moving-weight", "10", "--out", str(weighted)])
    bc_scaling.main()
    moved = json.loads(weighted.read_text())
    assert summaries[0]["moving_weight"] == 1.0 and moved["moving_weight"] == 10.0
    assert moved["rows"][0]["return"] == rows[0]["return"] and moved["rows"][1]["bc_loss"] != rows[1]["bc_loss"]
    oracle = tmp_path / "o.json"  # R21's windows: the same seeds and start, other updates
    monkeypatch.setattr(sys, "argv", ["bc_scaling", str(out), *argv, "--windows", "oracle", "--out", str(oracle)])
    bc_scaling.main()
    drawn = json.loads(oracle.read_text())
    assert (drawn["windows"], drawn["draw_weight"], summaries[0]["windows"]) == ("oracle", 1.0, "replay")
    assert drawn["rows"][0]["return"] == rows[0]["return"] and drawn["rows"][1]["bc_loss"] != rows[1]["bc_loss"]
    for bad, message in (
        (["--draw-weight", "0"], "finite and > 0"),
        (["--draw-weight", "3"], "needs --windows oracle"),
    ):
        monkeypatch.setattr(sys, "argv", ["bc_scaling", str(out), *bad, "--out", str(tmp_path / "x.json")])
        with pytest.raises(SystemExit, match=message):
            bc_scaling.main()
    monkeypatch.setattr(sys, "argv", ["bc_scaling", str(out), "--seed", "8900001", "--out", str(tmp_path / "c.json")])
    with pytest.raises(SystemExit, match="overlap"):
        bc_scaling.main()
    assert not bc_scaling.overlap(range(0, 30), range(30, 40)) and bc_scaling.overlap(range(0, 31), range(30, 40))
    monkeypatch.setattr(sys, "argv", ["bc_scaling", str(out), "--seed", "200", "--out", str(tmp_path / "d.json")])
    with pytest.raises(SystemExit, match="evaluation seeds 123-222"):
        bc_scaling.main()


def test_load_state_run_attaches_the_env_and_refuses_runs_on_other_slots(tmp_path, monkeypatch):
    """results/state_run.py: load_state_run (actor_variance, bc_offline, decoy_reward) takes state runs only;
    load_played_run (ending_kinds, handoff_eval) gives a state run an env without frames and a SAVi run one
    with them."""
    import results.state_run as state_run

    out = tmp_path / "state"
    train(run(out, None, autoencoder="state", steps=25))
    agent, config, env = state_run.load_state_run(out)
    try:
        assert config["env"] == ENV and config["step"] == 25 and agent.state_slots is not None
        assert env.spec.id == ENV and env.observation_space.shape == (0,)  # R22: no frames
    finally:
        env.close()
    _, _, played = state_run.load_played_run(out)  # ending_kinds' and handoff_eval's loader
    try:
        assert played.observation_space.shape == (0,)
    finally:
        played.close()
    savi_config = {**config, "learn": {**config["learn"], "autoencoder": "savi"}}
    monkeypatch.setattr(state_run, "load_agent", lambda path: (agent, savi_config))
    with pytest.raises(SystemExit, match="is not a state-slot run"):
        state_run.load_state_run(out)
    _, _, played = state_run.load_played_run(out)  # a SAVi run plays on frames
    try:
        obs, _ = played.reset(seed=0)
        assert obs.shape == played.observation_space.shape == (64, 64, 3) and obs.std() > 0
    finally:
        played.close()


def _a_checkpoint_without_resumes(tmp_path, entry: str, changed: dict, base: dict | None = None) -> None:
    """A state run's checkpoint written before ``entry`` (dotted, e.g. ``loop.scripted_every``) existed
    resumes as its old behaviour, and a resume that sets the entry otherwise is refused as a different
    configuration. ``base``: flags of the old run and of both resumes."""
    from sold_agent.train.loop import OnlineLoop

    section, key = entry.split(".")
    out, base = tmp_path / "old", base or {}
    train(run(out, None, autoencoder="state", steps=25, **base))
    path = out / "checkpoints" / "latest.pt"
    state = {k: v for k, v in load_checkpoint(path).items() if k != "format"}
    state["config"][section].pop(key)
    save_checkpoint(path, state)
    loop = OnlineLoop(run(out, None, autoencoder="state", steps=50, resume=True, **base))
    loop.close()
    assert loop.step == 25
    with pytest.raises(CheckpointError, match=rf"different configuration \(\['{section}'\]\)"):
        OnlineLoop(run(out, None, autoencoder="state", steps=50, resume=True, **base, **changed))


def test_r13_flag_is_checked_and_a_checkpoint_from_before_resumes(tmp_path):
    from sold_agent.train.loop import _legacy_config

    for bad in (1, -1):
        with pytest.raises(ValueError, match="--scripted-every must be 0"):
            train(run(tmp_path / f"bad{bad}", None, autoencoder="state", scripted_every=bad))
    assert _legacy_config({"loop": {"seed_steps": 250}})["loop"]["scripted_every"] == 0
    from sold_agent.config import LoopConfig

    for bad in (1, -2):  # the config itself refuses them too, not only the command line
        with pytest.raises(ValueError, match="scripted_every must be 0"):
            LoopConfig(scripted_every=bad)
    with pytest.raises(ValueError, match="seed_steps must be >= 0"):
        LoopConfig(seed_steps=-1)
    _a_checkpoint_without_resumes(tmp_path, "loop.scripted_every", {"scripted_every": 3})


def test_r14_r15_flags_are_checked_recorded_and_a_checkpoint_from_before_resumes(tmp_path):
    from sold_agent.train.loop import _legacy_config

    with pytest.raises(ValueError, match="--actor-gradient must be one of"):
        train(run(tmp_path / "a", None, autoencoder="state", actor_gradient="backprop"))
    for bad in (-1e-3, float("nan")):
        with pytest.raises(ValueError, match="--entropy-weight must be >= 0"):
            train(run(tmp_path / "b", None, autoencoder="state", entropy_weight=bad))
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    out = tmp_path / "r14"
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="--replay-actor-weight must be >= 0"):
            train(run(tmp_path / "c", None, autoencoder="state", replay_actor_weight=bad))
    assert not (tmp_path / "c").exists()
    flags = {"actor_gradient": "reinforce", "entropy_weight": 3e-3, "replay_actor_weight": 0.5}
    train(run(out, None, autoencoder="state", steps=25, **flags))
    learn = json.loads((out / "config.json").read_text())["learn"]
    assert (learn["actor_gradient"], learn["entropy"], learn["replay_actor_weight"]) == ("reinforce", 3e-3, 0.5)
    legacy = _legacy_config({"learn": {"entropy": 3e-4}})["learn"]
    assert (legacy["actor_gradient"], legacy["replay_actor_weight"]) == ("dynamics", 0.0)
    _a_checkpoint_without_resumes(tmp_path, "learn.actor_gradient", {"actor_gradient": "reinforce"})
    shutil.rmtree(tmp_path / "old")
    _a_checkpoint_without_resumes(tmp_path, "learn.replay_actor_weight", {"replay_actor_weight": 1.0})


def test_r12_flags_are_checked_and_a_checkpoint_from_before_resumes(tmp_path):
    from sold_agent.train.loop import _legacy_config

    with pytest.raises(ValueError, match="--seed-policy must be one of"):
        train(run(tmp_path / "a", None, autoencoder="state", seed_policy="oracle"))
    with pytest.raises(ValueError, match="--seed-steps must be >= 0"):
        train(run(tmp_path / "b", None, autoencoder="state", seed_steps=-1))
    assert _legacy_config({"loop": {"seed_steps": 250}})["loop"]["seed_policy"] == "random"
    assert _legacy_config({"loop": {"seed_policy": "thirds"}})["loop"]["seed_policy"] == "thirds"
    _a_checkpoint_without_resumes(tmp_path, "loop.seed_policy", {"seed_policy": "thirds"})


def test_r20_seed_kinds_by_hand_and_the_decoy_oracle_picks_another_object():
    """R20's kinds: the j-th random seed episode of R12 (index 3j) is a decoy where j % N == N - 1; N = 0 is R12;
    never without R12. DecoyOracle: never the target, and no decoy where the target is alone."""
    import numpy as np

    from sold_agent import envs
    from sold_agent.data.collect import episode_player, seed_episode_kind
    from sold_envs.policies.scripted import MOVE_GAIN

    assert [seed_episode_kind("thirds", k, 2) for k in range(12)] == ["random", "scripted", "mixed", "decoy",
        "scripted", "mixed", "random", "scripted", "mixed", "decoy", "scripted", "mixed"]  # fmt: skip
    assert [seed_episode_kind("thirds", k, 1) for k in (0, 3, 6)] == ["decoy"] * 3
    assert [seed_episode_kind("thirds", k) for k in range(6)] == [seed_episode_kind("thirds", k, 0) for k in range(6)]
    assert {seed_episode_kind("random", k, 1) for k in range(6)} == {"random"}
    with pytest.raises(ValueError, match="decoys must be >= 0"):
        seed_episode_kind("thirds", 0, -1)
    assert episode_player(3, 75, 150, "thirds", 0, 0, 1) == ("seed", "decoy")
    assert episode_player(6, 150, 150, "thirds", 0, 0, 1) == ("actor", None)  # after the seeds: no decoys
    env = envs.make_env("SOLD/ReachDistinct-v0")
    try:
        decoy, rng = envs.DecoyOracle(env), np.random.default_rng(0)
        picked = set()
        for seed in range(8):
            _, info = env.reset(seed=seed)
            assert decoy.reset(info, rng)
            picked.add(decoy.index)
            assert decoy.index != info["target_index"] and decoy.index < info["num_objects"]
            toward = np.asarray(info["object_pos"][decoy.index]) - info["grip_pos"]
            action = decoy(info)  # ReachPolicy's straight move, to the decoy and not to the target
            assert action.shape == (4,) and np.allclose(action[:3], np.clip(MOVE_GAIN * toward, -1, 1), atol=1e-6)
        assert len(picked) > 1
        alone = {**info, "num_objects": 1, "target_index": 0}
        assert not decoy.reset(alone, rng)
        with pytest.raises(RuntimeError, match="found no decoy"):
            decoy(alone)
    finally:
        env.close()


def test_r20_decoy_episodes_end_at_another_sphere_are_never_cloned_and_a_checkpoint_from_before_resumes(tmp_path):
    """R20 (--seed-decoys N): refused without R12 or below 0; recorded; on Reach-Distinct the decoy seed
    episodes (0 and 3 with N = 1) end with the gripper on a sphere that is not the target, none of their steps
    is flagged for R17, the scripted ones are; a checkpoint from before R20 resumes as N = 0."""
    import numpy as np

    from sold_agent import envs
    from sold_agent.train.loop import _legacy_config

    with pytest.raises(ValueError, match=r"--seed-decoys 1: .*needs seed_policy 'thirds'"):
        train(run(tmp_path / "bad", None, autoencoder="state", seed_decoys=1))
    with pytest.raises(ValueError, match=r"--seed-decoys -1: seed_decoys must be >= 0"):
        train(run(tmp_path / "bad", None, autoencoder="state", seed_policy="thirds", seed_decoys=-1))
    assert not (tmp_path / "bad").exists()
    assert _legacy_config({"loop": {"seed_steps": 250}})["loop"]["seed_decoys"] == 0
    distinct = "SOLD/ReachDistinct-v0"
    flags = {"seed_policy": "thirds", "seed_steps": 150, "oracle_bc_weight": 1.0}
    out = tmp_path / "r20"
    train(run(out, None, env=distinct, autoencoder="state", steps=150, seed_decoys=1, **flags))
    assert json.loads((out / "config.json").read_text())["loop"]["seed_decoys"] == 1
    arrays = torch.load(out / "checkpoints" / "latest.pt", weights_only=True)["replay"]["arrays"]
    actions, flagged = np.asarray(arrays["action"]), np.asarray(arrays["oracle"])
    assert flagged.reshape(6, 26).sum(1).tolist() == [0, 25, 0, 0, 25, 0]  # decoy, scripted, mixed, twice
    env = envs.make_env(distinct)
    try:
        for e in range(6):
            _, info = env.reset(seed=0 if e == 0 else None)
            for j in range(25):
                _, _, _, _, info = env.step(actions[26 * e + 1 + j])
            if e in (0, 3):
                gaps = np.linalg.norm(np.asarray(info["object_pos"]) - info["grip_pos"], axis=-1)
                target = int(info["target_index"])
                assert gaps[target] > 0.05 and np.delete(gaps[: int(info["num_objects"])], target).min() < 0.01
    finally:
        env.close()
    from results.episode_kinds import summary

    kinds = {row["kind"]: row["n"] for row in summary(out, per=6)}
    assert kinds == {"seed decoy": 2, "seed scripted": 2, "seed mixed": 2}
    _a_checkpoint_without_resumes(tmp_path, "loop.seed_decoys", {"seed_decoys": 1}, {"seed_policy": "thirds"})


def test_decoy_reward_and_reward_offline_play_the_target_and_each_decoy_and_refuse_eval_seeds(tmp_path, monkeypatch):
    """results/decoy_reward.py on a tiny Reach-Distinct state run: per scene one episode to the target and
    one to each other sphere; the true reward near the target is the on-target peak and near a decoy is not;
    seeds that overlap 123-222 are refused."""
    import sys

    import results.decoy_reward as decoy_reward

    out = tmp_path / "state"
    flags = {"seed_policy": "thirds", "seed_steps": 75, "oracle_bc_weight": 1.0}  # R17's flags: reward_offline
    train(run(out, None, env="SOLD/ReachDistinct-v0", autoencoder="state", steps=100, **flags))
    target = tmp_path / "decoy.json"
    monkeypatch.setattr(sys, "argv", ["decoy_reward", str(out), "--episodes", "2", "--out", str(target)])
    decoy_reward.main()
    result = json.loads(target.read_text())
    assert result["target"]["episodes"] == 2 and result["decoy"]["episodes"] >= 4  # 3-5 spheres per scene
    near_target, near_decoy = result["target"]["by_distance_cm"][0], result["decoy"]["by_distance_cm"][0]
    assert near_target["from_cm"] == near_decoy["from_cm"] == 0.0
    assert near_target["true"] > 1.5 and near_decoy["true"] < 0.5  # exp(-20 d) per simulator step, 2 per step
    assert result["predicted_within_3cm"]["target"] == pytest.approx(near_target["predicted"], rel=1e-6)
    monkeypatch.setattr(sys, "argv", ["decoy_reward", str(out), "--seed", "200", "--episodes", "2"])
    with pytest.raises(SystemExit, match="evaluation seeds"):
        decoy_reward.main()
    # results/reward_offline.py: the reward model alone, trained on the run's replay, scored on the same scenes
    import results.reward_offline as reward_offline

    rows = {}
    for fresh in (False, True):
        path = tmp_path / f"ro{fresh}.json"
        argv = [str(out), "--updates", "4", "--every", "2", "--scenes", "1", "--out", str(path)]
        monkeypatch.setattr(sys, "argv", ["reward_offline", *argv, *(["--fresh"] if fresh else [])])
        reward_offline.main()
        rows[fresh] = json.loads(path.read_text())["rows"]
        assert [r["updates"] for r in rows[fresh]] == [0, 2, 4] and rows[fresh][0]["reward_loss"] is None
        assert rows[fresh][1]["reward_loss"] > 0 and rows[fresh][2]["near_target"] != rows[fresh][0]["near_target"]
        assert rows[fresh][0]["scenes_target_above_every_decoy"] in (0.0, 1.0)  # one scene
    assert rows[True][0]["near_target"] != rows[False][0]["near_target"]  # --fresh starts from another model
    monkeypatch.setattr(sys, "argv", ["reward_offline", str(out), "--seed-scenes", "100", "--scenes", "30"])
    with pytest.raises(SystemExit, match="evaluation seeds"):
        reward_offline.main()
