# @package _global_
# CI ONLY, never a result: SheepRL's DreamerV3 with the 1M model, batch 2 x 16 and a few hundred steps,
# to check that the real training loop runs on our envs and writes the results schema (baselines.md §2.4).

defaults:
  - ours_dreamerv3_12m
  - override /algo: dreamer_v3_5_1M
  - _self_

algo:
  total_steps: 200
  per_rank_batch_size: 2
  per_rank_sequence_length: 16
  learning_starts: 64

buffer:
  size: 1000
  memmap: False

checkpoint:
  every: 100

metric:
  log_every: 100

fabric:
  callbacks:
    - _target_: baselines.dreamerv3.callback.EvalCheckpointCallback
      run_dir: ${env.wrapper.run_dir}
      n_episodes: 2
      keep_last: ${checkpoint.keep_last}
      memmap_buffer: ${checkpoint.memmap_buffer}
