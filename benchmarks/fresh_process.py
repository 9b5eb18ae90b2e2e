"""Run one benchmark case in a fresh Python process (peak memory is per process) and read its JSON line."""

from __future__ import annotations

import json
import subprocess
import sys


def run_in_fresh_process(script: str, case: str, reps: int, threads: int) -> dict | str:
    """``python script --case CASE --reps R --threads T`` -> the JSON dict it prints last, or why it failed."""
    command = [sys.executable, script, "--case", case, "--reps", str(reps), "--threads", str(threads)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        lines = done.stderr.strip().splitlines()
        return "killed (out of memory?)" if done.returncode < 0 or not lines else lines[-1]
    return json.loads(done.stdout.strip().splitlines()[-1])
