"""Argument checks shared by the SOLD envs: clear errors instead of silent wrong results."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


class ResetNeeded(RuntimeError):
    """``step`` was called before ``reset`` or after the episode ended."""


def check_open(closed: bool) -> None:
    """Refuse to render (and so to reset or step) once ``close()`` freed the renderers."""
    if closed:
        raise RuntimeError("this env was closed; make a new one")


def check_can_step(sim_step: int | None, horizon: int, max_episode_steps: int) -> None:
    """Refuse a step before the first reset (``sim_step`` None) or after the episode's last step."""
    if sim_step is None:
        raise ResetNeeded("call reset() before step()")
    if sim_step >= horizon:
        raise ResetNeeded(f"the episode ended after {max_episode_steps} agent steps (truncated=True); call reset()")


def check_choice(name: str, value: object, choices: Sequence[object]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")


def render_mode(value: object, modes: Sequence[str]) -> str | None:
    """``None`` or one of ``modes``; 'human' is refused when the env is made, not at the first reset."""
    if value == "human":
        raise ValueError(
            "render_mode='human' is not supported: these envs render off-screen (headless EGL). Use "
            "render_mode='rgb_array' and show the frames of env.render() yourself"
        )
    check_choice("render_mode", value, [None, *modes])
    return value  # type: ignore[return-value]


def flag(name: str, value: object) -> bool:
    """A bool (Python or NumPy): ``bool("no")`` is True, so anything else is refused."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def render_size(value: object) -> tuple[int, int]:
    """The ``render()`` frame size of every SOLD env: an int (square) or (height, width)."""
    sizes = (value, value) if isinstance(value, (int, np.integer)) else value
    if not isinstance(sizes, (tuple, list, np.ndarray)) or len(sizes) != 2:
        raise ValueError(f"render_size must be an int or (height, width), got {value!r}")
    height, width = (image_size("render_size", v) for v in sizes)
    return height, width


class LockedKwargError(ValueError):
    """A kwarg that defines a registered id was given another value (results keyed by id would be wrong)."""


def action_repeat(value: object, horizon: int) -> int:
    """A positive int that divides the episode's ``horizon`` (in simulator steps)."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1 or horizon % value:
        raise ValueError(f"action_repeat must be a positive int dividing the {horizon}-step horizon, got {value!r}")
    return int(value)


def image_size(name: str, value: object, minimum: int = 16) -> int:
    """A square image size in pixels, at least ``minimum``."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)


def distractor_range(value: object, allowed: tuple[int, int], task: str) -> tuple[int, int]:
    """Parse ``num_distractors`` (an int or an inclusive (min, max) pair) and check it against ``allowed``."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        low = high = int(value)
    elif (
        isinstance(value, (tuple, list))
        and len(value) == 2
        and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in value)
    ):
        low, high = int(value[0]), int(value[1])
    else:
        raise ValueError(f"num_distractors must be an int or a (min, max) pair of ints, got {value!r}")
    if not allowed[0] <= low <= high <= allowed[1]:
        raise ValueError(
            f"num_distractors={value!r} is outside the range {task} supports: "
            f"{allowed[0]}..{allowed[1]} (a range must have min <= max)"
        )
    return low, high


def check_action(action: object, shape: tuple[int, ...]) -> np.ndarray:
    """Return ``action`` as a float64 array clipped to [-1, 1]; reject wrong shapes, NaN/inf and anything
    that is not real numbers (bools, complex numbers, strings, objects)."""
    try:
        array = np.asarray(action)
    except (TypeError, ValueError) as error:
        raise ValueError(f"action must be real numeric with shape {shape}, got {action!r}") from error
    if array.dtype.kind not in "iuf":  # signed, unsigned int, float
        raise ValueError(f"action must be real numeric (float or int) with shape {shape}, got dtype {array.dtype}")
    array = array.astype(np.float64)
    if array.shape != shape:
        raise ValueError(f"action must have shape {shape}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"action must be finite, got {array.tolist()}")
    return np.clip(array, -1.0, 1.0)
