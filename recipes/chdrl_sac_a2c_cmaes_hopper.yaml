# SAC-A2C-CMAES: a CHDRL instance with SAC global, A2C as the on-policy and CMA-ES as the population agent
# (Section 4: any off-policy, on-policy and gradient-free agents). Everything else is recipes/cspc_hopper.yaml
# (the paper's settings, SAC's included); A2C is recipes/a2c_hopper.yaml's (TorchRL's), CMA-ES
# recipes/cmaes_swimmer.yaml's.
extends: cspc_hopper.yaml
name: chdrl_sac_a2c_cmaes_hopper
method: SAC-A2C-CMAES
coop:
  global_agent: sac
  order: [cmaes, a2c, sac]
  transfers:                             # CSPC's arrows
    - {src: sac, dst: a2c}               # mu_phi and V(s)
    - {src: sac, dst: cmaes, member: 0}
    - {src: a2c, dst: cmaes, member: 1}
agents:  # an agents section replaces the parent's whole list
  sac: {type: sac, variant: value, lr: 0.001, batch_size: 100, polyak: 0.995, alpha: 0.2, random_steps: 10000,
        compile: default}   # torch.compile of SAC's loss (falls back to eager with a warning)
  a2c: {type: a2c, rollout_steps: 64, gamma: 0.99, lam: 0.95, pi_lr: 0.0003, vf_lr: 0.0003, critic_coeff: 0.25,
        entropy_coeff: 0.0, log_std_init: 0.0}
  cmaes: {type: cmaes, pop_size: 10, sigma_init: 0.0316, diagonal: true}
