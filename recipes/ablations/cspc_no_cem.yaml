# CSPC-CEM: CSPC without its CEM agent (SAC global, PPO local).
extends: ../cspc_own_walker2d.yaml
name: cspc_no_cem_walker2d
method: CSPC-CEM
coop:
  order: [ppo, sac]
  transfers: [{src: sac, dst: ppo}]
agents:  # an agents section replaces the parent's whole list
  sac: {type: sac, variant: value, lr: 0.001, batch_size: 100, polyak: 0.995, alpha: 0.2, random_steps: 10000,
        compile: default}
  ppo: {type: ppo, rollout_steps: 1000, epochs: 80, value_epochs: 80, target_kl: 0.01, pi_lr: 0.0003, vf_lr: 0.001}
