"""``sold-agent pretrain``: autoencoder pre-training on collected random episodes (agent.md §13.2), of SAVi
(``--autoencoder savi``, the default) or of the w/o-OCE CNN autoencoder (``--autoencoder cnn``: "the same
pipeline pretrains the CNN autoencoder of §3"). One loop for both: the model-specific parts (build, scoring,
grid, checkpoint fields) sit behind ``PretrainTarget`` (``pretrain_target.py``).

Run directory::

    config.json              resolved preset + overrides, data, seed, device, hardware
    metrics.jsonl            train/* every log_every steps, val/* at every evaluation (FG-ARI: SAVi only)
    tensorboard/             the same scalars and the reconstruction grids (optional)
    images/step_<N>.png      reconstruction grid of one validation sequence (and images/latest.png)
                             (SAVi: input, reconstruction, masks, one row per slot; CNN: input, reconstruction)
    checkpoints/latest.pt    model, optimiser, step, every RNG state; written atomically
    checkpoints/best.pt      the lowest validation reconstruction loss so far
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import random
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from sold_agent.config import PresetName, PretrainConfig, SAViConfig, preset, resolve_device, to_dict
from sold_agent.data.episodes import DatasetError
from sold_agent.data.offline import EpisodeDataset, to_float_images
from sold_agent.logging.images import save_png
from sold_agent.logging.metrics_log import MetricsLog, cut_metrics
from sold_agent.train.checkpoint import (
    LEGACY_DEFAULTS,
    CheckpointError,
    check_compatible,
    checkpoint_exists,
    load_checkpoint,
    restore_rng,
    rng_state,
    save_checkpoint,
)
from sold_agent.train.foreground import background_frame, foreground_weights, weighted_mse
from sold_agent.train.pretrain_savi import RUNTIME_ONLY, evaluate, grid_image, savi_from_state
from sold_agent.train.pretrain_target import LABELS, Pretrainable, PretrainTarget, autoencoder_of
from sold_agent.train.pretrained import load_savi, target_for
from sold_agent.train.schedule import lr_at
from sold_agent.world_model.savi.supervision import check_slots, mask_cross_entropy

# the SAVi helpers keep their old home too (results/savi_pretrain/score.py, benchmarks/savi_step.py)
__all__ = [
    "RUNTIME_ONLY",
    "PretrainRun",
    "evaluate",
    "grid_image",
    "hardware",
    "load_savi",
    "pretrain",
    "savi_from_state",
    "train_step",
]


@dataclass
class PretrainRun:
    """Pre-train an autoencoder (SAVi, or the w/o-OCE CNN) on collected episodes. Flags left at None keep the
    preset's value."""

    data: Path
    """dataset folder written by `sold-agent collect`"""
    out: Path
    """run directory (must be new or empty, unless --resume)"""
    steps: int
    """gradient steps to reach (the cosine schedule runs over --schedule-steps)"""
    preset: PresetName = "paper"
    autoencoder: Pretrainable = "savi"
    """'savi' (SOLD); 'cnn': the w/o-OCE ablation's CNN autoencoder (A8), with the same data, curriculum,
    batch, optimiser, schedule, clip and cadence, scored by reconstruction loss (no masks, so no FG-ARI);
    `sold-agent train --autoencoder cnn --cnn PATH` loads it"""
    seed: int = 0
    device: str = "auto"
    """auto (CUDA when present), cpu, cuda or cuda:N"""
    resume: bool = False
    """continue OUT from checkpoints/latest.pt: model, optimiser, schedule, RNG and step"""
    tensorboard: bool = True
    batch_size: int | None = None
    seq_len: int | None = None
    lr: float | None = None
    warmup_steps: int | None = None
    schedule_steps: int | None = None
    eval_every: int | None = None
    image_every: int | None = None
    checkpoint_every: int | None = None
    log_every: int | None = None
    schedule: Literal["cosine", "constant", "decay"] | None = None
    """after the warm-up: 'cosine' to 0 at --schedule-steps (the presets), 'constant' (a run that goes on), or
    'decay' (S8): constant up to --decay-start, then cosine to 0 at --schedule-steps"""
    decay_start: int | None = None
    """S8: the step where the 'decay' schedule leaves the constant rate"""
    branch_from: Path | None = None
    """S8: start this new run from another run's pre-training checkpoint (weights, optimiser, RNG, step, CPU and
    frame counts, and its metrics up to that step), with a schedule that may differ from the checkpoint's only
    after its step (a decay tail); everything else must match"""
    batch_tail: tuple[int, int] | None = None
    """S9: from step S on, B sequences per step (`--batch-tail S B`; the window's frames unchanged): a last
    curriculum stage appended to the preset's, so that a branch (--branch-from at step <= S) or a new run
    can take a larger batch where its slots have separated"""
    slot_gradient: Literal["full", "last", "straight_through"] | None = None
    """S4: gradients through every slot-attention iteration ('full', the presets), the last only ('last',
    implicit differentiation), or the last with a straight-through path to its initial slots (BO-QSA)"""
    decoder_kernel: int | None = None
    """SAVi decoder kernel size (the preset's: 5); 3 makes the decoder, most of a step, ~2.5x cheaper"""
    num_slots: int | None = None
    """S6: SAVi's slot count (the presets': 7; the paper: 2-10 by task); `sold-agent train --num-slots` must
    match it to load the checkpoint"""
    probe_episodes: int = 0
    """score the slot probe (`sold-agent probe`) at evaluations on this many probe episodes (0: off; the
    probe's own seeds, collected once into --probe-data)"""
    probe_every: int | None = None
    """probe at every k-th step (a multiple of --eval-every; default: every evaluation)"""
    probe_data: Path = Path("data/probe")
    probe_mask_stride: int = 2
    """decode the held-out probe episodes' masks at every k-th frame (FG-ARI, best-slot share and purity)"""
    probe_fit_steps: int = 1500
    """gradient steps of each probe fit"""
    val_episodes: int | None = None
    decode_chunk: int | None = None
    micro_batch: int = 0
    """process the batch this many sequences at a time, summing gradients (same step, less memory; SAVi
    only: the CNN's BatchNorm would see each part on its own)"""
    mask_supervision: float | None = None
    """S5, privileged (off in every preset): weight of a cross-entropy tying SAVi's masks to the ground-truth
    segmentation (needs data collected with --segmentation); a diagnostic of what good slots give the agent"""
    foreground_weight: float | None = None
    """S7 (ours, unsupervised; off in every preset): weigh each pixel's reconstruction error by 1 + this where
    the pixel differs from the data's median frame (the static background) by --foreground-tau or more; SAVi
    only"""
    foreground_tau: float | None = None
    """S7: RGB distance (in [0, 1] units) from the background at which a pixel gets the full weight (0.1)"""
    max_minutes: float | None = None
    """stop (with a final evaluation, grid and checkpoint) once this much wall time has passed"""
    max_train_core_hours: float | None = None
    """stop likewise once the run's training CPU time (process CPU of all its segments, evaluations and probes
    left out) reaches this many core-hours: levers are compared at equal CPU, whatever shares the machine"""
    progress: bool | None = None
    """tqdm bar: None = only on a terminal"""

    def configs(self) -> tuple[SAViConfig, PretrainConfig]:
        chosen = preset(self.preset)
        savi = chosen.savi
        if self.num_slots is not None and self.num_slots < 1:
            raise ValueError(f"--num-slots must be >= 1, got {self.num_slots}")
        for name in ("decode_chunk", "slot_gradient", "decoder_kernel", "num_slots"):
            if getattr(self, name) is not None:
                savi = dataclasses.replace(savi, **{name: getattr(self, name)})
        names = [f.name for f in dataclasses.fields(PretrainConfig)]
        overrides = {n: getattr(self, n) for n in names if getattr(self, n, None) is not None}
        if "seq_len" in overrides or "batch_size" in overrides:  # an explicit window replaces the curriculum
            overrides["curriculum"] = ()
        train = dataclasses.replace(chosen.pretrain, **overrides)
        if self.batch_tail is not None:
            train = with_batch_tail(train, *self.batch_tail)
        return savi, train

    def target(self) -> PretrainTarget:
        """The autoencoder being pre-trained, at the preset's sizes."""
        savi_only = ("decode_chunk", "slot_gradient", "decoder_kernel", "num_slots")
        if self.autoencoder == "cnn" and (any(getattr(self, n) is not None for n in savi_only) or self.micro_batch):
            raise ValueError(
                "--decode-chunk, --slot-gradient, --decoder-kernel, --num-slots and --micro-batch are SAVi options; "
                "the CNN autoencoder has none of them"
            )
        if self.autoencoder == "cnn" and self.probe_episodes:
            raise ValueError("--probe-episodes probes SAVi's slots; the CNN autoencoder has none")
        return target_for(self.autoencoder, self.configs()[0])


