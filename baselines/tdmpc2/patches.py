"""Hooks into an unmodified TD-MPC2 clone, applied in memory only (baselines.md §3.2 fact 3, §3.3).

Attribute replacements on upstream's already-imported modules, nothing written to the clone:

- ``envs.make_env``: ``ours-*`` tasks get our adapter; every other task goes to the original chain;
- ``TensorWrapper.max_episode_steps``: a forwarding property (Gymnasium 1.x dropped ``__getattr__``
  forwarding, upstream reads the attribute through the wrapper);
- ``OnlineTrainer.eval``: runs with the adapter in eval mode, writes one EvalRecord and saves the agent;
- ``OnlineTrainer.train``: tells the session which trainer runs (for the final evaluation);
- ``Logger.log``: mirrors every train/eval record into the run directory;
- ``Logger.finish``: first the final evaluation at the budget (when upstream's last one came earlier)
  and the agent saved as ``checkpoints/final.pt``, whether or not wandb is enabled.

``PATCH_POINTS`` lists what these hooks rely on in upstream's source; ``missing_patch_points`` checks a
clone for them by reading its files (no import, so it runs on a CPU without upstream's dependencies).
"""

from __future__ import annotations

import ast
import functools
import importlib
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from baselines.tdmpc2.session import Session

# Upstream's top-level module names (its tdmpc2/ folder is the import root); see forget_upstream_modules.
UPSTREAM_MODULES = ("common", "envs", "trainer", "tdmpc2", "train", "evaluate")


@dataclass(frozen=True)
class PatchPoint:
    """A function, class or method in one of upstream's files, and the calls it must make."""

    file: str  # relative to the code dir (upstream's tdmpc2/ folder)
    name: str  # "make_env", "OnlineTrainer.train", ...
    calls: tuple[str, ...] = ()  # dotted callees that must appear in its body, e.g. "self.logger.finish"


@dataclass(frozen=True)
class ImportPoint:
    """``from <module> import <name>`` at the top level of one of upstream's files."""

    file: str
    module: str
    name: str


PATCH_POINTS: tuple[PatchPoint | ImportPoint, ...] = (
    PatchPoint("envs/__init__.py", "make_env"),
    PatchPoint("envs/wrappers/tensor.py", "TensorWrapper"),
    PatchPoint("trainer/online_trainer.py", "OnlineTrainer.eval"),
    # the final evaluation runs inside Logger.finish, which must be the loop's last call, after eval
    PatchPoint("trainer/online_trainer.py", "OnlineTrainer.train", calls=("self.eval", "self.logger.finish")),
    PatchPoint("common/logger.py", "Logger.log"),
    PatchPoint("common/logger.py", "Logger.finish"),
    PatchPoint("tdmpc2.py", "TDMPC2.save"),
    PatchPoint("train.py", "train", calls=("make_env",)),
    # train.py binds these names at import, after install() patched them: the patched objects are used
    ImportPoint("train.py", "envs", "make_env"),
    ImportPoint("train.py", "trainer.online_trainer", "OnlineTrainer"),
    ImportPoint("train.py", "common.logger", "Logger"),
)


class UpstreamMismatch(SystemExit):
    """The clone lacks something the hooks rely on; the message names it."""


def _find(tree: ast.Module, dotted: str) -> ast.AST | None:
    node: ast.AST | None = tree
    for part in dotted.split("."):
        body = getattr(node, "body", [])
        node = next(
            (
                n
                for n in body
                if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and n.name == part
            ),
            None,
        )
        if node is None:
            return None
    return node


def _callees(node: ast.AST) -> set[str]:
    return {ast.unparse(n.func) for n in ast.walk(node) if isinstance(n, ast.Call)}


def missing_patch_points(
    code_dir: str | Path, points: tuple[PatchPoint | ImportPoint, ...] = PATCH_POINTS
) -> list[str]:
    """What of ``points`` the upstream code in ``code_dir`` lacks, one line each (empty: all there)."""
    code_dir = Path(code_dir)
    trees: dict[str, ast.Module | None] = {}
    missing = []
    for point in points:
        if point.file not in trees:
            path = code_dir / point.file
            trees[point.file] = ast.parse(path.read_text(), str(path)) if path.is_file() else None
        tree = trees[point.file]
        if tree is None:
            missing.append(f"{point.file}: no such file")
        elif isinstance(point, ImportPoint):
            if not any(
                isinstance(n, ast.ImportFrom) and n.module == point.module and point.name in {a.name for a in n.names}
                for n in tree.body
            ):
                missing.append(f"{point.file}: no top-level 'from {point.module} import {point.name}'")
        elif (node := _find(tree, point.name)) is None:
            missing.append(f"{point.file}: no {point.name}")
        else:
            absent = [c for c in point.calls if c not in _callees(node)]
            if absent:
                missing.append(f"{point.file}: {point.name} does not call {', '.join(absent)}")
    return missing


def check_patch_points(code_dir: str | Path) -> None:
    """Raise ``UpstreamMismatch`` naming every patch point ``code_dir`` lacks."""
    missing = missing_patch_points(code_dir)
    if missing:
        raise UpstreamMismatch(
            f"the TD-MPC2 code in {code_dir} lacks what the launcher patches (baselines/tdmpc2/patches.py):\n  "
            + "\n  ".join(missing)
        )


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
    original_eval, original_train = trainer_cls.eval, trainer_cls.train

    @functools.wraps(original_eval)
    def eval(self: Any) -> Any:
        return session.evaluate(self, original_eval)

    @functools.wraps(original_train)
    def train(self: Any) -> Any:
        session.trainer = self
        return original_train(self)

    trainer_cls.eval = eval
    trainer_cls.train = train


def patch_logger(logger_cls: type, session: Session) -> None:
    original_log, original_finish = logger_cls.log, logger_cls.finish

    @functools.wraps(original_log)
    def log(self: Any, d: Any, category: str = "train") -> Any:
        result = original_log(self, d, category)
        session.mirror_log(d, category)
        return result

    @functools.wraps(original_finish)
    def finish(self: Any, agent: Any = None) -> Any:
        session.finish_training(self, agent)
        return original_finish(self, agent)

    logger_cls.log = log
    logger_cls.finish = finish


def install(code_dir: Path, session: Session) -> None:
    """Check ``code_dir`` for the patch points, import upstream's modules from it (first on ``sys.path``), patch."""
    code_dir = code_dir.resolve()
    check_patch_points(code_dir)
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
