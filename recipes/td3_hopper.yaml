# TD3 alone on Hopper-v5, with the TD3 paper's settings (Fujimoto et al., 2018, "Addressing Function
# Approximation Error in Actor-Critic Methods"; its code github.com/sfujim/TD3 reproduces the paper:
# main.py's defaults, run_experiments.sh for Hopper's random start steps).
name: td3_hopper
method: TD3
env: Hopper-v5
seed: 0
total_steps: 1000000       # paper: 1e6 steps
network: {hidden: [400, 300], activation: relu}  # paper: 400-300 ReLU actor and critics (also CSPC's size)
eval: {episodes: 5, every: 5000}  # paper: every 5000 steps (over 10 episodes; 5 here, the CHDRL paper's score)
memory: {global_capacity: 1000000}  # paper: a replay buffer of 1e6
agents:
  td3:
    type: td3
    lr: 0.001              # paper: Adam, 1e-3 for the actor and both critics
    batch_size: 100        # paper: mini-batches of 100
    gamma: 0.99            # paper
    polyak: 0.995          # paper: tau = 0.005
    policy_noise: 0.2      # paper: target policy smoothing N(0, 0.2) ...
    noise_clip: 0.5        # ... clipped to (-0.5, 0.5)
    policy_delay: 2        # paper: d = 2
    exploration_noise: 0.1 # paper: N(0, 0.1) added to the actor's action
    random_steps: 1000     # sfujim/TD3 run_experiments.sh: 1000 uniform random steps on Hopper (1e4 on HalfCheetah, Ant)
    update_after: 1000     # SpinningUp TD3's update_after (the TD3 code trains from its first episode's end)
    loss_function: l2      # paper: MSE critic loss