def with_batch_tail(train: PretrainConfig, start: int, batch: int) -> PretrainConfig:
    """S9: ``train`` with a last curriculum stage (start, seq_len, batch): from step ``start`` on, ``batch``
    sequences of the last stage's frames per step. Without a curriculum the run's window before ``start``
    is batch_size × seq_len throughout, as without S9."""
    stages = train.curriculum or ((0, train.seq_len, train.batch_size),)
    if batch < 1:
        raise ValueError(f"--batch-tail needs a batch of at least 1 sequence, got {batch}")
    if start <= int(stages[-1][0]):
        raise ValueError(
            f"--batch-tail starts at step {start}, not after the curriculum's last stage (step {stages[-1][0]})"
        )
    return dataclasses.replace(train, curriculum=(*map(tuple, stages), (start, train.seq_len, batch)))


def _model_config(target: PretrainTarget, train: PretrainConfig) -> dict[str, Any]:
    flat = {**target.model_config(), **{f"pretrain.{k}": v for k, v in to_dict(train).items()}}
    return json.loads(json.dumps(flat))  # tuples -> lists, as they come back from a checkpoint


def data_record(train_set: EpisodeDataset) -> dict[str, Any]:
    """What the model learnt from, kept in the checkpoint: train runs derive pretrain_env_steps from it, the
    probe checks that its seeds are not the pre-training data's, and a branch that it is the source's."""
    manifest = train_set.manifest
    return {
        "env_id": manifest.env_id,
        "env_kwargs": manifest.env_kwargs,
        "episode_steps": manifest.episode_steps,
        "train_episodes": len(train_set),
        "seed": manifest.seed,
        "shard_size": manifest.shard_size,
        "episodes": dict(manifest.episodes),
        "policy": manifest.policy,
    }


