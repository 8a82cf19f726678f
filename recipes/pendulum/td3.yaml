# TD3 alone on Pendulum-v1: a cheap, minutes-long counterpart of recipes/td3_hopper.yaml.
name: td3_pendulum
method: TD3
env: Pendulum-v1
seed: 0
total_steps: 10000
network: {hidden: [64, 64], activation: relu}
eval: {episodes: 5, every: 1000}
memory: {global_capacity: 100000}
checkpoint: {every: null}
agents:
  td3: {type: td3, lr: 0.001, batch_size: 100, random_steps: 1000, update_after: 1000}
