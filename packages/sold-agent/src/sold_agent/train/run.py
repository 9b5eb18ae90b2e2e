"""What a ``sold-agent train`` run is: its flags (``TrainRun``), its folder and its ``run.json`` record (B4).

Read by the loop (``train/loop.py``) and by how its autoencoder starts (``train/autoencoder_init.py``); it
imports neither.
"""

from __future__ import annotations

import platform
import shutil
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Literal

import torch

from sold_agent.config import PresetName
from sold_agent.train.checkpoint import CheckpointError, checkpoint_exists


@dataclass
class TrainRun:
    """Train SOLD online on one env. Without --savi a SAVi is pre-trained first (collect + pretrain); so is
    the CNN of --autoencoder cnn without --cnn, unless --from-scratch."""

    env: str
    """a registered id, e.g. SOLD/ReachSpecific-v0"""
    steps: int = 100_000
    """agent steps (simulator steps = agent steps × action repeat)"""
    preset: PresetName = "paper"
    seed: int = 0
    device: str = "auto"
    out: Path | None = None
    """run directory (default runs/<sold|sold-wo-oce>/<env>/seed<k>)"""
    savi: Path | None = None
    """a pre-trained SAVi checkpoint (sold-agent pretrain); its model sizes must match the preset"""
    autoencoder: Literal["savi", "cnn", "state"] = "savi"
    """'cnn': the w/o-OCE ablation's CNN autoencoder (A8), pre-trained like SAVi (--cnn, or collect +
    pretrain first) and fine-tuned online, or trained online from its initialisation (--from-scratch);
    'state': one slot per scene entity from the env's info (R5, the privileged sold-state agent; the eight
    SOLD tasks only)"""
    cnn: Path | None = None
    """a pre-trained CNN autoencoder checkpoint (sold-agent pretrain --autoencoder cnn), for --autoencoder cnn"""
    from_scratch: bool = False
    """--autoencoder cnn only: no pre-training, the CNN is trained online from its random initialisation"""
    resume: bool = False
    overwrite: bool = False
    """delete a non-empty run directory first"""
    pretrain_episodes: int | None = None
    """random episodes collected for pre-training when no --savi / --cnn is given (default: the preset's)"""
    pretrain_steps: int | None = None
    """pre-training steps when no --savi / --cnn is given (default: the preset's schedule length)"""
    seed_policy: Literal["random", "thirds"] | None = None
    """what plays the seed steps (default: the preset's, 'random' in all): 'thirds' is R12, a third each of
    random, scripted-oracle and per-step mixed seed episodes (the eight SOLD tasks; a deviation from the paper)"""
    seed_steps: int | None = None
    """agent steps before the first update, played by --seed-policy (default: the preset's, 250)"""
    seed_decoys: int | None = None
    """R20: every N-th of R12's random seed episodes (1: all) is the env's oracle sent to another object than
    the target, never cloned; needs --seed-policy thirds (default: the preset's, 0 = none; a deviation)"""
    scripted_every: int | None = None
    """R13: after the seed steps, every N-th episode is the env's oracle, scripted and mixed in turn (default:
    the preset's, 0 = never; the eight SOLD tasks; a deviation from the paper)"""
    handoff_every: int | None = None
    """R16: after the seed steps, every N-th episode the actor would play starts with the env's oracle for
    0 .. half the episode's steps, drawn per episode; N coprime with --scripted-every (default: the preset's,
    0 = never; the eight SOLD tasks; a deviation from the paper)"""
    actor_gradient: Literal["dynamics", "reinforce"] | None = None
    """R14: the actor's return gradient (default: the preset's, 'dynamics' = back through the imagined
    dynamics, paper); 'reinforce' is the score function with the critic as baseline (a deviation)"""
    replay_actor_weight: float | None = None
    """R15: weight of the actor's extra loss on replayed actions whose λ-return beats the critic's value
    (default: the preset's, 0 = off, paper; a deviation)"""
    oracle_bc_weight: float | None = None
    """R17: weight of the actor's extra loss pulling its mean to the oracle's recorded actions, at the replayed
    steps the oracle played (R12, R13, R16); needs one of them (default: the preset's, 0 = off, paper; a
    deviation: the actor then learns from the oracle's actions too)"""
    oracle_bc_moving_weight: float | None = None
    """R19: in R17's loss and R18's cloning, an oracle step whose action moves the gripper counts this many
    times (default: the preset's, 1 = all alike); needs --oracle-bc-weight (a deviation)"""
    actor_pretrain: int | None = None
    """R18: behaviour-cloning updates of the actor alone on the oracle's seed steps at the first training
    point, before the world-model burst (default: the preset's, 0 = none, paper); needs --oracle-bc-weight
    (R17) and R12's --seed-policy thirds (a deviation: MoDem's policy pre-training from demonstrations)"""
    actor_pretrain_windows: Literal["replay", "oracle"] | None = None
    """R21: where R18's cloning windows come from (default: the preset's, 'replay' = uniformly from the
    replay); 'oracle' draws windows that end at an oracle step drawn uniformly, the actor's window + 1
    entries long (the training window where the actor sees all of it); needs --actor-pretrain (a deviation)"""
    oracle_advice: bool | None = None
    """R23: the env's oracle is asked at every step what it would do, whoever acts, and R17's loss and R18's
    cloning fit the actor to that answer at every replayed step (default: the preset's, False = only where the
    oracle acted); needs --oracle-bc-weight (a deviation: DAgger's relabelling, privileged as R17 is)"""
    entropy_weight: float | None = None
    """the actor's entropy weight η (default: the preset's, 3e-4 as the reference code)"""
    num_slots: int | None = None
    """S6: SAVi's slot count (default: the preset's, 7); a --savi checkpoint must have the same"""
    replay_on_disk: bool = False
    """keep replay observations in a memmap under <out>/replay/ instead of RAM (long runs)"""
    tensorboard: bool = True
    progress: bool | None = None


