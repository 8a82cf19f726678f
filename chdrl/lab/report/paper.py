"""The paper's published figures (Zheng et al., "Cooperative Heterogeneous Deep Reinforcement Learning", NeurIPS
2020, arXiv:2011.00791), keyed by the -v5 env that stands for each of its mujoco-py -v2 tasks: its Table 1, its
Table 2 and its budgets. The report sets the figures run here beside them; they are a scale, not a target."""

from __future__ import annotations

TABLE1 = {
    "Humanoid-v5": {"CSPC": (5412, 239), "PPO": (626, 23), "SAC": (5142, 133), "CEM": (616, 88)},
    "Ant-v5": {"CSPC": (5337, 220), "PPO": (1169, 207), "SAC": (3766, 2359), "CEM": (1019, 33)},
    "Walker2d-v5": {"CSPC": (5317, 256), "PPO": (1389, 387), "SAC": (4222, 290), "CEM": (1041, 65)},
    "Hopper-v5": {"CSPC": (3619, 52), "PPO": (2923, 88), "SAC": (3558, 139), "CEM": (1057, 53)},
    "Swimmer-v5": {"CSPC": (261, 117), "PPO": (68, 31), "SAC": (44, 3), "CEM": (274, 118)},
}
"""Table 1: the max average return, mean and std over 5 seeds, of each method at :data:`BUDGET` summed steps."""

TABLE2 = {
    "Humanoid-v5": ("SAC", "CEM", "PPO", "PPO", "SAC"),
    "Ant-v5": ("SAC", "SAC", "CEM", "CEM", "PPO"),
    "Walker2d-v5": ("PPO", "CEM", "CEM", "CEM", "CEM"),
    "Hopper-v5": ("CEM", "CEM", "CEM", "SAC", "CEM"),
    "Swimmer-v5": ("CEM", "CEM", "CEM", "CEM", "CEM"),
}
"""Table 2: CSPC's elite agent on seeds 0-4 of each task."""

BUDGET = {
    "Humanoid-v5": 1_000_000,
    "Ant-v5": 1_000_000,
    "Walker2d-v5": 1_000_000,
    "Hopper-v5": 1_000_000,
    "Swimmer-v5": 4_000_000,
}
"""Summed steps per task (the paper's Section 5: one million, Swimmer four million)."""

COLUMN = {"CSPC": "CSPC", "CSPC-ref": "CSPC", "CSPC-ref v1": "CSPC", "SAC": "SAC", "PPO": "PPO", "CEM": "CEM"}
"""The paper's Table 1 column a method here is set beside (CSPC-ref, either version, is CSPC as the authors' code
runs it)."""
