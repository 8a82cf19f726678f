name: sac_ant_paperobs
method: SAC
env: chdrl/AntPaper-v5
seed: 2
total_steps: 300000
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
  bias_init: default
eval:
  episodes: 5
  every: 10000
  max_episode_steps: null
  same_start_states: true
  sampled_agents: []
  heldout_episodes: 20
  max_from: start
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
  sac:
    type: sac
    hidden: null
    variant: value
    lr: 0.001
    batch_size: 100
    gamma: 0.99
    polyak: 0.995
    alpha: 0.2
    auto_alpha: false
    random_steps: 10000
    update_after: 1000
    updates_per_step: 1.0
    frames_per_batch: 1
    log_std_min: -20.0
    log_std_max: 2.0
    log_std_bound: tanh
    q_batch: full
    loss_function: l2
    impl: lean
    precision: float32
    compile: default
    fused_adam: true
coop: null