# the entries of data_record a resumed or branched run's data must share with its checkpoint's (env, seed,
# episode counts)
BRANCH_DATA = ("env_id", "seed", "episodes")
# S8: what a branch (--branch-from) may set apart from its checkpoint's config: the schedule after its step
# (check_branch_schedule) and, S9, the windows after its step (check_branch_windows)
BRANCHABLE = ("pretrain.schedule", "pretrain.schedule_steps", "pretrain.decay_start", "pretrain.curriculum")


def branch_config(state: dict[str, Any], config: dict[str, Any]) -> dict[str, Any]:
    """``config`` with the schedule entries (BRANCHABLE) taken from the checkpoint ``state``: what a branch
    must match, checked by ``check_compatible``; its schedule is checked by ``check_branch_schedule``."""
    saved = state.get("config", {})
    return {**config, **{key: saved.get(key, LEGACY_DEFAULTS.get(key)) for key in BRANCHABLE}}


def _setting(flat: dict[str, Any], key: str) -> Any:
    """A pre-training setting of a flat checkpoint config, or its value before it was recorded."""
    return flat.get(f"pretrain.{key}", LEGACY_DEFAULTS.get(f"pretrain.{key}"))


def check_branch_schedule(state: dict[str, Any], config: dict[str, Any], source: Path) -> None:
    """Refuse a branch whose schedule gives another learning rate than the checkpoint's at a step before the
    checkpoint's: the branch must continue the same run, only its tail may differ."""
    saved = state.get("config", {})

    def rate(flat: dict[str, Any], step: int) -> float:
        get = lambda key: _setting(flat, key)  # noqa: E731
        return lr_at(step, get("lr"), get("warmup_steps"), get("schedule_steps"), get("schedule"), get("decay_start"))

    for step in range(int(state["step"])):
        if rate(saved, step) != rate(config, step):
            raise CheckpointError(
                f"--branch-from {source}: this run's learning rate differs from the checkpoint's at step {step}, "
                f"before its step {state['step']}; a branch may change the schedule only after the checkpoint"
                + (
                    f" (e.g. --schedule decay --decay-start {state['step']} or later)"
                    if saved.get("pretrain.schedule", LEGACY_DEFAULTS["pretrain.schedule"]) in ("constant", "decay")
                    else ""  # a cosine source's rates fit no decay tail
                )
            )