MASK_SUPERVISED = "sold-mask-supervised"


def method_name(run: TrainRun) -> str:
    """The method in the results: SOLD, the w/o-OCE ablation with the CNN autoencoder (B3), SOLD on
    privileged state slots (R5), or SOLD on a SAVi pre-trained with the ground-truth masks (S5, privileged)."""
    if run.autoencoder == "savi" and run.savi is not None:
        from sold_agent.train.pretrain_target import mask_supervision_of

        if mask_supervision_of(Path(run.savi)) > 0:
            return MASK_SUPERVISED
    return {"savi": "sold", "cnn": "sold-wo-oce", "state": "sold-state"}[run.autoencoder]


def run_path(run: TrainRun) -> Path:
    from sold_envs.protocol import run_dir_for

    return Path(run.out) if run.out else run_dir_for("runs", method_name(run), run.env, run.seed)


def run_dir(run: TrainRun) -> Path:
    out = run_path(run)
    if run.resume:
        if not checkpoint_exists(out / "checkpoints" / "latest.pt"):
            raise CheckpointError(f"--resume: {out} has no checkpoints/latest.pt")
        return out
    if out.exists() and any(out.iterdir()):
        if not run.overwrite:
            raise FileExistsError(f"{out} is not empty; pass --resume to continue it or --overwrite to replace it")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    return out


def run_info(run: TrainRun, env: Any, config: dict, device: str, pretrain_env_steps: int = 0):
    from sold_agent import __version__
    from sold_envs import __version__ as envs_version
    from sold_envs.protocol import RunInfo, config_sha256, cpu_description, git_sha

    unwrapped = env.unwrapped
    repeat = int(unwrapped.action_repeat)
    return RunInfo(
        method=method_name(run),
        method_version=__version__,
        env_id=run.env,
        seed=run.seed,
        action_repeat=repeat,
        episode_length=int(unwrapped.max_episode_steps),
        observation_shape=list(env.observation_space.shape),
        budget_env_steps=run.steps * repeat,
        config=config,
        config_sha256=config_sha256(config),
        sold_envs_version=envs_version,
        preset=run.preset,
        git_sha=git_sha(__file__),
        # the simulator steps behind the pre-trained autoencoder's data (baselines.md §5), where known
        pretrain_env_steps=pretrain_env_steps,
        host=platform.node(),
        device=cpu_description() if device == "cpu" else f"{device} ({torch.cuda.get_device_name(device)})",
        start_time=datetime.now(timezone.utc).isoformat(timespec="seconds"),
    )
