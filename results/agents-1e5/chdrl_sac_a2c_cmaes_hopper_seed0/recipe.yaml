name: chdrl_sac_a2c_cmaes_hopper
method: SAC-A2C-CMAES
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
  cmaes:
    type: cmaes
    hidden: null
    pop_size: 10
    sigma_init: 0.0316
    diagonal: true
    eval_workers: 1
coop:
  global_agent: sac
  order:
  - cmaes
  - a2c
  - sac
  warmup_steps: 50000
  iteration_steps: 10000
  gap: 100.0
  transfers:
  - src: sac
    dst: a2c
    member: null
    value: true
  - src: sac
    dst: cmaes
    member: 0
    value: true
  - src: a2c
    dst: cmaes
    member: 1
    value: true
  cooperative_exploration: true
  global_updates: all_steps
  transfer_after_warmup: true
  worker: true
  backend: process
