"""Typed configuration: one frozen dataclass per component and the presets paper / small / debug (decision A10).

``paper`` holds the values of agent.md §2 and §13 (paper first, the reference code where the paper is
silent). ``small`` is our CPU-feasible variant: the original SAVi's 8×8 broadcast decoder with
transposed-conv upsampling, narrower channels and a shorter schedule. ``debug`` is tiny, for tests.
``preset(name)`` returns a fresh copy; ``dataclasses.replace`` derives variants.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

import torch

PresetName = Literal["paper", "small", "debug"]
PRESETS: tuple[str, ...] = ("paper", "small", "debug")
ACTOR_GRADIENTS: tuple[str, ...] = ("dynamics", "reinforce")  # R14
ACTOR_PRETRAIN_WINDOWS: tuple[str, ...] = ("replay", "oracle")  # R21


@dataclass(frozen=True)
class SAViConfig:
    """Sizes of the SAVi encoder-decoder (agent.md §2). Images are square, ``image_size`` pixels."""

    image_size: int = 64
    num_slots: int = 7
    slot_dim: int = 128
    feature_dim: int = 64
    encoder_channels: tuple[int, ...] = (32, 32, 32, 32)
    encoder_kernel: int = 5
    # stride of each encoder conv; the feature grid is image_size / prod(strides) on a side
    encoder_strides: tuple[int, ...] = (1, 1, 1, 1)
    # 'broadcast': full-resolution spatial broadcast (paper, §2.5); 'upsample': broadcast at
    # decoder_broadcast² then stride-2 transposed convs up to image_size (original SAVi, small preset)
    decoder: Literal["broadcast", "upsample"] = "broadcast"
    decoder_channels: tuple[int, ...] = (32, 32, 32, 32)
    decoder_kernel: int = 5
    decoder_broadcast: int = 8
    predictor_heads: int = 4
    predictor_mlp_dim: int = 256
    iterations_first: int = 3  # slot-attention iterations on the first frame (paper)
    iterations: int = 1  # ... and on every later frame
    # decode this many frames at a time under activation checkpointing (0: one pass, everything kept).
    # Same outputs and gradients, less memory, one extra decoder forward (decision A9).
    decode_chunk: int = 0
    # convolutions in channels-last memory layout: same results, much faster oneDNN kernels on CPU (A9)
    channels_last: bool = True
    # S4 (ours, off in every preset): how gradients pass through slot attention's iterations: 'full' (paper),
    # 'last' (implicit differentiation) or 'straight_through' (BO-QSA); see SlotAttention.forward
    slot_gradient: Literal["full", "last", "straight_through"] = "full"

    def __post_init__(self) -> None:
        if self.image_size < 8:
            raise ValueError(f"image_size must be at least 8, got {self.image_size}")
        if len(self.encoder_channels) != len(self.encoder_strides):
            raise ValueError("encoder_channels and encoder_strides need one entry per conv")
        stride = 1
        for s in self.encoder_strides:
            stride *= s
        if self.image_size % stride:
            raise ValueError(f"image_size {self.image_size} is not divisible by the encoder stride {stride}")
        if self.decoder == "upsample":
            ratio = self.image_size // self.decoder_broadcast
            if self.image_size % self.decoder_broadcast or ratio & (ratio - 1):
                raise ValueError(
                    f"the upsampling decoder needs image_size / decoder_broadcast to be a power of two, "
                    f"got {self.image_size} / {self.decoder_broadcast}"
                )
            if len(self.decoder_channels) != ratio.bit_length() - 1:
                raise ValueError(
                    f"the upsampling decoder needs one channel count per stride-2 layer: "
                    f"{ratio.bit_length() - 1} for {self.decoder_broadcast}→{self.image_size}, "
                    f"got {len(self.decoder_channels)}"
                )
        if self.slot_dim % self.predictor_heads:
            raise ValueError("slot_dim must be divisible by predictor_heads")
        if self.iterations_first < 1 or self.iterations < 1:
            raise ValueError("slot attention needs at least one iteration")
        if self.decode_chunk < 0:
            raise ValueError("decode_chunk must be >= 0")
        if self.slot_gradient not in ("full", "last", "straight_through"):
            raise ValueError(f"slot_gradient must be 'full', 'last' or 'straight_through', got {self.slot_gradient!r}")

    @property
    def feature_size(self) -> int:
        """Side of the encoder's feature grid."""
        stride = 1
        for s in self.encoder_strides:
            stride *= s
        return self.image_size // stride


