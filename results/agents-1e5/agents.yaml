# The runs of the new agents: each alone (TD3, A2C on Hopper-v5; CMA-ES on Swimmer-v5) and each new CHDRL
# instance (TPC: TD3 + PPO + CEM; SAC + A2C + CMA-ES), 1e5 summed env steps, seed 0.
#   chdrl study results/agents-1e5/agents.yaml --jobs 2 --checkpoint-dir DIR
recipes:
  - ../../recipes/td3_hopper.yaml
  - ../../recipes/a2c_hopper.yaml
  - ../../recipes/cmaes_swimmer.yaml
  - ../../recipes/chdrl_tpc_hopper.yaml
  - ../../recipes/chdrl_sac_a2c_cmaes_hopper.yaml
seeds: [0]
total_steps: 100000
overrides: [eval.every=10000]
out: .
