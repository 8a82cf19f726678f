"""Benchmark: env steps/s of chdrl's ``make_env`` against raw gymnasium, TorchRL's ``GymEnv``, the
sota-implementations-style transform stack, and make_env's own stack stepped by TorchRL's ``GymWrapper`` step (what
``LeanGymWrapper`` replaces), interleaved over rounds (random actions, auto-reset).

    python bench/bench_env.py [--env Hopper-v5] [--steps 3000] [--rounds 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import gymnasium as gym
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from chdrl.core.envs import make_env  # noqa: E402


def raw(env_id, n):
    env = gym.make(env_id)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    return n / (time.perf_counter() - start)


def torchrl_env(env, n):
    td = env.reset()
    start = time.perf_counter()
    for _ in range(n):
        td["action"] = env.action_spec.rand()
        _, td = env.step_and_maybe_reset(td)
    return n / (time.perf_counter() - start)


def _gymwrapper_step(env_id):
    from torchrl.envs import GymWrapper

    from chdrl.core.envs import _float32_obs

    env = GymWrapper(_float32_obs(gym.make(env_id)), device="cpu")
    env.set_seed(0)
    return env


def main():
    from torchrl.envs import Compose, DoubleToFloat, GymEnv, InitTracker, RewardSum, StepCounter, TransformedEnv

    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    makers = {
        "gymnasium (raw)": lambda: None,
        "torchrl GymEnv": lambda: GymEnv(args.env),
        "sota stack": lambda: TransformedEnv(
            GymEnv(args.env), Compose(InitTracker(), StepCounter(), DoubleToFloat(), RewardSum())
        ),
        # make_env's env stack with TorchRL's own GymWrapper step (what LeanGymWrapper's step replaces)
        "GymWrapper step": lambda: _gymwrapper_step(args.env),
        "chdrl make_env": lambda: make_env(args.env, 0),
        "chdrl +stats": lambda: make_env(args.env, 0, episode_stats=True),
    }
    results = {k: [] for k in makers}
    for _ in range(args.rounds):
        for name, mk in makers.items():
            results[name].append(
                raw(args.env, args.steps) if name.startswith("gymnasium") else torchrl_env(mk(), args.steps)
            )
    base = statistics.median(results["gymnasium (raw)"])
    for name, vals in results.items():
        med = statistics.median(vals)
        print(f"{name:18s} {med:8.0f} steps/s  ({med / base:.2f} x raw)")


if __name__ == "__main__":
    main()
