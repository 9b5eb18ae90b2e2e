"""Checkpoints: written atomically, checked against the run's config on load, never silently replaced.

A checkpoint is a ``torch.save`` dict of plain types and tensors (loaded with ``weights_only=True``)::

    format, kind ('pretrain'), preset, config (the SAVi config as a dict), step, model, optimizer, rng, extra
"""

from __future__ import annotations

import os
import pickle
import random
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch

FORMAT = "sold-agent/checkpoint-v1"


class CheckpointError(RuntimeError):
    """A checkpoint that is damaged, or belongs to another run configuration."""


def save_checkpoint(path: Path, state: dict[str, Any]) -> None:
    """Write ``state`` to a temporary file next to ``path``, flush it to disk, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        torch.save({"format": FORMAT, **state}, handle)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


RESUME_ADVICE = "resume from another checkpoint (e.g. checkpoints/best.pt) or start a new run directory"


def load_checkpoint(
    path: Path, map_location: str | torch.device = "cpu", advice: str = RESUME_ADVICE
) -> dict[str, Any]:
    """Load a checkpoint; a truncated or corrupt file raises CheckpointError (the file is left as it is) that
    ends with ``advice``: what to do instead (the default is for ``--resume``)."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except (RuntimeError, EOFError, OSError, ValueError, pickle.UnpicklingError, zipfile.BadZipFile) as error:
        raise CheckpointError(
            f"{path} is corrupt or truncated ({type(error).__name__}: {error}). It was left in place; {advice}"
        ) from error
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a {FORMAT} checkpoint")
    return state


# fields added after checkpoints were first written: a checkpoint without one was made with this value
LEGACY_DEFAULTS = {"savi.slot_gradient": "full", "pretrain.schedule": "cosine"}


def check_compatible(state: dict[str, Any], kind: str, preset: str, config: dict[str, Any], path: Path) -> None:
    """Refuse a checkpoint of another kind, preset or model configuration, naming what differs."""
    if state.get("kind") != kind:
        raise CheckpointError(f"{path} is a {state.get('kind')!r} checkpoint, not {kind!r}")
    problems = []
    if state.get("preset") != preset:
        problems.append(f"preset {state.get('preset')!r} (this run: {preset!r})")
    saved = state.get("config", {})
    for key in sorted(set(saved) | set(config)):
        if saved.get(key, LEGACY_DEFAULTS.get(key)) != config.get(key, LEGACY_DEFAULTS.get(key)):
            problems.append(f"{key} {saved.get(key)!r} (this run: {config.get(key)!r})")
    if problems:
        raise CheckpointError(f"{path} was made with a different model: " + "; ".join(problems))


def rng_state(generator: torch.Generator) -> dict[str, Any]:
    """Every random state a run draws from: python, numpy's global, torch's global and the data generator."""
    return {
        "python": list(random.getstate()[1]),
        "python_version": random.getstate()[0],
        "python_gauss": random.getstate()[2],
        # numpy's legacy global state: nothing here draws from it, but code a user plugs in may
        "numpy": np.random.get_state()[1].tolist(),  # noqa: NPY002
        "numpy_pos": int(np.random.get_state()[2]),  # noqa: NPY002
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
        "generator": generator.get_state(),
    }


def restore_rng(state: dict[str, Any], generator: torch.Generator) -> None:
    random.setstate((state["python_version"], tuple(state["python"]), state["python_gauss"]))
    np.random.set_state(("MT19937", np.asarray(state["numpy"], dtype=np.uint32), state["numpy_pos"], 0, 0.0))  # noqa: NPY002
    torch.set_rng_state(state["torch"])
    if state["cuda"] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])
    generator.set_state(state["generator"])
