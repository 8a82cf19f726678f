name: cspc_reference_ant_paperobs
method: CSPC-ref
env: chdrl/AntPaper-v5
seed: 1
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
  bias_init: zero
eval:
  episodes: 5
  every: 10000
  max_episode_steps: null
  same_start_states: true
  sampled_agents:
  - sac
  - ppo
  heldout_episodes: 20
  max_from: first_iteration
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
    update_after: 0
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
    rollouts: reset
    time_limit: terminal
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
    first_policy: random
    action_map: clip
coop:
  global_agent: sac
  order:
  - cem
  - ppo
  - sac
  warmup_steps: 50000
  iteration_steps: 5000
  gap: 100.0
  transfers:
  - src: sac
    dst: ppo
    member: null
    value: true
  - src: sac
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
  reinject: true
  turns: reference
  turn_cap: 10000
  warmup_turn_steps: 10000
  update_timing: after_local_turn
  reset_optimizers: false
  own_turn: episodes
  worker: true
  backend: process
  worker_timeout_s: 60.0
