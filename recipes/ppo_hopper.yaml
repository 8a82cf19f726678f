# PPO alone on Hopper-v5, SpinningUp-style (the reference CSPC's PPO).
name: ppo_hopper
method: PPO
env: Hopper-v5
seed: 0
total_steps: 1000000
network: {hidden: [400, 300], activation: relu}
eval: {episodes: 5, every: 10000}
agents:
  ppo:
    type: ppo
    rollout_steps: 1000
    epochs: 80
    value_epochs: 80
    minibatch_size: null   # full batch
    target_kl: 0.01
    clip: 0.2
    gamma: 0.99
    lam: 0.97
    pi_lr: 0.0003
    vf_lr: 0.001
