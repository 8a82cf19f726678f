# CEM alone on Pendulum-v1: a cheap, minutes-long counterpart of recipes/cem_hopper.yaml.
name: cem_pendulum
method: CEM
env: Pendulum-v1
seed: 0
total_steps: 10000
network: {hidden: [64, 64], activation: relu}
eval: {episodes: 5, every: 1000}
checkpoint: {every: null}
agents:
  cem: {type: cem, pop_size: 10, parents: 5, sigma_init: 0.001, damp: 0.001, damp_limit: 0.00001}
