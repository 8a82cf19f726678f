# PPO alone on Pendulum-v1: a cheap, minutes-long counterpart of recipes/ppo_hopper.yaml.
name: ppo_pendulum
method: PPO
env: Pendulum-v1
seed: 0
total_steps: 10000
network: {hidden: [64, 64], activation: relu}
eval: {episodes: 5, every: 1000}
checkpoint: {every: null}
agents:
  ppo: {type: ppo, rollout_steps: 1000, epochs: 80, value_epochs: 80, target_kl: 0.01, pi_lr: 0.0003, vf_lr: 0.001}