def check_branch_windows(state: dict[str, Any], config: dict[str, Any], source: Path) -> None:
    """Refuse a branch whose curriculum gives another window (frames, batch) than the checkpoint's at a step
    before the checkpoint's (S9): only stages from its step on may differ."""
    step = int(state["step"])

    def stages(flat: dict[str, Any]) -> list[tuple[int, int, int]]:
        listed = _setting(flat, "curriculum") or [(0, _setting(flat, "seq_len"), _setting(flat, "batch_size"))]
        return [tuple(int(v) for v in stage) for stage in listed if int(stage[0]) < step]

    before, here = stages(state.get("config", {})), stages(config)
    if before != here:
        raise CheckpointError(
            f"--branch-from {source}: this run's curriculum {here} differs from the checkpoint's {before} before "
            f"its step {step}; a branch may add stages only from that step on (e.g. --batch-tail {step} B)"
        )


def hardware() -> dict[str, Any]:
    """What produced a result: CPU, threads, GPU (results are always labelled with it)."""
    info = {
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
        "torch": torch.__version__,
        "python": platform.python_version(),
    }
    if torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(0)
    return info


def _prepare_run_dir(run: PretrainRun) -> Path:
    out = Path(run.out)
    latest = out / "checkpoints" / "latest.pt"
    if run.resume:
        if not checkpoint_exists(latest):
            raise CheckpointError(f"--resume: {out} has no checkpoints/latest.pt to continue from")
    elif out.exists() and any(out.iterdir()):
        hint = "pass --resume to continue it" if checkpoint_exists(latest) else "choose a new --out"
        raise FileExistsError(f"{out} is not empty; {hint} (nothing is overwritten)")
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    return out


