# CMA-ES alone on Swimmer-v5 (pycma's sep-CMA-ES over mu_phi's ~1.2e5 parameters), set like recipes/cem_swimmer.yaml
# so the two population agents are compared at the same cost: the paper's 4e6 steps, a population of 10 and the
# initial spread of CEM-RL's sepCEM (CEM-RL, Pourchot & Sigaud, 2019). sepCEM's sigma_init 1e-3 is a VARIANCE,
# so its members start at a std of sqrt(1e-3) = 0.0316; pycma's sigma0 is a std, hence 0.0316 here (a first
# version set 1e-3, a 32x smaller spread: flat at -14 over 1e5 steps). pycma's own default population for
# this dimension would be 4 + 3 ln n = 39; everything else is pycma's default but the CSA step size (see
# chdrl/agents/cmaes.py).
name: cmaes_swimmer
method: CMA-ES
env: Swimmer-v5
seed: 0
total_steps: 4000000
network: {hidden: [400, 300], activation: relu}
eval: {episodes: 5, every: 20000}
agents:
  cmaes:
    type: cmaes
    pop_size: 10
    sigma_init: 0.0316     # std; = sqrt(sepCEM's initial variance 1e-3)
    diagonal: true         # sep-CMA-ES: a full covariance of 1.2e5 parameters cannot be stored
