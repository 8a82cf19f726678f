# Separable CEM alone on Swimmer-v5 (CEM-RL's sepCEM, the reference CSPC's CEM). Paper: 4e6 steps.
name: cem_swimmer
method: CEM
env: Swimmer-v5
seed: 0
total_steps: 4000000
network: {hidden: [400, 300], activation: relu}
eval: {episodes: 5, every: 20000}
agents:
  cem:
    type: cem
    pop_size: 10
    parents: 5
    sigma_init: 0.001
    damp: 0.001
    damp_limit: 0.00001
    damp_tau: 0.95
    antithetic: true
    elitism: false
