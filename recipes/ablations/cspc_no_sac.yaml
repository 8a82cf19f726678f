# CSPC-SAC: CSPC without its SAC agent: PPO is the top of the hierarchy and transfers to CEM.
# With no off-policy agent there is no replay learner; the memories are unused.
extends: ../cspc_own_walker2d.yaml
name: cspc_no_sac_walker2d
method: CSPC-SAC
coop:
  global_agent: ppo
  order: [cem, ppo]
  warmup_steps: 0
  transfers: [{src: ppo, dst: cem, member: 1}]
agents:  # an agents section replaces the parent's whole list
  ppo: {type: ppo, rollout_steps: 1000, epochs: 80, value_epochs: 80, target_kl: 0.01, pi_lr: 0.0003, vf_lr: 0.001}
  cem: {type: cem, pop_size: 10, parents: 5, sigma_init: 0.001, damp: 0.001, damp_limit: 0.00001}
