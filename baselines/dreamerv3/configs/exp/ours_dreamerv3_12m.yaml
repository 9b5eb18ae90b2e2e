# @package _global_
# DreamerV3 of the Nature paper through SheepRL 0.8.4, 12M preset (B1; the paper's DreamerV3 baseline),
# on our envs. A GPU workload: pass fabric.accelerator=cuda. Set by baselines.dreamerv3.train:
# env.id, seed, algo.total_steps, env.wrapper.run_dir, log_root, root_dir, run_name.

defaults:
  - dreamer_v3_5
  - override /algo: dreamer_v3_5_12M
  - override /env: ours
  - _self_

env:
  num_envs: 1            # dreamer_v3_5 sets 16 (Atari): one env, our choice

algo:
  total_steps: 500_000   # policy steps = 1M simulator steps at our repeat of 2
  cnn_keys:
    encoder: [rgb]
  mlp_keys:
    encoder: []
  learning_starts: 1024
  replay_ratio: 0.5      # the official train_ratio 512 / (batch 16 x sequence 64)
  run_test: False        # SheepRL's test plays one episode without success; ours evaluates every checkpoint

buffer:
  size: 1_000_000
  memmap: True           # 1M steps x 64*64*3 bytes = 12 GB
  checkpoint: False

checkpoint:
  every: 1500            # policy steps: 3,000 simulator steps, the protocol's evaluation interval
  keep_last: 2

metric:
  log_every: 5000

fabric:
  callbacks:
    - _target_: baselines.dreamerv3.callback.EvalCheckpointCallback
      run_dir: ${env.wrapper.run_dir}
      n_episodes: 5      # sold_envs.protocol.EVAL_EPISODES
      keep_last: ${checkpoint.keep_last}
      memmap_buffer: ${checkpoint.memmap_buffer}
