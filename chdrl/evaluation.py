"""Evaluation: mean return over K deterministic episodes on a separate env (steps not counted)."""

from __future__ import annotations

import torch

MAX_ROLLOUT = 1_000_000  # the env's own time limit ends an episode first


@torch.no_grad()
def evaluate_policy(env, policy, episodes: int = 5) -> float:
    returns = []
    for _ in range(episodes):
        rollout = env.rollout(MAX_ROLLOUT, policy, break_when_any_done=True, auto_reset=True)
        returns.append(float(rollout["next", "reward"].sum()))
    return sum(returns) / len(returns)
