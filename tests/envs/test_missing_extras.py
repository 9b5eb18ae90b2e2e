"""Making a wrapper id without its extra raises an error that names the pip command; the import works."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import pytest


@pytest.mark.parametrize(
    "env_id, module, extra",
    [("SOLD/DMC-CartpoleBalance-v0", "dm_control", "dmc"), ("SOLD/MW-Hammer-v0", "metaworld", "metaworld")],
)
def test_missing_extra_names_the_pip_command(monkeypatch, env_id, module, extra):
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` fail, installed or not
    with pytest.raises(gymnasium.error.DependencyNotInstalled, match=rf"pip install 'sold-envs\[{extra}\]'"):
        gymnasium.make(env_id)


def test_import_without_extras_registers_the_wrapper_ids():
    code = (
        "import sys; sys.modules['dm_control'] = None; sys.modules['metaworld'] = None\n"
        "import sold_envs, gymnasium\n"
        "print(all(i in gymnasium.registry for i in ['SOLD/DMC-v0', 'SOLD/MW-v0', 'SOLD/MW-Hammer-v0']))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "True"
