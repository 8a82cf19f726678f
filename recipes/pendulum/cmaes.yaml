# CMA-ES (separable) alone on Pendulum-v1: a cheap, minutes-long counterpart of recipes/cmaes_swimmer.yaml.
name: cmaes_pendulum
method: CMA-ES
env: Pendulum-v1
seed: 0
total_steps: 10000
network: {hidden: [64, 64], activation: relu}
eval: {episodes: 5, every: 1000}
checkpoint: {every: null}
agents:
  cmaes: {type: cmaes, pop_size: 10, sigma_init: 0.0316, diagonal: true}
