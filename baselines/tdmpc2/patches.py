"""Hooks into an unmodified TD-MPC2 clone, applied in memory only (baselines.md §3.2 fact 3, §3.3).

Four attribute replacements on upstream's already-imported modules, nothing written to the clone:

- ``envs.make_env``: ``ours-*`` tasks get our adapter; every other task goes to the original chain;
- ``TensorWrapper.max_episode_steps``: a forwarding property (Gymnasium 1.x dropped ``__getattr__``
  forwarding, upstream reads the attribute through the wrapper);
- ``OnlineTrainer.eval``: runs with the adapter in eval mode and writes one EvalRecord;
- ``Logger.log``: mirrors every train/eval record into the run directory.
"""

from __future__ import annotations

import functools
import importlib
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from baselines.tdmpc2.session import Session

# Upstream's top-level module names (its tdmpc2/ folder is the import root); see forget_upstream_modules.
UPSTREAM_MODULES = ("common", "envs", "trainer", "tdmpc2", "train", "evaluate")


def forget_upstream_modules() -> None:
    """Drop cached modules with upstream's top-level names, so the clone's are imported and patched afresh.

    Upstream's names are generic (``common``, ``envs``): a module of that name imported earlier, or by
    an earlier launch in the same process (whose hooks point at its own session), must not be reused.
    """
    for name in list(sys.modules):
        if name.split(".")[0] in UPSTREAM_MODULES:
            del sys.modules[name]


def patch_make_env(envs: ModuleType, tensor_wrapper: type, session: Session) -> None:
    original = envs.make_env

    @functools.wraps(original)
    def make_env(cfg: Any) -> Any:
        return session.make_env(cfg, original, tensor_wrapper)

    envs.make_env = make_env


def patch_tensor_wrapper(tensor_wrapper: type) -> None:
    """Give ``TensorWrapper`` a ``max_episode_steps`` that reads through to the wrapped env."""
    if "max_episode_steps" in vars(tensor_wrapper):
        return  # upstream defines one itself (or this ran already)

    def max_episode_steps(self: Any) -> int:
        return self.env.get_wrapper_attr("max_episode_steps")

    tensor_wrapper.max_episode_steps = property(max_episode_steps)


def patch_trainer(trainer_cls: type, session: Session) -> None:
    original = trainer_cls.eval

    @functools.wraps(original)
    def eval(self: Any) -> Any:
        return session.evaluate(self, original)

    trainer_cls.eval = eval


def patch_logger(logger_cls: type, session: Session) -> None:
    original = logger_cls.log

    @functools.wraps(original)
    def log(self: Any, d: Any, category: str = "train") -> Any:
        result = original(self, d, category)
        session.mirror_log(d, category)
        return result

    logger_cls.log = log


def install(code_dir: Path, session: Session) -> None:
    """Import upstream's modules from ``code_dir`` (put first on ``sys.path``) and patch them."""
    code_dir = code_dir.resolve()
    if str(code_dir) in sys.path:
        sys.path.remove(str(code_dir))
    sys.path.insert(0, str(code_dir))
    forget_upstream_modules()
    envs = importlib.import_module("envs")
    tensor_wrapper = importlib.import_module("envs.wrappers.tensor").TensorWrapper
    patch_tensor_wrapper(tensor_wrapper)
    patch_make_env(envs, tensor_wrapper, session)
    patch_trainer(importlib.import_module("trainer.online_trainer").OnlineTrainer, session)
    patch_logger(importlib.import_module("common.logger").Logger, session)
