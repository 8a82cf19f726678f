"""The A2C actor in a checkpoint: its log-std and its pre-tanh mean mu_phi(s) at Hopper-v5's reset state (seed 0).

    python results/agents-1e5/diagnostics/probe_a2c_mean.py <checkpoint folder>/a2c_hopper_seed0/checkpoint_000000100032.pt
"""

import sys

import gymnasium as gym
import torch

state = torch.load(sys.argv[1], weights_only=False, map_location="cpu")["agents"]["a2c"]["actor"]
trunk = [v for k, v in state.items() if "mu_phi" in k]  # weight, bias per layer, in order
obs, _ = gym.make("Hopper-v5").reset(seed=0)
x = torch.tensor(obs, dtype=torch.float32)
for i in range(0, len(trunk), 2):
    x = x @ trunk[i].T + trunk[i + 1]
    if i + 2 < len(trunk):
        x = torch.relu(x)
log_std = next(v for k, v in state.items() if k.endswith("log_std"))
print("log_std", [round(float(v), 3) for v in log_std], "mu_phi(s0)", [round(float(v), 1) for v in x])
