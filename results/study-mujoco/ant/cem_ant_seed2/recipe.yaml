name: cem_ant
method: CEM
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
coop: null
