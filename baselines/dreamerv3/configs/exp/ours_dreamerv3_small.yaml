# @package _global_
# The `small` tier: SheepRL's smallest stock DreamerV3 size (dreamer_v3_5_1M) with the stock batch of
# 16 x 64 and everything else as the paper tier (ours_dreamerv3_12m). The CPU peer of SOLD's `small`
# preset (results/dreamerv3_cpu/); budgets are set per run with --env-steps.

defaults:
  - ours_dreamerv3_12m
  - override /algo: dreamer_v3_5_1M
  - _self_
