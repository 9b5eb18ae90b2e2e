"""Pre-training: learning on a fixed batch, exact resume, and checkpoints that are refused or reported."""

from __future__ import annotations

import json

import pytest
import torch

from sold_agent.config import preset
from sold_agent.data.offline import EpisodeDataset, to_float_images
from sold_agent.logging.metrics_log import read_metrics
from sold_agent.train.checkpoint import CheckpointError, check_compatible, load_checkpoint
from sold_agent.train.pretrain import PretrainRun, load_savi, pretrain, train_step
from sold_agent.train.schedule import lr_at
from sold_agent.world_model.savi.model import SAVi


def debug_run(data, out, **changes) -> PretrainRun:
    settings = {
        "steps": 6,
        "preset": "debug",
        "device": "cpu",
        "tensorboard": False,
        "checkpoint_every": 2,
        "eval_every": 3,
        "image_every": 3,
        "log_every": 2,
        "val_episodes": 2,
        "progress": False,
    }
    return PretrainRun(data=data, out=out, **{**settings, **changes})


def assert_same_state(a: dict, b: dict) -> None:
    """Two pre-training checkpoint states at the same step with equal weights, Adam state and data RNG."""
    assert a["step"] == b["step"]
    for name, tensor in a["model"].items():
        assert torch.equal(tensor, b["model"][name]), name
    for key, value in a["optimizer"]["state"].items():
        for field, tensor in value.items():
            assert torch.equal(torch.as_tensor(tensor), torch.as_tensor(b["optimizer"]["state"][key][field]))
    assert torch.equal(a["rng"]["generator"], b["rng"]["generator"])


def test_overfitting_a_fixed_batch_drops_the_loss_by_80_percent_within_300_steps(tiny_data):
    torch.manual_seed(0)
    chosen = preset("debug")
    images = to_float_images(EpisodeDataset.load(tiny_data, "train").sample(2, 2, torch.Generator().manual_seed(0)))
    model = SAVi(chosen.savi)
    optimizer = torch.optim.Adam(model.parameters(), lr=chosen.pretrain.lr)
    first = None
    for step in range(300):
        for group in optimizer.param_groups:
            group["lr"] = lr_at(step, chosen.pretrain.lr, chosen.pretrain.warmup_steps, chosen.pretrain.schedule_steps)
        loss, _, _ = train_step(model, optimizer, images, chosen.pretrain.grad_clip)
        first = loss if first is None else first
        if loss <= 0.2 * first:
            break
    assert loss <= 0.2 * first, f"loss {first:.4f} -> {loss:.4f} after 300 steps"


def test_a_run_writes_metrics_grids_and_checkpoints(tiny_data, tmp_path):
    out = tmp_path / "run"
    result = pretrain(debug_run(tiny_data, out))
    per_frame = {f"val/fg_ari_frame_{k:02d}" for k in (1, 2, 3)}  # S2: the debug window is 3 frames
    counters = {"cpu/core_hours", "cpu/train_core_hours", "data/frames_seen"}  # logged with every evaluation
    assert set(result) == {"val/reconstruction_loss", "val/fg_ari", "val/fg_ari_with_robot"} | per_frame | counters
    assert -1.0 <= result["val/fg_ari"] <= 1.0  # ARI can be slightly negative early on
    records = read_metrics(out)
    assert [r["step"] for r in records if "val/fg_ari" in r] == [3, 6]
    assert [r["step"] for r in records if "train/reconstruction_loss" in r] == [2, 4, 6]
    config = json.loads((out / "config.json").read_text())
    assert config["preset"] == "debug" and config["env_id"] == "SOLD/ReachSpecific-v0" and "hardware" in config
    assert (out / "images" / "step_0000003.png").exists() and (out / "images" / "latest.png").exists()
    state = load_checkpoint(out / "checkpoints" / "latest.pt")
    assert state["step"] == 6 and (out / "checkpoints" / "best.pt").exists()
    model, _ = load_savi(out / "checkpoints" / "latest.pt")
    assert model.config == preset("debug").savi
    for name, tensor in model.state_dict().items():
        assert torch.equal(tensor, state["model"][name]), name


