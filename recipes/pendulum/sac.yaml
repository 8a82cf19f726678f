# SAC alone on Pendulum-v1: a cheap, minutes-long counterpart of recipes/sac_hopper.yaml.
name: sac_pendulum
method: SAC
env: Pendulum-v1
seed: 0
total_steps: 10000
network: {hidden: [64, 64], activation: relu}
eval: {episodes: 5, every: 1000}
memory: {global_capacity: 100000}
checkpoint: {every: null}
agents:
  sac: {type: sac, variant: value, lr: 0.001, batch_size: 100, polyak: 0.995, alpha: 0.2,
        random_steps: 1000, update_after: 500}
