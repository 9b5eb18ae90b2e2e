"""Load a ``sold-agent train`` run for the results modules that play it (issues 18 and 19).

``load_state_run`` takes state-slot runs only (``actor_variance``, ``bc_offline``, ``decoy_reward`` read the
state slots); ``load_played_run`` takes any run and gives it an env that renders where its agent reads frames
(``ending_kinds``, ``handoff_eval``, which only play the actor). For modules run with
``python -m results.<name>``; the scripts run as
files (``state_diagnosis.py``, ``actor_attention.py``) cannot import the ``results`` package and keep their
own few lines.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sold_agent import envs
from sold_agent.train.evaluate import load_agent


def load_state_run(run: Path) -> tuple[Any, dict[str, Any], Any]:
    """-> (the agent of RUN's checkpoints/latest.pt, its config, a new env of its task with the agent attached);
    the caller closes the env, which renders no observation (R22; its episodes are the same). Exits with a
    message for a run that is not on state slots."""
    agent, config = load_agent(run)
    if config["learn"]["autoencoder"] != "state":
        raise SystemExit(f"{run} is not a state-slot run (--autoencoder state)")
    return agent, config, _attached_env(agent, config)


def load_played_run(run: Path) -> tuple[Any, dict[str, Any], Any]:
    """-> (the agent of RUN's checkpoints/latest.pt, its config, a new env of its task with the agent attached)
    for a run on any slots: the env renders frames unless the agent is on state slots (R22). The caller closes
    the env."""
    agent, config = load_agent(run)
    return agent, config, _attached_env(agent, config)


def _attached_env(agent: Any, config: dict[str, Any]) -> Any:
    """A new env of the run's task with the agent attached; without frames for state slots (R22: the state
    agent reads info, never the frames)."""
    state = config["learn"]["autoencoder"] == "state"
    env = envs.make_env(config["env"], **({"pixels": False} if state else {}))
    agent.attach_env(env)
    return env