@dataclass(frozen=True)
class PretrainConfig:
    """The SAVi pre-training recipe (agent.md §13.2)."""

    batch_size: int = 64
    seq_len: int = 8
    lr: float = 1e-4
    warmup_steps: int = 2_500  # linear warm-up, per gradient step, starting above 0 (paper)
    schedule_steps: int = 400_000  # cosine annealing reaches 0 here (paper)
    # after the warm-up: 'cosine' to 0 at schedule_steps (paper), or 'constant' at lr for as long as the run
    # goes on (ours: a pre-training that is resumed session after session without choosing its end first)
    schedule: Literal["cosine", "constant", "decay"] = "cosine"
    # S8 (ours, off in every preset): with schedule 'decay', constant at lr up to this step, then cosine to 0
    # at schedule_steps: the tail of a constant-rate run, branched from one of its checkpoints
    decay_start: int = 0
    grad_clip: float = 0.05  # global norm (paper)
    log_every: int = 50
    eval_every: int = 2_000
    image_every: int = 2_000
    checkpoint_every: int = 2_000
    val_episodes: int = 256  # validation episodes scored at each evaluation (first seq_len frames)
    # S1 (ours, CPU preset): a window-length curriculum, (from step, frames, batch) in increasing order of
    # step; `seq_len` must equal the last frames. Empty: batch_size × seq_len throughout (paper)
    curriculum: tuple[tuple[int, int, int], ...] = ()
    # S2: validation sequences are this long (the agent's training window, 18) and FG-ARI is reported per
    # frame index (val/fg_ari_frame_01 ..); 0 = seq_len frames
    val_seq_len: int = 0
    # S5 (ours, privileged; off in every preset): weight of a cross-entropy between SAVi's masks and the
    # ground-truth segmentation (world_model/savi/supervision.py); 0 = the paper's unsupervised SAVi
    mask_supervision: float = 0.0
    # S7 (ours, unsupervised; off in every preset): the reconstruction loss weighs each pixel by
    # 1 + foreground_weight · min(1, ‖x − background‖ / foreground_tau), the background being the per-pixel
    # median of training frames (train/foreground.py); 0 = the paper's plain MSE
    foreground_weight: float = 0.0
    foreground_tau: float = 0.1

    def window_at(self, step: int) -> tuple[int, int]:
        """(frames, batch) of gradient step ``step`` (0-based)."""
        if not self.curriculum:
            return self.seq_len, self.batch_size
        chosen = self.curriculum[0]
        for stage in self.curriculum:
            if step >= stage[0]:
                chosen = stage
        return int(chosen[1]), int(chosen[2])

    @property
    def eval_seq_len(self) -> int:
        return self.val_seq_len or self.seq_len

    def __post_init__(self) -> None:
        for name in ("batch_size", "seq_len", "schedule_steps", "log_every", "eval_every", "image_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.checkpoint_every < 1 or self.val_episodes < 1:
            raise ValueError("checkpoint_every and val_episodes must be >= 1")
        if not 0 <= self.warmup_steps < self.schedule_steps:
            raise ValueError("warmup_steps must lie in [0, schedule_steps)")
        if self.lr <= 0 or self.grad_clip <= 0:
            raise ValueError("lr and grad_clip must be positive")
        if not self.mask_supervision >= 0:  # also refuses NaN
            raise ValueError(f"mask_supervision must be >= 0, got {self.mask_supervision}")
        if not self.foreground_weight >= 0 or not self.foreground_tau > 0:  # also refuses NaN
            raise ValueError(
                f"foreground_weight must be >= 0 and foreground_tau > 0, got {self.foreground_weight} and "
                f"{self.foreground_tau}"
            )
        if self.schedule not in ("cosine", "constant", "decay"):
            raise ValueError(f"schedule must be 'cosine', 'constant' or 'decay', got {self.schedule!r}")
        if self.schedule == "decay" and not self.warmup_steps <= self.decay_start < self.schedule_steps:
            raise ValueError(
                f"the decay schedule needs warmup_steps <= decay_start < schedule_steps, got {self.warmup_steps}, "
                f"{self.decay_start} and {self.schedule_steps}"
            )
        if self.schedule != "decay" and self.decay_start:
            raise ValueError(f"decay_start is the 'decay' schedule's; schedule {self.schedule!r} has none")
        if self.curriculum:
            starts = [int(stage[0]) for stage in self.curriculum]
            if (
                any(len(stage) != 3 for stage in self.curriculum)
                or starts != sorted(set(starts))
                or any(int(f) < 1 or int(b) < 1 for _, f, b in self.curriculum)
            ):
                raise ValueError(f"curriculum needs increasing start steps and lengths >= 1, got {self.curriculum}")
            if self.schedule != "constant" and starts[-1] >= self.schedule_steps:  # a constant rate goes on
                raise ValueError(
                    f"the curriculum's last stage starts at step {starts[-1]}, at or after the end of the "
                    f"schedule ({self.schedule_steps}), where the learning rate is 0"
                )
            if any(int(f) > self.seq_len for _, f, _ in self.curriculum):
                raise ValueError(f"no curriculum stage may be longer than seq_len {self.seq_len}: {self.curriculum}")
            if int(self.curriculum[-1][1]) != self.seq_len:
                last = self.curriculum[-1][1]
                raise ValueError(f"the curriculum ends at {last} frames but seq_len is {self.seq_len}")
        if self.val_seq_len < 0:
            raise ValueError("val_seq_len must be >= 0")


@dataclass(frozen=True)
class DynamicsConfig:
    """OCVP-Seq (agent.md §4)."""

    dim: int = 256
    heads: int = 8
    layers: int = 4
    ffn: int = 512
    max_length: int = 18  # max context + horizon
    dropout: float = 0.1
    # R1 (ours, CPU presets): the residual output layer starts at zero, so the untrained model predicts
    # "the last slots again" instead of amplifying its own error ~1.7x per imagined step
    zero_init_output: bool = False


@dataclass(frozen=True)
class SATConfig:
    """One Slot Aggregation Transformer and its MLP head (agent.md §5); reward model, critic and actor alike."""

    dim: int = 256
    heads: int = 8
    layers: int = 4
    ffn: int = 512
    registers: int = 4
    head_hidden: int = 512


@dataclass(frozen=True)
class LearnConfig:
    """One SOLD update (agent.md §7, §8): batch, imagination, losses, optimisers."""

    autoencoder: Literal["savi", "cnn", "state"] = "savi"
    batch_size: int = 8
    context: int = 3
    horizon: int = 15
    gamma: float = 0.96
    lam: float = 0.95
    entropy: float = 3e-4
    critic_regularizer: float = 0.1
    ema_decay: float = 0.98
    warmup_steps: int = 2_500  # linear LR warm-up of every optimiser (paper)
    finetune_autoencoder: bool = True  # A3
    lr_autoencoder: float = 3e-5
    lr_dynamics: float = 1e-4
    lr_reward: float = 1e-4
    lr_actor: float = 3e-5
    lr_critic: float = 3e-5
    clip_autoencoder: float = 0.05
    clip_dynamics: float = 3.0
    clip_reward: float = 10.0
    clip_actor: float = 10.0
    clip_critic: float = 10.0
    # R2 (ours, CPU presets): the slot cache. SAVi stays frozen after pre-training and every step's slots,
    # computed while acting (propagated from the episode start), are stored in the replay buffer; an update
    # reads them and never runs the SAVi encoder or decoder (the dynamics loss is then the slot loss alone).
    cached_slots: bool = False
    # R3 (ours, CPU presets): 'context' imagines from the end of each window's context (B starts, paper);
    # 'all' from every replayed state that has `context` frames before it (B·(T − C + 1) starts)
    imagine_from: Literal["context", "all"] = "context"
    # ... of which this many, drawn at random each update (0: all of them)
    imagine_starts: int = 0
    # R6 (ours, CPU presets): the actor sees at most the last this many frames, in imagination and when
    # acting (0: the whole history, paper). With the dynamics' max_length it bounds the cost of each
    # imagined step, which otherwise grows with the history
    actor_window: int = 0
    # R10 (ours, CPU presets): imagined actions are clipped to [−1, 1] before the dynamics see them, as the
    # env clips them; unclipped samples reach ±3 and let the actor exploit the model where it has no data
    clamp_actions: bool = False
    # R4 (ours, CPU presets): actor and critic wait this many updates, until the world model is sane
    behavior_after: int = 0
    # R14 (ours, off in every preset): how the actor's return term gets its gradient. 'dynamics' (paper):
    # back through the imagined dynamics from the λ-returns; 'reinforce': the score function, the advantage
    # held constant times log π of the sampled action, so no gradient passes through contact dynamics
    actor_gradient: Literal["dynamics", "reinforce"] = "dynamics"
    # R15 (ours, off in every preset): weight of an extra actor loss on the replay windows, −1[A > 0]·log π of
    # the recorded actions, A the advantage of their λ-return over the target critic's value (CRR's binary
    # filter; behavior/replay_advantage.py). 0: off (paper)
    replay_actor_weight: float = 0.0
    # R17 (ours, off in every preset): weight of an extra actor loss on the replay windows, the squared error
    # of the actor's mean against the oracle's recorded action at the steps the oracle played (R12/R13/R16;
    # behavior/imitation.py). 0: off (paper)
    oracle_bc_weight: float = 0.0
    # R19 (ours, off in every preset): in R17's loss (and R18's cloning), an oracle step whose action moves the
    # gripper counts this many times (behavior/imitation.py). 1: every oracle step alike (R17 as it was)
    oracle_bc_moving_weight: float = 1.0

    @property
    def seq_len(self) -> int:
        return self.context + self.horizon

    def __post_init__(self) -> None:
        if self.batch_size < 1 or self.context < 1 or self.horizon < 2:
            raise ValueError("need batch_size >= 1, context >= 1 and horizon >= 2")
        if self.behavior_after < 0 or self.imagine_starts < 0 or self.actor_window < 0:
            raise ValueError("behavior_after, imagine_starts and actor_window must be >= 0")
        if self.actor_gradient not in ACTOR_GRADIENTS:
            raise ValueError(f"actor_gradient must be one of {list(ACTOR_GRADIENTS)}, got {self.actor_gradient!r}")
        if not self.replay_actor_weight >= 0:  # also refuses nan
            raise ValueError(f"replay_actor_weight must be >= 0, got {self.replay_actor_weight}")
        if not self.oracle_bc_weight >= 0:  # also refuses nan
            raise ValueError(f"oracle_bc_weight must be >= 0, got {self.oracle_bc_weight}")
        if not self.oracle_bc_moving_weight > 0:  # also refuses nan
            raise ValueError(f"oracle_bc_moving_weight must be > 0, got {self.oracle_bc_moving_weight}")
        if not self.entropy >= 0:  # also refuses nan
            raise ValueError(f"the entropy weight must be >= 0, got {self.entropy}")
        if self.autoencoder == "cnn" and self.cached_slots:
            raise ValueError("the slot cache needs a frozen SAVi; the CNN autoencoder is trained online")
        if self.cached_slots and self.finetune_autoencoder:
            # the cached slots are read instead of running SAVi, so a fine-tuned SAVi would silently stay frozen
            raise ValueError(
                "cached_slots=True (R2, the slot cache) reads slots computed while acting and never runs SAVi in "
                "an update, so finetune_autoencoder=True (A3) would leave SAVi frozen: turn one of them off"
            )


@dataclass(frozen=True)
class LoopConfig:
    """The online loop (agent.md §11)."""

    seed_steps: int = 250  # random actions first
    # R12 (ours, off in every preset): what plays the seed steps: 'random' (paper) or 'thirds', by seed
    # episode index a third each of random, scripted-oracle and per-step mixed episodes (S3's kinds, from
    # the env's oracle), so that the reward model sees the target reached and the goal achieved
    seed_policy: str = "random"
    # R20 (ours, off in every preset): with R12, every N-th of its random seed episodes (N = 1: all) is played
    # by the env's oracle sent to a decoy, another object than the target (``envs.DecoyOracle``); its steps are
    # never cloned (R17). On Reach-Distinct the reward model without them predicted the on-target peak at every
    # sphere (0: none)
    seed_decoys: int = 0
    # R13 (ours, off in every preset): after the seed steps, every N-th episode (episode index k with
    # k % N == N - 1) is played by the env's oracle, scripted and mixed in turn, so that on-target and goal
    # states keep entering the replay while the actor learns (0: never, paper)
    scripted_every: int = 0
    # R16 (ours, off in every preset): after the seed steps, the episodes of index k with k % N == N - 1 that
    # R13 leaves to the actor start with the env's oracle for a number of steps drawn uniformly from 0 .. half
    # the episode, then the actor takes over: the actor's own actions at the states on the way to the goal
    # enter the replay, where imagination from those states rated them far above what they really earn (0:
    # never, paper). N must be coprime with R13's scripted_every, so that this is every N-th of the actor's
    # episodes (with a common factor R13 would take some or all of these indices)
    handoff_every: int = 0
    train_every: int = 25  # agent steps between update rounds
    updates: int = 2  # updates per round
    eval_every: int = 1_500  # agent steps, evaluated at the next episode boundary, including step 0
    eval_episodes: int = 5
    replay_capacity: int = 1_250_000
    log_every: int = 25
    # R4 (ours, CPU presets): this many extra updates at the first training point, right after the seed
    # steps; with learn.behavior_after ≥ this they train only the world model, so that the actor starts on
    # dynamics that know what an action does (0: none, paper)
    world_model_updates: int = 0
    # R18 (ours, off in every preset): this many behaviour-cloning updates of the actor alone at the first
    # training point, before R4's burst, on R17's loss over replay windows (the oracle's seed steps, R12),
    # with their own Adam at actor_pretrain_lr on batches of actor_pretrain_batch windows: MoDem's policy
    # pre-training from demonstrations (Hansen et al., ICLR 2023). Needs learn.oracle_bc_weight > 0 (0: none)
    actor_pretrain_updates: int = 0
    actor_pretrain_lr: float = 1e-3
    actor_pretrain_batch: int = 32
    # R21 (ours, off in every preset): where R18's cloning windows come from. 'replay': uniformly from the
    # replay, windows of learn.seq_len as the world model's; 'oracle': behavior.imitation.OracleWindows,
    # each window ends at an oracle step drawn uniformly and is actor_window + 1 entries long (seq_len
    # where actor_window is 0)
    actor_pretrain_windows: str = "replay"
    # R23 (ours, off in every preset; privileged): the env's oracle is asked at every step what it would do
    # there, whoever acts, and its answer is stored in the replay; R17's loss and R18's cloning then fit
    # the actor's mean to that answer at every replayed step, the actor's own included: DAgger's
    # relabelling (Ross et al., AISTATS 2011). Needs learn.oracle_bc_weight > 0 and an env with an oracle
    oracle_advice: bool = False
    pretrain_episodes: int = 400  # random episodes for SAVi pre-training when train gets no --savi ...
    # ... unless this is > 0: then that many frames, as episodes of 26 frames (paper, appendix "SAVi
    # Pretraining": about a million frames; 1,000,000 / 26 -> 38,462 episodes, ~12 GB of pixels)
    pretrain_frames: int = 0
    report: bool = True  # PNGs on the first update after each evaluation
    video: bool = True  # eval episode videos

    def __post_init__(self) -> None:
        if self.scripted_every < 0 or self.scripted_every == 1:
            # R13: 1 would leave the actor no episode of its own
            raise ValueError(f"scripted_every must be 0 (off) or >= 2, got {self.scripted_every}")
        if self.seed_steps < 0:
            raise ValueError(f"seed_steps must be >= 0, got {self.seed_steps}")
        if self.seed_decoys < 0:
            raise ValueError(f"seed_decoys must be >= 0 (0: off), got {self.seed_decoys}")
        if self.seed_decoys and self.seed_policy == "random":
            raise ValueError(
                "seed_decoys (R20) turns R12's random seed episodes into decoys: it needs seed_policy 'thirds'"
            )
        if self.handoff_every < 0:
            raise ValueError(f"handoff_every must be >= 0 (0: off), got {self.handoff_every}")
        if self.actor_pretrain_updates < 0 or self.actor_pretrain_batch < 1 or not self.actor_pretrain_lr > 0:
            raise ValueError(
                "actor_pretrain_updates must be >= 0 (0: off), actor_pretrain_batch >= 1 and actor_pretrain_lr > 0"
            )
        if self.actor_pretrain_windows not in ACTOR_PRETRAIN_WINDOWS:
            raise ValueError(
                f"actor_pretrain_windows must be one of {ACTOR_PRETRAIN_WINDOWS}, got {self.actor_pretrain_windows!r}"
            )
        if self.handoff_every and self.scripted_every and math.gcd(self.handoff_every, self.scripted_every) > 1:
            raise ValueError(
                f"handoff_every ({self.handoff_every}) must be coprime with scripted_every ({self.scripted_every}): "
                "R13 takes the episode indices they share, so R16 would start fewer of the actor's episodes, or none"
            )


@dataclass(frozen=True)
class Preset:
    name: str
    savi: SAViConfig = field(default_factory=SAViConfig)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)
    dynamics: DynamicsConfig = field(default_factory=DynamicsConfig)
    sat: SATConfig = field(default_factory=SATConfig)
    learn: LearnConfig = field(default_factory=LearnConfig)
    loop: LoopConfig = field(default_factory=LoopConfig)


