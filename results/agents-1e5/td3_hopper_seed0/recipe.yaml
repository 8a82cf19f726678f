name: td3_hopper
method: TD3
env: Hopper-v5
seed: 0
total_steps: 100000
threads: auto
flush_denormal: true
device: cpu
run_dir: runs
diagnostics: true
network:
  hidden:
  - 400
  - 300
  activation: relu
eval:
  episodes: 5
  every: 10000
  max_episode_steps: null
  same_start_states: true
memory:
  global_capacity: 1000000
  local_capacity: 20000
  p_local: 0.3
  min_local: 10000
  use_local: true
  share_global: true
  local_during_warmup: false
  storage: memory
checkpoint:
  every: 50000
  keep: 2
loggers: []
agents:
  td3:
    type: td3
    hidden: null
    lr: 0.001
    batch_size: 100
    gamma: 0.99
    polyak: 0.995
    policy_noise: 0.2
    noise_clip: 0.5
    policy_delay: 2
    exploration_noise: 0.1
    random_steps: 1000
    update_after: 1000
    updates_per_step: 1.0
    frames_per_batch: 1
    loss_function: l2
    fused_adam: true
coop: null
