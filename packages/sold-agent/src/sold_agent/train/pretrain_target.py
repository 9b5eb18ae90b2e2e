"""The autoencoder being pre-trained, behind one small protocol, so that `sold-agent pretrain` runs one loop
for SAVi and for the w/o-OCE CNN autoencoder (agent.md §13.2: "the same pipeline pretrains the CNN
autoencoder of §3"; baselines.md §4: w/o OCE uses "the same pretraining pipeline").

Which autoencoders there are, and how a checkpoint becomes a model, is ``train/pretrained.py``'s: this module
knows neither implementation. A pre-training checkpoint names its autoencoder in its config
(``autoencoder: 'cnn'``; SAVi checkpoints, also those written before the CNN path existed, have no such key),
so loading refuses the wrong kind.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
import torch
from torch import nn

from sold_agent.train.checkpoint import CheckpointError, load_checkpoint

Pretrainable = Literal["savi", "cnn"]
LABELS = {"savi": "SAVi", "cnn": "CNN autoencoder (w/o-OCE)"}


class PretrainTarget(Protocol):
    """What the pre-training loop needs of its autoencoder."""

    name: str
    """'savi' or 'cnn', as ``--autoencoder`` names it"""

    def build(self) -> nn.Module:
        """A fresh model; ``model(images (B, T, 3, H, W))`` returns an output whose ``.loss`` is the MSE."""
        ...

    def model_config(self) -> dict[str, Any]:
        """The model's flat fields in the checkpoint config; a resumed run must match them."""
        ...

    def resolved(self) -> dict[str, Any]:
        """The model's entry in the run's config.json."""
        ...

    def evaluate(
        self,
        model: nn.Module,
        frames: torch.Tensor,
        segmentation: torch.Tensor | None,
        batch: int,
        device: torch.device,
    ) -> dict[str, float]:
        """Validation metrics (``val/reconstruction_loss`` first) of frames uint8 (E, T, H, W, 3), with the
        segmentation (E, T, H, W) where the data has it."""
        ...

    def grid(self, model: nn.Module, frames: torch.Tensor, device: torch.device) -> np.ndarray:
        """A uint8 (h, w, 3) picture of one validation sequence, frames uint8 (T, H, W, 3)."""
        ...


def autoencoder_of(state: dict[str, Any]) -> str:
    """The autoencoder a pre-training checkpoint holds: 'cnn' where its config says so, else 'savi'."""
    return str(state.get("config", {}).get("autoencoder", "savi"))


def read_pretrained(path: Path, autoencoder: str, device: str | torch.device = "cpu") -> dict[str, Any]:
    """The state of a `sold-agent pretrain` checkpoint of ``autoencoder`` ('savi' or 'cnn'). A checkpoint of
    another kind (a train run's, or the other autoencoder's) is refused, naming both."""
    flag = {"savi": "--savi", "cnn": "--cnn"}.get(autoencoder, "--savi")
    advice = (
        f"pass {flag} another `sold-agent pretrain` checkpoint (its run's checkpoints/best.pt or latest.pt), or "
        f"leave {flag} out to pre-train one first"
    )
    state = load_checkpoint(Path(path), map_location=device, advice=advice)
    if state.get("kind") != "pretrain":
        raise CheckpointError(
            f"{path} is a {state.get('kind')!r} checkpoint, not a {LABELS.get(autoencoder, autoencoder)} "
            "pre-training one"
        )
    found = autoencoder_of(state)
    if found != autoencoder:
        flag = {"savi": "--savi", "cnn": "--cnn"}
        raise CheckpointError(
            f"{path} holds a pre-trained {LABELS.get(found, found)}, but this run's autoencoder is the "
            f"{LABELS.get(autoencoder, autoencoder)}: a checkpoint of `sold-agent pretrain --autoencoder "
            f"{autoencoder}` is needed (train takes it with {flag.get(autoencoder, '--savi')} PATH)"
        )
    return state


def data_env_steps(state: dict[str, Any], action_repeat: int) -> int | None:
    """Simulator steps behind a pre-training checkpoint's training split (episodes × agent steps per episode
    × the action repeat the data was collected with, ``action_repeat`` unless its env kwargs name one), where
    the checkpoint records its data; None for checkpoints written before they did (baselines.md §5:
    ``pretrain_env_steps``)."""
    data = state.get("extra", {}).get("data")
    if not data:
        return None
    repeat = int(data.get("env_kwargs", {}).get("action_repeat", action_repeat))
    return int(data["train_episodes"]) * int(data["episode_steps"]) * repeat


def mask_supervision_of(path: Path) -> float:
    """The S5 mask-supervision weight a SAVi pre-training checkpoint was trained with (0: unsupervised, as in
    the paper); a SOLD run on a SAVi with weight > 0 is a privileged variant of SOLD. Read once per file
    version (the run's folder, record and config each ask)."""
    path = Path(path)
    manifest = path.with_name(path.name + ".parts.json")
    if not (path.is_file() or manifest.is_file()):
        return 0.0  # loading the missing --savi later reports it, with what to do instead
    stamp = (path if path.is_file() else manifest).stat().st_mtime_ns
    return _mask_supervision(str(path.resolve()), stamp)


@functools.lru_cache(maxsize=8)
def _mask_supervision(path: str, stamp: int) -> float:
    del stamp  # part of the cache key only
    state = read_pretrained(Path(path), "savi")
    return float(state.get("config", {}).get("pretrain.mask_supervision", 0.0))
