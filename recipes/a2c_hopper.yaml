# A2C alone on Hopper-v5, with TorchRL's A2C MuJoCo settings (pytorch/rl sota-implementations/a2c/config_mujoco.yaml).
# Differences from that script: the network is the one every chdrl recipe uses (400-300 ReLU, so mu_phi has the
# shape the CHDRL instances transfer; TorchRL: 64-64 tanh, orthogonal init) and observations are not VecNorm-ed
# (chdrl envs carry no normalisation, for any agent).
name: a2c_hopper
method: A2C
env: Hopper-v5
seed: 0
total_steps: 1000000       # TorchRL: total_frames 1e6
network: {hidden: [400, 300], activation: relu}
eval: {episodes: 5, every: 10000}  # as recipes/ppo_hopper.yaml (TorchRL tests once, at the end)
agents:
  a2c:
    type: a2c
    rollout_steps: 64      # TorchRL: frames_per_batch 64, one update on the whole batch (mini_batch_size 64)
    gamma: 0.99            # TorchRL
    lam: 0.95              # TorchRL: gae_lambda
    pi_lr: 0.0003          # TorchRL: lr 3e-4, one Adam each for actor and critic
    vf_lr: 0.0003
    critic_coeff: 0.25     # TorchRL: critic_coef
    entropy_coeff: 0.0     # TorchRL: entropy_coef
    log_std_init: 0.0      # TorchRL: AddStateIndependentNormalScale starts at std 1
