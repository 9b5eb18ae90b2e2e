"""Checkpoints: written atomically, checked against the run's config on load, never silently replaced.

A checkpoint is a ``torch.save`` dict of plain types and tensors (loaded with ``weights_only=True``)::

    format, kind ('pretrain'), preset, config (the SAVi config as a dict), step, model, optimizer, rng, extra

A checkpoint may also be stored split (``split_checkpoint``), for a repository that refuses files over a few MB:
``NAME.part-000``, ``NAME.part-001``, ... and ``NAME.parts.json`` (part names, total bytes, SHA-256). Loading
``NAME`` reads the whole file when it exists and otherwise joins the parts, checking size and hash.
"""

from __future__ import annotations

import hashlib
import io
import json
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
    """Write ``state`` to a temporary file next to ``path``, flush it to disk, then rename over ``path``. Where
    ``path`` is also kept split (a ``.parts.json`` beside it), the parts are rewritten too, with the same part
    size, so that they never fall behind the whole file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        torch.save({"format": FORMAT, **state}, handle)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    if parts_manifest(path).is_file():
        first = path.with_name(f"{path.name}.part-000")
        split_checkpoint(path, first.stat().st_size if first.is_file() else DEFAULT_PART_BYTES)


def parts_manifest(path: Path) -> Path:
    """Where the split form of checkpoint ``path`` keeps its list of parts."""
    path = Path(path)
    return path.with_name(path.name + ".parts.json")


def checkpoint_exists(path: Path) -> bool:
    """A checkpoint at ``path``, whole or split into parts."""
    return Path(path).is_file() or parts_manifest(path).is_file()


DEFAULT_PART_BYTES = 4 * 2**20


def split_checkpoint(path: Path, part_bytes: int = DEFAULT_PART_BYTES, out: Path | None = None) -> list[Path]:
    """Write checkpoint ``path`` as parts of at most ``part_bytes`` plus a manifest, next to ``out`` (default:
    ``path`` itself; the whole file is kept). The parts are verified by reading them back. -> the files written."""
    path = Path(path)
    if part_bytes < 1:
        raise ValueError(f"part size must be positive, got {part_bytes} bytes")
    if not path.is_file():
        raise CheckpointError(f"no checkpoint file at {path} to split")
    _load_file(path, RESUME_ADVICE)  # refuse to split a damaged file
    data = path.read_bytes()
    target = Path(out) if out is not None else path
    if target != path and target.exists():
        raise FileExistsError(f"{target} exists as a whole file: its parts would be hidden behind it when loading")
    target.parent.mkdir(parents=True, exist_ok=True)
    for stale in target.parent.glob(target.name + ".part-*"):
        stale.unlink()
    names = []
    for index, start in enumerate(range(0, len(data), part_bytes)):
        name = f"{target.name}.part-{index:03d}"
        _write_atomic(target.parent / name, data[start : start + part_bytes])
        names.append(name)
    manifest = {"parts": names, "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    _write_atomic(parts_manifest(target), (json.dumps(manifest, indent=1) + "\n").encode())
    if _join_parts(target) != data:
        raise CheckpointError(f"the parts of {target} do not read back as {path}")
    return [target.parent / n for n in names] + [parts_manifest(target)]


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def _join_parts(path: Path) -> bytes:
    """The bytes of the split checkpoint ``path``; a missing part or a size or hash mismatch is an error."""
    manifest_path = parts_manifest(path)
    try:
        manifest = json.loads(manifest_path.read_text())
        names, size, digest = manifest["parts"], int(manifest["bytes"]), str(manifest["sha256"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise CheckpointError(f"{manifest_path} is not a readable parts manifest ({error})") from error
    if names != [f"{path.name}.part-{i:03d}" for i in range(len(names))]:
        raise CheckpointError(f"{manifest_path} names parts other than {path.name}.part-000, -001, ...")
    missing = [n for n in names if not (path.parent / n).is_file()]
    if missing:
        raise CheckpointError(f"{path} is split, but its parts {', '.join(missing)} are missing")
    data = b"".join((path.parent / n).read_bytes() for n in names)
    if len(data) != size or hashlib.sha256(data).hexdigest() != digest:
        raise CheckpointError(
            f"the parts of {path} join to {len(data)} bytes that do not match {manifest_path} "
            f"({size} bytes, sha256 {digest[:12]}...)"
        )
    return data


RESUME_ADVICE = "resume from another checkpoint (e.g. checkpoints/best.pt) or start a new run directory"


def load_checkpoint(
    path: Path, map_location: str | torch.device = "cpu", advice: str = RESUME_ADVICE
) -> dict[str, Any]:
    """Load a checkpoint; a truncated or corrupt file raises CheckpointError (the file is left as it is) that
    ends with ``advice``: what to do instead (the default is for ``--resume``)."""
    path = Path(path)
    if not checkpoint_exists(path):
        raise CheckpointError(f"no checkpoint at {path}")
    if path.is_file() and parts_manifest(path).is_file():
        digest = json.loads(parts_manifest(path).read_text()).get("sha256")
        if hashlib.sha256(path.read_bytes()).hexdigest() != digest:
            raise CheckpointError(
                f"{path} and its parts ({parts_manifest(path).name}) hold different checkpoints: remove the "
                f"stale one, or rewrite the parts with `sold-agent split-checkpoint {path}`"
            )
    return _load_file(path, advice, map_location)


def _load_file(path: Path, advice: str, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """torch.load of a whole checkpoint file, or of its joined parts where there is no whole file."""
    source = path if path.is_file() else io.BytesIO(_join_parts(path))
    try:
        state = torch.load(source, map_location=map_location, weights_only=True)
    except (RuntimeError, EOFError, OSError, ValueError, pickle.UnpicklingError, zipfile.BadZipFile) as error:
        raise CheckpointError(
            f"{path} is corrupt or truncated ({type(error).__name__}: {error}). It was left in place; {advice}"
        ) from error
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a {FORMAT} checkpoint")
    return state


# fields added after checkpoints were first written: a checkpoint without one was made with this value
LEGACY_DEFAULTS = {
    "savi.slot_gradient": "full",
    "pretrain.schedule": "cosine",
    "pretrain.mask_supervision": 0.0,
    "pretrain.foreground_weight": 0.0,  # S7
    "pretrain.foreground_tau": 0.1,
    "pretrain.decay_start": 0,  # S8
    "loop.pretrain_frames": 0,  # train runs: pre-training data was counted in episodes only
    "loop.seed_policy": "random",  # train runs: seed steps were random before R12
    "loop.scripted_every": 0,  # train runs: no oracle episodes after the seeds before R13
    "loop.handoff_every": 0,  # train runs: no hand-off episodes before R16
    "learn.actor_gradient": "dynamics",  # train runs: the actor's gradient went through the dynamics before R14
    "learn.replay_actor_weight": 0.0,  # train runs: no replay term in the actor's loss before R15
    "learn.oracle_bc_weight": 0.0,  # train runs: the actor did not imitate the oracle's steps before R17
    "loop.actor_pretrain_updates": 0,  # train runs: no behaviour-cloning pre-training of the actor before R18
    "loop.actor_pretrain_lr": 1e-3,
    "loop.actor_pretrain_batch": 32,
    "learn.oracle_bc_moving_weight": 1.0,  # train runs: every oracle step weighed alike before R19
    "loop.actor_pretrain_windows": "replay",  # train runs: R18's windows came from the whole replay before R21
    "loop.seed_decoys": 0,  # train runs: no decoy seed episodes before R20
    "loop.oracle_advice": False,  # train runs: the oracle was asked only where it acted before R23
}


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
        hint = ""
        if any(p.startswith("pretrain.") for p in problems):
            hint = " (pre-training settings are flags of the same name: pass the checkpoint's values to resume)"
        raise CheckpointError(f"{path} was made with a different model: " + "; ".join(problems) + hint)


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
