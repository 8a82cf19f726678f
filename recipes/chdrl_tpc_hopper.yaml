# TPC: a CHDRL instance with TD3 as the global off-policy agent, PPO and CEM local (Section 4: "other off-policy
# agents, e.g. TD3, are applicable"). Everything else is recipes/cspc_hopper.yaml (the paper's settings); TD3's
# own settings are recipes/td3_hopper.yaml's (the TD3 paper's).
extends: cspc_hopper.yaml
name: chdrl_tpc_hopper
method: TPC
coop:
  global_agent: td3
  order: [cem, ppo, td3]
  transfers:                           # CSPC's arrows
    - {src: td3, dst: ppo}             # mu_phi only: TD3 has no V(s)
    - {src: td3, dst: cem, member: 0}
    - {src: ppo, dst: cem, member: 1}
agents:  # an agents section replaces the parent's whole list
  td3: {type: td3, lr: 0.001, batch_size: 100, polyak: 0.995, policy_noise: 0.2, noise_clip: 0.5, policy_delay: 2,
        exploration_noise: 0.1, random_steps: 1000, update_after: 1000}
  ppo: {type: ppo, rollout_steps: 1000, epochs: 80, value_epochs: 80, target_kl: 0.01, pi_lr: 0.0003, vf_lr: 0.001}
  cem: {type: cem, pop_size: 10, parents: 5, sigma_init: 0.001, damp: 0.001, damp_limit: 0.00001}
