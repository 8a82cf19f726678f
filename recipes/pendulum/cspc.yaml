# CSPC on Pendulum-v1: recipes/cspc_hopper.yaml scaled to a budget of minutes
# (T_g 2000, T 1000 with 200-step episodes; f = 100, p = 0.3 as in the paper).
name: cspc_pendulum
method: CSPC
env: Pendulum-v1
seed: 0
total_steps: 10000
network: {hidden: [64, 64], activation: relu}
eval: {episodes: 5}
memory: {global_capacity: 100000, local_capacity: 4000, p_local: 0.3, min_local: 1000}
checkpoint: {every: null}
coop:
  global_agent: sac
  order: [cem, ppo, sac]
  warmup_steps: 2000
  iteration_steps: 1000
  gap: 100
  transfers:
    - {src: sac, dst: ppo}
    - {src: sac, dst: cem, member: 0}
    - {src: ppo, dst: cem, member: 1}
agents:
  sac: {type: sac, variant: value, lr: 0.001, batch_size: 100, polyak: 0.995, alpha: 0.2,
        random_steps: 1000, update_after: 500}
  ppo: {type: ppo, rollout_steps: 1000, epochs: 80, value_epochs: 80, target_kl: 0.01, pi_lr: 0.0003, vf_lr: 0.001}
  cem: {type: cem, pop_size: 10, parents: 5, sigma_init: 0.001, damp: 0.001, damp_limit: 0.00001}