PRETRAIN_EPISODE_FRAMES = 26  # frames of a pre-training episode: 25 agent steps and the first frame (§13.1)


def pretrain_episodes_of(loop: LoopConfig) -> int:
    """Random episodes a preset pre-trains on: ceil(pretrain_frames / 26) where it names frames (paper),
    else its pretrain_episodes."""
    if loop.pretrain_frames > 0:
        return -(-loop.pretrain_frames // PRETRAIN_EPISODE_FRAMES)
    return loop.pretrain_episodes


def preset(name: str, autoencoder: str = "savi") -> Preset:
    """The named preset: 'paper' (default), 'small' (CPU) or 'debug' (tests); ``autoencoder='cnn'`` selects
    the w/o-OCE ablation's autoencoder (A8), ``'state'`` the privileged state slots (R5). Neither has a
    SAVi, so neither uses the slot cache."""
    if autoencoder not in ("savi", "cnn", "state"):
        raise ValueError(f"autoencoder must be 'savi', 'cnn' or 'state', got {autoencoder!r}")
    chosen = _named_preset(name)
    cached = chosen.learn.cached_slots and autoencoder == "savi"
    learn = dataclasses.replace(chosen.learn, autoencoder=autoencoder, cached_slots=cached)
    if autoencoder != "savi":  # the CNN autoencoder is always trained online; state slots have nothing to train
        learn = dataclasses.replace(learn, finetune_autoencoder=autoencoder == "cnn")
    return dataclasses.replace(chosen, learn=learn)


def _named_preset(name: str) -> Preset:
    if name == "paper":
        return Preset("paper", loop=LoopConfig(pretrain_frames=1_000_000))
    if name == "small":
        # CPU-feasible (A10): one stride-2 encoder conv (32×32 feature grid), the 8×8 broadcast decoder,
        # a SAVi pre-training of about 45 minutes on 2 cores with a window curriculum (S1), and the CPU
        # recipe R1-R10 of the package README. Slots, corrector and predictor as 'paper'.
        return Preset(
            "small",
            SAViConfig(
                encoder_channels=(16, 16, 16, 16),
                encoder_strides=(1, 1, 2, 1),
                decoder="upsample",
                decoder_channels=(32, 32, 16),
                decoder_kernel=5,
                decoder_broadcast=8,
            ),
            # S1: 2-frame windows until the slots have separated, then 4, then 8, so that the predictor
            # learns to carry objects through time; scored on 18-frame sequences (S2)
            PretrainConfig(
                batch_size=16,
                seq_len=8,
                lr=4e-4,
                warmup_steps=250,
                schedule_steps=2_600,
                log_every=50,
                eval_every=400,
                image_every=400,
                checkpoint_every=200,
                val_episodes=48,
                # 32 frames per step throughout: 16 × 2, then 8 × 4, then 4 × 8
                curriculum=((0, 2, 16), (1_000, 4, 8), (1_600, 8, 4)),
                val_seq_len=18,
            ),
            # R7: token width 64 (paper 256) and a 4-frame dynamics window (paper 18), so that an update on
            # cached slots takes about half a second on 2 cores (benchmarks/update_step.py)
            DynamicsConfig(dim=64, heads=4, layers=2, ffn=128, max_length=4, zero_init_output=True),
            SATConfig(dim=64, heads=4, layers=2, ffn=128, head_hidden=128),
            LearnConfig(
                warmup_steps=100,  # R8: warm-up and learning rates scaled to a budget of ~5,000 updates
                lr_dynamics=3e-4,
                lr_reward=1e-3,
                lr_actor=1e-4,
                lr_critic=3e-4,
                finetune_autoencoder=False,
                cached_slots=True,
                imagine_from="all",
                imagine_starts=16,
                actor_window=4,
                behavior_after=1_000,
                clamp_actions=True,
            ),
            # R9: one update every 4 agent steps (paper: 2 every 25): about three quarters of the wall time
            # goes to updates, the rest to acting
            LoopConfig(seed_steps=500, train_every=4, updates=1, world_model_updates=1_000),
        )
    if name == "debug":
        return Preset(
            "debug",
            SAViConfig(
                num_slots=3,
                slot_dim=32,
                feature_dim=16,
                encoder_channels=(8, 8),
                encoder_strides=(1, 1),
                decoder="upsample",
                decoder_channels=(8, 8, 8),
                decoder_kernel=3,
                decoder_broadcast=8,
                predictor_heads=2,
                predictor_mlp_dim=32,
            ),
            PretrainConfig(
                batch_size=4,
                seq_len=3,
                lr=1e-3,
                warmup_steps=10,
                schedule_steps=300,
                log_every=25,
                eval_every=100,
                image_every=100,
                checkpoint_every=100,
                val_episodes=4,
            ),
            DynamicsConfig(dim=32, heads=2, layers=1, ffn=64),
            SATConfig(dim=32, heads=2, layers=1, ffn=64, registers=4, head_hidden=64),
            LearnConfig(batch_size=2, context=2, horizon=3, warmup_steps=10),
            LoopConfig(
                seed_steps=50,
                train_every=25,
                updates=2,
                eval_every=100,
                eval_episodes=2,
                log_every=25,
                pretrain_episodes=16,
            ),
        )
    raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}")


