"""SOLD env throughput against gymnasium-robotics' FetchPickAndPlaceDense-v4, printed as a table.

Usage: python benchmarks/env_throughput.py [--steps N] [--repeats R] [--fast-render] [--json FILE]
(the same as `sold-envs bench`). See sold_envs/bench.py for what is measured.
"""

from sold_envs.bench import main

if __name__ == "__main__":
    raise SystemExit(main())
