"""TD-MPC2 baseline (decision B2): an adapter and a launcher for the official code, never a copy of it.

``adapter`` speaks TD-MPC2's environment protocol around a sold-envs Gymnasium env; ``launch`` runs an
unmodified clone of nicklashansen/tdmpc2 at ``UPSTREAM_COMMIT`` with that adapter and writes the shared
results schema (``sold_envs.protocol``). See README.md and baselines.md §3.
"""

from pathlib import Path

UPSTREAM_REPO = "https://github.com/nicklashansen/tdmpc2"


def upstream_commit() -> str:
    """The upstream commit this adapter is pinned to (the one line of ``UPSTREAM_COMMIT``)."""
    return (Path(__file__).with_name("UPSTREAM_COMMIT")).read_text().strip()
