"""Imports flow one way (issue 20, item 7): read from the source, so a function-local import counts too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2] / "packages"
AGENT = ROOT / "sold-agent" / "src" / "sold_agent"
ENVS = ROOT / "sold-envs" / "src" / "sold_envs"


def imported(path: Path) -> set[str]:
    """Every module a file imports, wherever the import statement sits (TYPE_CHECKING blocks included)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


@pytest.mark.parametrize(
    ("module", "forbidden"),
    [
        ("train/autoencoder_init.py", "sold_agent.train.loop"),
        ("train/run.py", "sold_agent.train.loop"),
        ("train/run.py", "sold_agent.train.autoencoder_init"),
        ("train/pretrain_savi.py", "sold_agent.train.pretrain_target"),
        ("train/pretrain_savi.py", "sold_agent.train.pretrained"),
        ("train/pretrain_cnn.py", "sold_agent.train.pretrain_target"),
        ("train/pretrain_target.py", "sold_agent.train.pretrain_savi"),
        ("train/pretrain_target.py", "sold_agent.train.pretrain_cnn"),
    ],
)
def test_agent_modules_do_not_import_back(module, forbidden):
    assert forbidden not in imported(AGENT / module)


def test_the_building_blocks_of_sold_envs_know_nothing_of_the_tasks():
    for path in sorted((ENVS / "core").glob("*.py")):
        assert not any(m.startswith("sold_envs.tasks") for m in imported(path)), path.name


def test_envs_know_nothing_of_the_agent():
    for path in sorted(ENVS.rglob("*.py")):
        assert not any(m.startswith("sold_agent") for m in imported(path)), path
