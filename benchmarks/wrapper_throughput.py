"""dm_control and Meta-World pixel wrappers against the stock pixel paths, printed as a table.

Usage: python benchmarks/wrapper_throughput.py [--steps N] [--repeats R] [--suites metaworld dmc]
(needs sold-envs[dmc,metaworld]). See sold_envs/suites/bench.py for what is measured.
"""

from sold_envs.suites.bench import main

if __name__ == "__main__":
    raise SystemExit(main())