def train_step(
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    images: torch.Tensor,
    grad_clip: float,
    micro_batch: int = 0,
    segmentation: torch.Tensor | None = None,
    mask_weight: float = 0.0,
    foreground: tuple[torch.Tensor, float, float] | None = None,
) -> tuple[float, float, float]:
    """One gradient step of an autoencoder (SAVi or CNN) on images (B, T, 3, H, W): MSE, global-norm
    clipping, Adam. -> (reconstruction loss, grad norm, mask loss).

    With ``segmentation`` (B, T, H, W) and ``mask_weight`` > 0 (S5, privileged; SAVi only) the objective adds
    ``mask_weight`` × the masks' cross-entropy to the ground truth (``mask_cross_entropy``); the mask loss
    returned is 0 without it.

    With ``micro_batch`` > 0 the batch is processed that many sequences at a time and the gradients are
    summed, each part's mean loss weighted by its share of the batch: the same loss and gradient as one
    pass (up to float rounding), with the memory of one micro-batch (decision A9). S5's mask loss is the
    exception only in rounding: it is a mean over sequences, each part's weighted by its share.

    With ``foreground`` = (background (3, H, W), weight, tau) (S7; SAVi only) the reconstruction term of the
    objective is ``weighted_mse`` with ``foreground_weights``; the loss returned is still the plain MSE, so
    that runs with and without S7 compare. Micro-batches give the same step, as with the MSE.
    """
    supervised = segmentation is not None and mask_weight > 0
    optimizer.zero_grad(set_to_none=True)
    parts = images.split(micro_batch) if micro_batch > 0 else (images,)
    seg_parts = segmentation.split(micro_batch) if supervised and micro_batch > 0 else (segmentation,)
    loss, mask_loss = 0.0, 0.0
    for index, part in enumerate(parts):
        share = part.shape[0] / images.shape[0]
        output = model(part)
        objective = output.loss
        if foreground is not None:
            background, weight, tau = foreground
            weights = foreground_weights(part, background, weight, tau)
            objective = weighted_mse(output.decoded.reconstruction, part, weights)
        if supervised:
            part_mask = mask_cross_entropy(output.decoded.masks, seg_parts[index])
            objective = objective + mask_weight * part_mask
            mask_loss += part_mask.item() * share
        (objective * share).backward()
        loss += output.loss.item() * share
    grad_norm = float(torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip))
    optimizer.step()
    return loss, grad_norm, mask_loss


def frames_up_to(config: PretrainConfig, steps: int) -> int:
    """Frames (sequences × window) the first ``steps`` gradient steps of ``config`` sample."""
    total = 0
    for step in range(steps):
        frames, batch = config.window_at(step)
        total += frames * batch
    return total


def _probe_and_report(
    model: nn.Module, probe: Any, device: torch.device, run: PretrainRun, out: Path, step: int
) -> dict[str, float]:
    """The slot probe of issue 18 on the current SAVi: flat probe/* metrics; probe.json and probe.png in out."""
    from sold_agent.probe.report import probe_picture
    from sold_agent.probe.run import flat_metrics, score_savi

    scores, fit = score_savi(model, probe, device, run.probe_mask_stride, run.seed, run.probe_fit_steps)
    (out / "probe.json").write_text(json.dumps({"step": step, **scores}, indent=2) + "\n")
    title = f"{probe.env_id}, step {step}: set probe on {int(probe.held_out.sum())} held-out episodes"
    probe_picture(probe.frames[probe.held_out], fit, scores, title, out / "probe.png")
    return flat_metrics(scores)


