"""The autoencoders that can be pre-trained, by name, and the models of their checkpoints: the one module that
knows both implementations (``pretrain_savi``, ``pretrain_cnn``) and the protocol (``pretrain_target``), so
that neither implementation imports the protocol's module nor the protocol theirs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from sold_agent.config import SAViConfig
from sold_agent.train.pretrain_cnn import CNNTarget, cnn_from_state
from sold_agent.train.pretrain_savi import SAViTarget, savi_from_state
from sold_agent.train.pretrain_target import PretrainTarget, autoencoder_of, read_pretrained


def target_for(autoencoder: str, savi: SAViConfig) -> PretrainTarget:
    """The target of ``--autoencoder``: SAVi of the preset's sizes, or the CNN at the preset's image size."""
    if autoencoder == "savi":
        return SAViTarget(savi)
    if autoencoder == "cnn":
        return CNNTarget(savi.image_size)
    raise ValueError(f"pretrain --autoencoder must be 'savi' or 'cnn', got {autoencoder!r}")


def model_from_state(state: dict[str, Any]) -> nn.Module:
    """The autoencoder of a pre-training checkpoint state (its config and weights), in train mode."""
    return {"savi": savi_from_state, "cnn": cnn_from_state}[autoencoder_of(state)](state)


def load_pretrained(
    path: Path, autoencoder: str, device: str | torch.device = "cpu"
) -> tuple[nn.Module, dict[str, Any]]:
    """The pre-trained autoencoder of a `sold-agent pretrain` checkpoint, in eval mode -> (model, state);
    a checkpoint of the wrong kind is refused (``read_pretrained``)."""
    state = read_pretrained(path, autoencoder, device)
    return model_from_state(state).to(device).eval(), state


def load_savi(path: Path, device: str | torch.device = "cpu") -> tuple[nn.Module, dict[str, Any]]:
    """A pre-trained SAVi from a pretrain checkpoint, in eval mode. -> (model, checkpoint state)."""
    return load_pretrained(path, "savi", device)
