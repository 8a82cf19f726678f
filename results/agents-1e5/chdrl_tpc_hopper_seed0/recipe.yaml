name: chdrl_tpc_hopper
method: TPC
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
  ppo:
    type: ppo
    hidden: null
    rollout_steps: 1000
    epochs: 80
    value_epochs: 80
    minibatch_size: null
    target_kl: 0.01
    clip: 0.2
    gamma: 0.99
    lam: 0.97
    value_target: reward_to_go
    pi_lr: 0.0003
    vf_lr: 0.001
    entropy_coeff: 0.0
    log_std_init: -0.5
    max_grad_norm: null
  cem:
    type: cem
    hidden: null
    pop_size: 10
    parents: 5
    sigma_init: 0.001
    damp: 0.001
    damp_limit: 1.0e-05
    damp_tau: 0.95
    antithetic: true
    elitism: false
    eval_workers: 1
coop:
  global_agent: td3
  order:
  - cem
  - ppo
  - td3
  warmup_steps: 50000
  iteration_steps: 10000
  gap: 100.0
  transfers:
  - src: td3
    dst: ppo
    member: null
    value: true
  - src: td3
    dst: cem
    member: 0
    value: true
  - src: ppo
    dst: cem
    member: 1
    value: true
  cooperative_exploration: true
  global_updates: all_steps
  transfer_after_warmup: true
  worker: true
  backend: process