def test_resume_after_an_interruption_is_bit_identical(tiny_data, tmp_path, monkeypatch):
    straight = tmp_path / "straight"
    pretrain(debug_run(tiny_data, straight))
    interrupted = tmp_path / "interrupted"
    calls = {"n": 0}
    real_sample = EpisodeDataset.sample

    def sample_then_die(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 4:  # step 4 never happens; the last checkpoint is step 2
            raise KeyboardInterrupt
        return real_sample(self, *args, **kwargs)

    monkeypatch.setattr(EpisodeDataset, "sample", sample_then_die)
    with pytest.raises(KeyboardInterrupt):
        pretrain(debug_run(tiny_data, interrupted))
    monkeypatch.setattr(EpisodeDataset, "sample", real_sample)
    assert load_checkpoint(interrupted / "checkpoints" / "latest.pt")["step"] == 2
    pretrain(debug_run(tiny_data, interrupted, resume=True))
    a = load_checkpoint(straight / "checkpoints" / "latest.pt")
    b = load_checkpoint(interrupted / "checkpoints" / "latest.pt")
    assert a["step"] == 6
    assert_same_state(a, b)
    # what the interrupted segment logged after its checkpoint is logged once, by the resumed one
    assert [r["step"] for r in read_metrics(interrupted)] == [r["step"] for r in read_metrics(straight)]


def test_checkpoints_of_another_preset_or_image_size_are_refused(tiny_data, tmp_path):
    out = tmp_path / "run"
    pretrain(debug_run(tiny_data, out, steps=2))
    with pytest.raises(CheckpointError, match=r"preset 'debug'.*this run: 'small'"):
        pretrain(debug_run(tiny_data, out, steps=4, resume=True, preset="small"))
    with pytest.raises(CheckpointError, match=r"pretrain.batch_size 4 .*this run: 3"):
        pretrain(debug_run(tiny_data, out, steps=4, resume=True, batch_size=3))
    state = load_checkpoint(out / "checkpoints" / "latest.pt")
    other = {**state["config"], "savi.image_size": 32}
    with pytest.raises(CheckpointError, match=r"savi.image_size 64 .*this run: 32"):
        check_compatible(state, "pretrain", "debug", other, out / "checkpoints" / "latest.pt")


def test_corrupt_or_truncated_checkpoints_are_reported_and_kept(tiny_data, tmp_path):
    out = tmp_path / "run"
    pretrain(debug_run(tiny_data, out, steps=2))
    latest = out / "checkpoints" / "latest.pt"
    whole = latest.read_bytes()
    for damaged in (whole[: len(whole) // 2], b"\x00" * 64):
        latest.write_bytes(damaged)
        with pytest.raises(CheckpointError, match="corrupt or truncated"):
            pretrain(debug_run(tiny_data, out, steps=4, resume=True))
        assert latest.read_bytes() == damaged  # reported, never overwritten


def test_an_existing_run_is_never_overwritten(tiny_data, tmp_path):
    out = tmp_path / "run"
    pretrain(debug_run(tiny_data, out, steps=2))
    before = (out / "checkpoints" / "latest.pt").read_bytes()
    with pytest.raises(FileExistsError, match="--resume"):
        pretrain(debug_run(tiny_data, out, steps=2))
    assert (out / "checkpoints" / "latest.pt").read_bytes() == before
    with pytest.raises(CheckpointError, match=r"no checkpoints/latest.pt"):
        pretrain(debug_run(tiny_data, tmp_path / "fresh", resume=True))


def test_the_data_must_match_the_preset_image_size(tmp_path):
    from sold_agent.data.collect import collect

    data = tmp_path / "data32"
    collect(
        "SOLD/ReachSpecific-v0", 2, data, val_episodes=1, episode_steps=3, env_kwargs={"image_size": 32}, progress=False
    )
    with pytest.raises(ValueError, match=r"32×32 frames.*expects 64×64"):
        pretrain(debug_run(data, tmp_path / "run"))


@pytest.mark.parametrize("mask_weight", [0.0, 0.5])
def test_micro_batches_give_the_same_step(mask_weight):
    torch.manual_seed(0)
    chosen = preset("debug")
    images = torch.rand(4, 2, 3, 64, 64)
    segmentation = torch.randint(0, 4, (4, 2, 64, 64), dtype=torch.uint8)  # debug SAVi: 3 slots, ids 0-3
    states = []
    for micro in (0, 1, 3):
        torch.manual_seed(1)
        model = SAVi(chosen.savi)
        optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
        loss, norm, mask = train_step(model, optimizer, images, 0.05, micro, segmentation, mask_weight)
        states.append((loss, norm, mask, [p.grad.clone() for p in model.parameters()]))  # the clipped gradient
    assert (states[0][2] > 0) == (mask_weight > 0)
    for loss, norm, mask, params in states[1:]:
        # S5's loss is a mean over sequences: micro-batches weighted by their share give the same step
        assert loss == pytest.approx(states[0][0], rel=1e-6) and mask == pytest.approx(states[0][2], rel=1e-6)
        assert norm == pytest.approx(states[0][1], rel=1e-4)
        for a, b in zip(params, states[0][3], strict=True):
            assert torch.allclose(a, b, atol=1e-7, rtol=1e-4)


def test_the_window_curriculum_and_its_checks():
    from sold_agent.config import PretrainConfig

    small = preset("small").pretrain
    assert [small.window_at(s) for s in (0, 999, 1_000, 1_599, 1_600, 9_999)] == [
        (2, 16),
        (2, 16),
        (4, 8),
        (4, 8),
        (8, 4),
        (8, 4),
    ]
    assert small.seq_len == 8 and small.eval_seq_len == 18  # S2: scored on the agent's 18-frame window
    paper = preset("paper").pretrain
    assert paper.window_at(123) == (8, 64) and paper.eval_seq_len == 8  # no curriculum: the paper's recipe
    with pytest.raises(ValueError, match="ends at 4 frames but seq_len is 8"):
        PretrainConfig(seq_len=8, curriculum=((0, 2, 4), (10, 4, 4)))
    with pytest.raises(ValueError, match="increasing start steps"):
        PretrainConfig(seq_len=8, curriculum=((10, 2, 4), (5, 8, 4)))
    run = PretrainRun(data=".", out=".", steps=1, preset="small", seq_len=4)
    assert run.configs()[1].curriculum == () and run.configs()[1].window_at(0) == (4, 16)  # explicit window wins


def test_fg_ari_is_reported_per_frame_over_the_validation_window(tiny_data):
    from sold_agent import envs
    from sold_agent.metrics import fg_ari, nanmean
    from sold_agent.train.pretrain import evaluate

    torch.manual_seed(0)
    model = SAVi(preset("debug").savi).eval()
    frames, segmentation = EpisodeDataset.load(tiny_data, "val").first_windows(2, 9)
    scores = evaluate(model, frames, segmentation, 2, torch.device("cpu"))
    with torch.no_grad():
        masks = model(to_float_images(frames)).decoded.masks  # (E, T, N, 1, H, W), slots from frame 1 on
    for k in range(9):  # frame k+1 of every episode, scored on its own
        direct = nanmean(fg_ari(segmentation[:, k], masks[:, k], envs.background_ids()))
        assert scores[f"val/fg_ari_frame_{k + 1:02d}"] == pytest.approx(direct, abs=1e-9), k
    assert "val/fg_ari_frames_10_18" not in scores  # only windows of 10 frames or more have it


def test_curricula_that_cannot_run_are_refused():
    from sold_agent.config import PretrainConfig

    with pytest.raises(ValueError, match="at or after the end of the schedule"):
        PretrainConfig(seq_len=8, warmup_steps=10, schedule_steps=1_000, curriculum=((0, 2, 4), (1_000, 8, 4)))
    with pytest.raises(ValueError, match="longer than seq_len"):
        PretrainConfig(seq_len=8, curriculum=((0, 16, 4), (10, 8, 4)))


def with_curriculum(name):
    """The debug preset with a two-stage window curriculum (2 frames × 4, then 3 frames × 2 from step 3)."""
    import dataclasses

    chosen = preset(name)
    curriculum = ((0, 2, 4), (3, 3, 2))
    return dataclasses.replace(chosen, pretrain=dataclasses.replace(chosen.pretrain, curriculum=curriculum))


def test_the_cnn_autoencoder_pretrains_with_savis_recipe_and_learns(tiny_data, tmp_path, monkeypatch):
    """`pretrain --autoencoder cnn` (agent.md §13.2, last bullet): SAVi's windows, curriculum, schedule and
    cadence; reconstruction loss instead of FG-ARI; a checkpoint that names its autoencoder."""
    from sold_agent.train import pretrain as pretrain_module
    from sold_agent.train.pretrain_target import autoencoder_of
    from sold_agent.train.pretrained import load_pretrained

    monkeypatch.setattr(pretrain_module, "preset", with_curriculum)
    drawn = {"savi": [], "cnn": []}
    real_sample = EpisodeDataset.sample
    for name in drawn:

        def recording(self, batch, seq_len, generator, name=name):
            windows = real_sample(self, batch, seq_len, generator)
            drawn[name].append(windows)
            return windows

        monkeypatch.setattr(EpisodeDataset, "sample", recording)
        run = debug_run(tiny_data, tmp_path / name, autoencoder=name, log_every=1, checkpoint_every=6)
        result = pretrain(run)
    assert [w.shape[:2] for w in drawn["cnn"]] == [(4, 2)] * 3 + [(2, 3)] * 3  # the curriculum
    assert all(torch.equal(a, b) for a, b in zip(drawn["savi"], drawn["cnn"], strict=True))  # the same windows
    counters = {"cpu/core_hours", "cpu/train_core_hours", "data/frames_seen"}
    assert set(result) == {"val/reconstruction_loss"} | counters  # one latent per frame: no masks, no FG-ARI
    savi_log, cnn_log = read_metrics(tmp_path / "savi"), read_metrics(tmp_path / "cnn")
    keys = ("step", "train/lr", "train/seq_len")
    assert [[r.get(k) for k in keys] for r in cnn_log] == [[r.get(k) for k in keys] for r in savi_log]
    assert [r["step"] for r in cnn_log if "val/reconstruction_loss" in r] == [3, 6]
    losses = [r["train/reconstruction_loss"] for r in cnn_log if "train/reconstruction_loss" in r]
    assert losses[-1] < 0.8 * losses[0], losses  # it learns within six steps
    config = json.loads((tmp_path / "cnn" / "config.json").read_text())
    assert config["autoencoder"] == "cnn" and config["cnn"]["latent"] == 512 and "savi" not in config
    assert (tmp_path / "cnn" / "images" / "step_0000006.png").exists()
    state = load_checkpoint(tmp_path / "cnn" / "checkpoints" / "latest.pt")
    assert (
        state["step"] == 6
        and autoencoder_of(state) == "cnn"
        and (tmp_path / "cnn" / "checkpoints" / "best.pt").exists()
    )
    assert state["extra"]["data"] == {
        "env_id": "SOLD/ReachSpecific-v0",
        "env_kwargs": {},
        "episode_steps": 8,
        "train_episodes": 6,
        "seed": 3,  # what the slot probe checks its seeds against
        "shard_size": 4,
        "episodes": {"train": 6, "val": 2},
        "policy": "random",
    }
    model, _ = load_pretrained(tmp_path / "cnn" / "checkpoints" / "latest.pt", "cnn")
    for name, tensor in model.state_dict().items():  # BatchNorm running statistics included
        assert torch.equal(tensor, state["model"][name]), name
    with pytest.raises(CheckpointError, match=r"holds a pre-trained SAVi.*--autoencoder cnn"):
        load_pretrained(tmp_path / "savi" / "checkpoints" / "latest.pt", "cnn")
    with pytest.raises(CheckpointError, match=r"holds a pre-trained CNN autoencoder.*--savi PATH"):
        load_savi(tmp_path / "cnn" / "checkpoints" / "latest.pt")


def test_a_cnn_pretraining_resumes_and_is_refused_as_savi(tiny_data, tmp_path):
    out = tmp_path / "cnn"
    pretrain(debug_run(tiny_data, out, autoencoder="cnn", steps=2))
    with pytest.raises(CheckpointError, match=r"pre-trains the CNN autoencoder.*resume it with --autoencoder cnn"):
        pretrain(debug_run(tiny_data, out, steps=3, resume=True))
    pretrain(debug_run(tiny_data, out, autoencoder="cnn", steps=3, resume=True))
    assert load_checkpoint(out / "checkpoints" / "latest.pt")["step"] == 3
    with pytest.raises(ValueError, match="SAVi options"):
        pretrain(debug_run(tiny_data, tmp_path / "micro", autoencoder="cnn", micro_batch=2))


def test_num_slots_sets_savis_slot_count_and_is_checked(tiny_data, tmp_path):
    """S6: --num-slots replaces the preset's slot count in the model, its checkpoint and its config."""
    assert debug_run(tiny_data, tmp_path / "a").configs()[0].num_slots == preset("debug").savi.num_slots
    pretrain(debug_run(tiny_data, tmp_path / "b", steps=2, num_slots=5))
    model, state = load_savi(tmp_path / "b" / "checkpoints" / "latest.pt")
    assert state["config"]["savi.num_slots"] == 5 and model.config.num_slots == 5
    with pytest.raises(ValueError, match="--num-slots"):
        debug_run(tiny_data, tmp_path / "c", num_slots=0).configs()
    with pytest.raises(ValueError, match="--num-slots"):
        debug_run(tiny_data, tmp_path / "d", num_slots=4, autoencoder="cnn").target()