def to_dict(config: Any) -> dict[str, Any]:
    """A JSON-ready dict of a (nested) config dataclass; tuples become lists."""
    return dataclasses.asdict(config)


def _from_dict(cls: type, values: dict[str, Any]) -> Any:
    """A config dataclass from ``to_dict`` output; fields it lacks (older runs) keep their defaults."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(values) - names
    if unknown:
        raise ValueError(f"unknown {cls.__name__} fields {sorted(unknown)}")

    def back(v: Any) -> Any:
        return tuple(back(x) for x in v) if isinstance(v, list) else v

    return cls(**{k: back(v) for k, v in values.items()})


def savi_from_dict(values: dict[str, Any]) -> SAViConfig:
    """Rebuild a SAViConfig from ``to_dict`` output (lists back to tuples)."""
    return _from_dict(SAViConfig, values)


def preset_from_config(config: dict[str, Any]) -> Preset:
    """The preset a train run was made with, from its config.json / checkpoint config (the model sizes
    and recipe as they were then, not as the named preset is today)."""
    parts = {"savi": SAViConfig, "dynamics": DynamicsConfig, "sat": SATConfig, "learn": LearnConfig, "loop": LoopConfig}
    return Preset(config["preset"], **{k: _from_dict(cls, config[k]) for k, cls in parts.items() if k in config})


def resolve_device(device: str) -> torch.device:
    """'auto' picks CUDA when present, else CPU; 'cuda' without a GPU is an error, not a silent fallback."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device not in ("cpu", "cuda") and not device.startswith("cuda:"):
        raise ValueError(f"--device must be auto, cpu or cuda[:N], got {device!r}")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise RuntimeError(
            f"--device {device} was asked for, but torch sees no CUDA device (torch {torch.__version__})"
        )
    return torch.device(device)