def pretrain(run: PretrainRun) -> dict[str, float]:
    """Run (or resume) pre-training up to ``run.steps`` gradient steps; returns the last evaluation."""
    savi_config, train_config = run.configs()
    target = run.target()
    if run.steps < 1:
        raise ValueError("--steps must be >= 1")
    device = resolve_device(run.device)
    train_set = EpisodeDataset.load(Path(run.data), "train")
    val_set = EpisodeDataset.load(Path(run.data), "val")
    if train_set.image_size != savi_config.image_size:
        raise ValueError(
            f"the data holds {train_set.image_size}×{train_set.image_size} frames, the {run.preset} preset "
            f"expects {savi_config.image_size}×{savi_config.image_size}"
        )
    train_set.check_window(train_config.seq_len)
    supervised = train_config.mask_supervision > 0
    if supervised and target.name != "savi":
        raise ValueError("--mask-supervision supervises SAVi's masks; the CNN autoencoder has none")
    if train_config.foreground_weight > 0 and target.name != "savi":
        raise ValueError("--foreground-weight weighs SAVi's reconstruction; use it with --autoencoder savi")
    if supervised and train_set.shard_segmentation is None:
        raise DatasetError(f"--mask-supervision needs segmentation: {run.data} was collected without --segmentation")
    if train_config.curriculum and run.steps <= train_config.curriculum[-1][0]:
        frames = train_config.window_at(run.steps - 1)[0]
        print(
            f"warning: --steps {run.steps} ends before the curriculum's last stage (step "
            f"{train_config.curriculum[-1][0]}): training stops at {frames}-frame windows",
            file=sys.stderr,
        )
    eval_len = min(train_config.eval_seq_len, val_set.episode_length)
    if eval_len < train_config.eval_seq_len:
        print(f"validation episodes have {val_set.episode_length} frames: scoring {eval_len}-frame sequences")
    if supervised:  # too few slots for the segments: refused before the run folder is made
        for shard in val_set.shard_segmentation or []:  # shard by shard: memory-mapped, never all in RAM
            check_slots(torch.as_tensor(np.array(shard)), savi_config.num_slots)
    model_config = _model_config(target, train_config)
    # the checkpoint to continue (--resume) or branch from (S8, --branch-from), checked before the run
    # folder is made, so that a refused branch leaves nothing behind
    state: dict[str, Any] = {}
    if run.resume and run.branch_from is not None:
        raise ValueError("--branch-from starts a new run from a checkpoint, --resume continues one: pass one of them")
    if run.resume or run.branch_from is not None:
        source = Path(run.out) / "checkpoints" / "latest.pt" if run.resume else Path(run.branch_from)
        if not checkpoint_exists(source):
            if run.resume:
                raise CheckpointError(f"--resume: {run.out} has no checkpoints/latest.pt to continue from")
            raise CheckpointError(f"--branch-from: {source} is not a checkpoint to start from")
        state = load_checkpoint(source, map_location=device)
        if state.get("kind") == "pretrain" and autoencoder_of(state) != target.name:
            raise CheckpointError(
                f"{source} pre-trains the {LABELS[autoencoder_of(state)]}; "
                f"{'resume' if run.resume else 'branch from'} it with --autoencoder "
                f"{autoencoder_of(state)} (this run: --autoencoder {target.name})"
            )
        if run.resume:
            check_compatible(state, "pretrain", run.preset, model_config, source)
        else:
            check_compatible(state, "pretrain", run.preset, branch_config(state, model_config), source)
            check_branch_schedule(state, model_config, source)
            check_branch_windows(state, model_config, source)
        # the same data as the checkpoint's: a resume or a branch continues its run
        here, saved = data_record(train_set), (state.get("extra") or {}).get("data") or {}
        differ = [k for k in BRANCH_DATA if k in saved and saved[k] != here[k]]
        if differ:
            flag = "--resume" if run.resume else "--branch-from"
            raise CheckpointError(
                f"{flag} {source}: its data differs from --data {run.data} in {', '.join(differ)}; "
                f"{flag[2:]} continues the run on the data it was trained on (collect it again with the "
                "same flags and seed)"
            )
        if run.branch_from is not None:
            if int(state["step"]) >= run.steps:
                raise ValueError(
                    f"--branch-from: the checkpoint is at step {state['step']}; --steps {run.steps} adds none"
                )
    out = _prepare_run_dir(run)

    random.seed(run.seed)
    np.random.seed(run.seed)  # noqa: NPY002 (the legacy global state, for code that still uses it)
    torch.manual_seed(run.seed)
    generator = torch.Generator().manual_seed(run.seed)
    model = target.build().to(device)
    optimizer = torch.optim.Adam(model.parameters(), lr=train_config.lr)
    start, best = 0, math.inf
    # process CPU seconds (all of it, and the part spent on evaluations and probes) and frames sampled in the
    # earlier segments of this run
    cpu_before, eval_cpu, frames_before = 0.0, 0.0, 0
    if state:
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        restore_rng(state["rng"], generator)
        start, best = int(state["step"]), float(state["extra"]["best_val"])
        cpu_before = float(state["extra"].get("cpu_seconds", 0.0))
        eval_cpu = float(state["extra"].get("eval_cpu_seconds", 0.0))
        frames_before = int(state["extra"].get("frames_seen", frames_up_to(train_config, start)))
        if start >= run.steps:
            print(f"{out}: already at step {start} >= --steps {run.steps}; nothing to do")
        if run.branch_from is not None:  # S8: the source run's metrics up to the branch point (cut below)
            metrics = Path(run.branch_from).parent.parent / "metrics.jsonl"
            if metrics.is_file():
                shutil.copyfile(metrics, out / "metrics.jsonl")
            else:
                print(f"warning: {metrics} not found; the branch's metrics start at step {start}", file=sys.stderr)
        dropped = cut_metrics(out, start)  # what the interrupted segment logged after its last checkpoint
        if dropped:
            print(f"{out}: dropped {dropped} metrics records after step {start}, the checkpoint resumed from")
    branched = state.get("extra", {}).get("branched_from")  # a branch's resume keeps where it came from
    if run.branch_from is not None:
        from sold_envs.protocol import relative_path

        branched = {"checkpoint": relative_path(Path(run.branch_from)), "step": start}
    foreground = None
    if train_config.foreground_weight > 0:  # S7: the background, kept in the checkpoint for an exact resume
        background = state["extra"].get("background") if state else None
        if background is None:
            background = background_frame(train_set)
        foreground = (background.to(device), train_config.foreground_weight, train_config.foreground_tau)
    resolved = {
        "preset": run.preset,
        "autoencoder": target.name,
        **target.resolved(),
        "pretrain": to_dict(train_config),
        "data": str(run.data),
        "env_id": train_set.manifest.env_id,
        "train_episodes": len(train_set),
        "val_episodes": len(val_set),
        "seed": run.seed,
        "steps": run.steps,
        "device": str(device),
        "hardware": hardware(),
        "parameters": sum(p.numel() for p in model.parameters()),
        **({"branched_from": branched} if branched else {}),
    }
    (out / "config.json").write_text(json.dumps(resolved, indent=2) + "\n")

    val_frames, val_seg = val_set.first_windows(train_config.val_episodes, eval_len)
    manifest = train_set.manifest
    data = data_record(train_set)
    probe = None
    if run.probe_episodes:
        if run.probe_mask_stride < 1:
            raise ValueError(f"--probe-mask-stride must be >= 1, got {run.probe_mask_stride}")
        from sold_agent.probe.episodes import probe_episodes

        probe = probe_episodes(
            manifest.env_id, run.probe_episodes, run.probe_data, manifest.episode_steps, manifest.env_kwargs
        )
    probe_every = run.probe_every or train_config.eval_every
    if probe_every % train_config.eval_every:
        raise ValueError(f"--probe-every {probe_every} is not a multiple of --eval-every {train_config.eval_every}")
    cpu_start = time.process_time()
    frames_seen = frames_before
    log = MetricsLog(out, tensorboard=run.tensorboard)
    last_eval: dict[str, float] = {}
    running, running_mask, count, busy = 0.0, 0.0, 0, 0.0
    deadline = None if run.max_minutes is None else time.monotonic() + 60.0 * run.max_minutes
    bar = tqdm(
        total=run.steps,
        initial=start,
        unit="step",
        desc="pretrain",
        disable=None if run.progress is None else not run.progress,
    )
    try:
        for step in range(start, run.steps):
            tick = time.perf_counter()
            lr = lr_at(
                step,
                train_config.lr,
                train_config.warmup_steps,
                train_config.schedule_steps,
                train_config.schedule,
                train_config.decay_start,
            )
            for group in optimizer.param_groups:
                group["lr"] = lr
            frames, batch = train_config.window_at(step)  # S1 curriculum
            if supervised:
                raw, seg = train_set.sample_with_segmentation(batch, frames, generator)
            else:
                raw, seg = train_set.sample(batch, frames, generator), None
            loss, grad_norm, mask_loss = train_step(
                model,
                optimizer,
                to_float_images(raw).to(device),
                train_config.grad_clip,
                run.micro_batch,
                seg,
                train_config.mask_supervision,
                foreground,
            )
            frames_seen += frames * batch
            done = step + 1
            train_cpu = cpu_before + time.process_time() - cpu_start - eval_cpu
            out_of_cpu = run.max_train_core_hours is not None and train_cpu >= 3600.0 * run.max_train_core_hours
            final = done == run.steps or (deadline is not None and time.monotonic() >= deadline) or out_of_cpu
            running, running_mask, count = running + loss, running_mask + mask_loss, count + 1
            busy += time.perf_counter() - tick
            bar.update(1)
            if done % train_config.log_every == 0 or final:
                log.log(
                    done,
                    {
                        "train/reconstruction_loss": running / count,
                        **({"train/mask_loss": running_mask / count} if supervised else {}),
                        "train/lr": lr,
                        "gradients/autoencoder": grad_norm,
                        "train/seconds_per_step": busy / count,
                        "train/seq_len": float(frames),
                        "cpu/core_hours": (cpu_before + time.process_time() - cpu_start) / 3600.0,
                        "cpu/train_core_hours": (cpu_before + time.process_time() - cpu_start - eval_cpu) / 3600.0,
                        "data/frames_seen": float(frames_seen),
                    },
                )
                running, running_mask, count, busy = 0.0, 0.0, 0, 0.0
            improved = False
            if done % train_config.eval_every == 0 or final:
                eval_start = time.process_time()
                last_eval = target.evaluate(model, val_frames, val_seg, train_config.batch_size, device)
                if probe is not None and (done % probe_every == 0 or final):
                    last_eval.update(_probe_and_report(model, probe, device, run, out, done))
                eval_cpu += time.process_time() - eval_start
                last_eval["cpu/core_hours"] = (cpu_before + time.process_time() - cpu_start) / 3600.0
                # without evaluations and probes: what the levers of issue 18 are compared at
                last_eval["cpu/train_core_hours"] = (cpu_before + time.process_time() - cpu_start - eval_cpu) / 3600.0
                last_eval["data/frames_seen"] = float(frames_seen)
                log.log(done, last_eval)
                improved = last_eval["val/reconstruction_loss"] < best
                best = min(best, last_eval["val/reconstruction_loss"])
                shown = "  ".join(
                    f"{k.split('/')[1]} {v:.4f}"
                    for k, v in last_eval.items()
                    if "_frame_" not in k and "frames" not in k
                )
                bar.write(f"step {done}/{run.steps}  lr {lr:.2e}  {shown}", file=sys.stdout)
            if done % train_config.image_every == 0 or final:
                grid = target.grid(model, val_frames[0], device)
                save_png(grid, out / "images" / f"step_{done:07d}.png")
                save_png(grid, out / "images" / "latest.png")
                log.image("val/reconstruction", grid, done)
            if done % train_config.checkpoint_every == 0 or final or improved:
                state = {
                    "kind": "pretrain",
                    "preset": run.preset,
                    "config": model_config,
                    "step": done,
                    "model": model.state_dict(),
                    "optimizer": optimizer.state_dict(),
                    "rng": rng_state(generator),
                    "extra": {
                        "best_val": best,
                        "data": data,
                        "cpu_seconds": cpu_before + time.process_time() - cpu_start,
                        "eval_cpu_seconds": eval_cpu,
                        "frames_seen": frames_seen,
                        **({"background": foreground[0].cpu()} if foreground is not None else {}),
                        **({"branched_from": branched} if branched else {}),
                    },
                }
                if done % train_config.checkpoint_every == 0 or final:
                    save_checkpoint(out / "checkpoints" / "latest.pt", state)
                if improved:
                    save_checkpoint(out / "checkpoints" / "best.pt", state)
            if final and done < run.steps:
                limit = (
                    f"--max-train-core-hours {run.max_train_core_hours}"
                    if out_of_cpu
                    else f"--max-minutes {run.max_minutes}"
                )
                bar.write(f"{limit} reached at step {done}; `--resume` continues")
                break
    except KeyboardInterrupt:
        bar.write(f"interrupted; `--resume` continues from the last checkpoint in {out / 'checkpoints'}")
        raise
    finally:
        bar.close()
        log.close()
    return last_eval
