# A2C alone on Pendulum-v1: a cheap, minutes-long counterpart of recipes/a2c_hopper.yaml.
name: a2c_pendulum
method: A2C
env: Pendulum-v1
seed: 0
total_steps: 10000
network: {hidden: [64, 64], activation: relu}
eval: {episodes: 5, every: 1000}
checkpoint: {every: null}
agents:
  a2c: {type: a2c, rollout_steps: 64}
