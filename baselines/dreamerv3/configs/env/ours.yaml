# Our suite's envs for SheepRL (baselines.md §2.2): any registered id, e.g. env.id=SOLD/PickDistinct-v0.
defaults:
  - default
  - _self_

id: SOLD/ReachSpecific-v0
num_envs: 1
sync_env: True
screen_size: 64          # our observations are 64x64 already: the resize is a no-op
action_repeat: 1         # the env repeats actions x2 itself (B1)
max_episode_steps: -1    # the env truncates; no second time limit
frame_stack: 1           # DreamerV3 stacks no frames
grayscale: False
capture_video: False     # videos come from our evaluation

wrapper:
  _target_: baselines.dreamerv3.env.make_env
  env_id: ${env.id}
  rank: 0                # present so that SheepRL passes its rank + vector-env index (the recorder's worker)
  run_dir: null          # our results folder; set by baselines.dreamerv3.train
  num_envs: ${env.num_envs}
  env_kwargs: {}
