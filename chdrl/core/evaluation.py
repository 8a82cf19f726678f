"""Evaluation: mean return over K episodes on a separate env (steps not counted, but tallied)."""

from __future__ import annotations

import torch

MAX_ROLLOUT = 1_000_000  # the env's own time limit ends an episode first


@torch.no_grad()
def play_episodes(env, policy, episodes: int = 5) -> tuple[float, int]:
    """The mean return of ``episodes`` episodes of ``policy`` on ``env`` and the env steps they took."""
    returns, steps = [], 0
    for _ in range(episodes):
        rollout = env.rollout(MAX_ROLLOUT, policy, break_when_any_done=True, auto_reset=True)
        returns.append(float(rollout["next", "reward"].sum()))
        steps += rollout.shape[0]
    return sum(returns) / len(returns), steps


def evaluate_policy(env, policy, episodes: int = 5) -> float:
    return play_episodes(env, policy, episodes)[0]
