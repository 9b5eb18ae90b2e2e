"""How a train run's autoencoder starts (``autoencoder_init`` in run.json for the w/o-OCE CNN): loaded from
``--savi`` / ``--cnn``, pre-trained first on random episodes with `sold-agent pretrain`'s recipe when neither
is given (SOLD, and w/o OCE in "the same general framework", baselines.md §4), or, with ``--from-scratch``
(w/o OCE only), trained online from its initialisation. State slots (R5) have nothing to start.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from sold_agent import envs
from sold_agent.config import preset, pretrain_episodes_of
from sold_agent.train.checkpoint import CheckpointError
from sold_agent.train.pretrain_target import read_pretrained
from sold_agent.train.pretrained import model_from_state

if TYPE_CHECKING:
    from sold_agent.agent import SOLDAgent
    from sold_agent.train.run import TrainRun


def check_autoencoder_flags(run: TrainRun) -> None:
    """Each autoencoder takes its own checkpoint flag; --from-scratch is the w/o-OCE option alone."""
    if run.autoencoder == "state" and (run.savi is not None or run.cnn is not None):
        raise ValueError(f"{'--savi' if run.savi is not None else '--cnn'} has no use with --autoencoder state")
    if run.autoencoder == "cnn" and run.savi is not None:
        raise ValueError("--savi is SOLD's SAVi; --autoencoder cnn loads a pre-trained CNN autoencoder with --cnn PATH")
    if run.autoencoder == "savi" and run.cnn is not None:
        raise ValueError("--cnn is the w/o-OCE checkpoint: pass --autoencoder cnn with it (SOLD loads --savi PATH)")
    if run.from_scratch:
        if run.autoencoder != "cnn":
            raise ValueError("--from-scratch is an option of --autoencoder cnn (SOLD's SAVi is always pre-trained)")
        if run.cnn is not None or run.pretrain_steps is not None or run.pretrain_episodes is not None:
            raise ValueError("--from-scratch pre-trains nothing: drop --cnn, --pretrain-steps and --pretrain-episodes")


def load_autoencoder(agent: SOLDAgent, path: Path) -> dict[str, Any]:
    """Load a pre-trained autoencoder of the agent's kind (SAVi, or the w/o-OCE CNN) into the agent; a
    checkpoint of the other kind, or of another slot count, slot size or image size, is refused. -> the
    checkpoint state."""
    kind = agent.preset.learn.autoencoder
    state = read_pretrained(path, kind)
    expected = agent.preset.savi
    names = ("num_slots", "slot_dim", "image_size") if kind == "savi" else ("image_size",)
    for name in names:
        got = state["config"].get(f"{kind}.{name}")
        if got != getattr(expected, name):
            raise CheckpointError(
                f"{path}: {'SAVi' if kind == 'savi' else 'CNN'} {name} {got} does not match the "
                f"{agent.preset.name} preset's {getattr(expected, name)}"
            )
    try:
        agent.autoencoder.load_state_dict(model_from_state(state).state_dict())
    except RuntimeError as error:
        raise CheckpointError(f"{path}: the {kind} does not fit the {agent.preset.name} preset ({error})") from error
    return state


def pretrain_episodes(run: TrainRun) -> int:
    """Random episodes collected for a pre-training run starts with (--pretrain-episodes or the preset's:
    for `paper` a million frames, 38,462 episodes)."""
    if run.pretrain_episodes is None:
        return pretrain_episodes_of(preset(run.preset).loop)
    if run.pretrain_episodes < 1:
        raise ValueError(f"--pretrain-episodes must be >= 1, got {run.pretrain_episodes}")
    return run.pretrain_episodes


def pretrain_first(run: TrainRun, out: Path, device: str) -> Path:
    """Collect random episodes and pre-train the run's autoencoder (SAVi or CNN) on them, as
    `sold-agent collect` + `sold-agent pretrain` would. -> its best checkpoint."""
    from sold_agent.data.collect import collect
    from sold_agent.train.pretrain import PretrainRun, pretrain

    data, pretrain_run = out / "pretrain" / "data", out / "pretrain" / run.autoencoder
    episodes = pretrain_episodes(run)
    flag, name = ("--savi", "SAVi") if run.autoencoder == "savi" else ("--cnn", "the CNN autoencoder")
    print(f"no {flag}: collecting {episodes} random episodes and pre-training {name} in {out / 'pretrain'}")
    env = envs.make_env(run.env)
    segmentation = run.autoencoder == "savi" and envs.has_segmentation(env)  # FG-ARI scores SAVi only
    env.close()
    collect(run.env, episodes, data, segmentation=segmentation, seed=run.seed, progress=run.progress)
    steps = run.pretrain_steps or preset(run.preset).pretrain.schedule_steps
    pretrain(
        PretrainRun(
            data=data,
            out=pretrain_run,
            steps=steps,
            preset=run.preset,
            autoencoder=run.autoencoder,
            num_slots=run.num_slots,
            seed=run.seed,
            device=device,
            tensorboard=run.tensorboard,
            progress=run.progress,
        )
    )
    return pretrain_run / "checkpoints" / "best.pt"


def pretrained_checkpoint(run: TrainRun, out: Path, device: str) -> Path | None:
    """The autoencoder checkpoint a new run starts from: --savi / --cnn, else one pre-trained here first;
    None for state slots and for the CNN trained from scratch."""
    if run.autoencoder == "state" or run.from_scratch:
        return None
    given = run.savi if run.autoencoder == "savi" else run.cnn
    return given if given is not None else pretrain_first(run, out, device)
