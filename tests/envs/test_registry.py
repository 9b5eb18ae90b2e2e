"""Registration on import, cheap imports, helpful errors for unknown ids, the MUJOCO_GL rule."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium
import pytest

import sold_envs
from sold_envs._gl import apply_mujoco_gl_default

EXPECTED = {
    "SOLD/ReachSpecific-v0",
    "SOLD/ReachSpecificRelative-v0",
    "SOLD/PushSpecific-v0",
    "SOLD/PickSpecific-v0",
    "SOLD/ReachDistinct-v0",
    "SOLD/ReachDistinctGroups-v0",
    "SOLD/PushDistinct-v0",
    "SOLD/PickDistinct-v0",
}


def _python(code: str, **env: str) -> str:
    environ = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY")}
    environ.update(env)
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environ, check=True)
    return result.stdout.strip()


def test_the_eight_ids_are_registered():
    assert {t.id for t in sold_envs.list_tasks()} == EXPECTED
    assert EXPECTED <= set(gymnasium.registry)
    assert set(sold_envs.registered_ids()) >= EXPECTED


def test_import_registers_without_importing_mujoco():
    out = _python(
        "import sys, sold_envs, gymnasium; print('mujoco' in sys.modules, 'SOLD/PickDistinct-v0' in gymnasium.registry)"
    )
    assert out == "False True"


def test_make_without_import_through_module_prefix(make_env):
    env = make_env("sold_envs:SOLD/ReachSpecific-v0")
    assert env.observation_space.shape == (64, 64, 3)


@pytest.mark.parametrize("bad", ["SOLD/PickDistnct-v0", "SOLD/Nope-v0", "PickDistinct-v0", "SOLD/PickDistinct-v9"])
def test_unknown_id_lists_the_valid_ones(bad):
    with pytest.raises(sold_envs.UnknownEnvError) as error:
        sold_envs.make(bad)
    message = str(error.value)
    assert bad in message
    assert all(env_id in message for env_id in EXPECTED)


def test_close_match_is_suggested():
    with pytest.raises(sold_envs.UnknownEnvError, match="Did you mean 'SOLD/PickDistinct-v0'"):
        sold_envs.make("SOLD/PickDistnct-v0")


def test_mujoco_gl_rule_unit():
    env: dict[str, str] = {}
    assert apply_mujoco_gl_default(env) == "egl"
    env = {"MUJOCO_GL": "osmesa"}
    assert apply_mujoco_gl_default(env) == "osmesa"
    env = {"MUJOCO_GL": ""}
    assert apply_mujoco_gl_default(env) == ""  # set, even if empty: the user's choice
    env = {"DISPLAY": ":0"}
    assert apply_mujoco_gl_default(env) is None and "MUJOCO_GL" not in env


def test_mujoco_gl_rule_at_import():
    code = "import os, sold_envs; print(os.environ.get('MUJOCO_GL'))"
    assert _python(code) == "egl"
    assert _python(code, MUJOCO_GL="osmesa") == "osmesa"
    assert _python(code, DISPLAY=":99") == "None"


def test_importing_mujoco_first_gives_a_clear_error():
    code = (
        "import mujoco, sold_envs, gymnasium\n"
        "env = gymnasium.make('SOLD/ReachSpecific-v0')\n"
        "try:\n    env.reset()\nexcept RuntimeError as e:\n    print(e)\n"
    )
    assert "import sold_envs first" in _python(code)
