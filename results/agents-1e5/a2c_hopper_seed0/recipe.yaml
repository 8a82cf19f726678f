name: a2c_hopper
method: A2C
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
  a2c:
    type: a2c
    hidden: null
    rollout_steps: 64
    gamma: 0.99
    lam: 0.95
    pi_lr: 0.0003
    vf_lr: 0.0003
    critic_coeff: 0.25
    entropy_coeff: 0.0
    log_std_init: 0.0
    max_grad_norm: null
coop: null
