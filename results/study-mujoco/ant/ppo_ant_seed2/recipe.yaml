name: ppo_ant
method: PPO
env: Ant-v5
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
eval:
  episodes: 5
  every: 10000
  max_episode_steps: null
  same_start_states: true
  sampled_agents: []
  heldout_episodes: 20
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
coop: null
