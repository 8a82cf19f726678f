# CSPC-PPO: CSPC without its PPO agent (SAC global, CEM local).
extends: ../cspc_own_walker2d.yaml
name: cspc_no_ppo_walker2d
method: CSPC-PPO
coop:
  order: [cem, sac]
  transfers: [{src: sac, dst: cem, member: 0}]
agents:
  sac: {type: sac, variant: value, lr: 0.001, batch_size: 100, polyak: 0.995, alpha: 0.2, random_steps: 10000,
        compile: default}
  cem: {type: cem, pop_size: 10, parents: 5, sigma_init: 0.001, damp: 0.001, damp_limit: 0.00001}
