"""Benchmark: chdrl SAC vs Stable-Baselines3 SAC, env steps/s of the training phase on Hopper-v5.

Same settings for both: batch 256, [256, 256] MLPs, one gradient step per env step, after a random
warm-up of W steps (not timed). Rounds alternate A/B; each prints steps/s and the ratio chdrl / SB3.
SB3 runs at its default torch thread count, chdrl at one intra-op thread (its recipe default).
The chdrl SAC here is the recipe's (V-network) variant by default; ``--variant twin_q`` for SAC v2, SB3's.

    pip install -e '.[bench]'
    python bench/bench_sac.py --steps 3000 --rounds 3
    python bench/bench_sac.py --quick          # smoke run
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from chdrl.config import validate_recipe  # noqa: E402
from chdrl.loop.cooperative import Run  # noqa: E402
from chdrl.runlog import RunLog  # noqa: E402


def sb3_steps_per_s(env_id: str, warmup: int, steps: int, seed: int) -> float:
    import gymnasium as gym
    from stable_baselines3 import SAC

    torch.set_num_threads(DEFAULT_THREADS)
    model = SAC("MlpPolicy", gym.make(env_id), batch_size=256, learning_starts=warmup, train_freq=1,
                gradient_steps=1, buffer_size=warmup + steps + 1, policy_kwargs={"net_arch": [256, 256]},
                seed=seed, verbose=0)
    model.learn(warmup)
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - start)


def chdrl_steps_per_s(env_id: str, warmup: int, steps: int, seed: int, variant: str) -> float:
    recipe = validate_recipe({
        "name": "bench_sac", "env": env_id, "seed": seed, "total_steps": warmup + steps, "threads": 1,
        "network": {"hidden": [256, 256]}, "eval": {"episodes": 1},
        "memory": {"global_capacity": warmup + steps + 1, "use_local": False}, "checkpoint": {"every": None},
        # scored once after the random warm-up and once at the end: the timed span has no evaluation in it
        "coop": {"global_agent": "sac", "warmup_steps": warmup, "iteration_steps": steps},
        "agents": {"sac": {"type": "sac", "variant": variant, "batch_size": 256, "random_steps": warmup,
                           "update_after": warmup}}})
    with tempfile.TemporaryDirectory() as tmp:
        log = RunLog(recipe, root=tmp)
        Run(recipe, log, progress=False).train()
        log.close()
        wall = dict(tuple(map(float, l.split(","))) for l in (log.dir / "scalars/coop/wall_time_s.csv").read_text().split())
        return steps / (wall[warmup + steps] - wall[warmup])


DEFAULT_THREADS = torch.get_num_threads()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--warmup", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--variant", default="value", choices=["value", "twin_q"])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.quick:
        args.warmup, args.steps, args.rounds = 300, 100, 1
    print(f"# {time.strftime('%Y-%m-%d')} {platform.processor() or platform.machine()}, torch {torch.__version__}, "
          f"{args.env}, warm-up {args.warmup}, {args.steps} timed steps, chdrl variant {args.variant}")
    ours, theirs = [], []
    for r in range(args.rounds):
        first_sb3 = r % 2 == 0  # alternate who goes first
        for who in (("sb3", "chdrl") if first_sb3 else ("chdrl", "sb3")):
            if who == "sb3":
                theirs.append(sb3_steps_per_s(args.env, args.warmup, args.steps, r))
            else:
                ours.append(chdrl_steps_per_s(args.env, args.warmup, args.steps, r, args.variant))
        print(f"round {r}: sb3 {theirs[-1]:.1f} steps/s, chdrl {ours[-1]:.1f} steps/s, ratio {ours[-1] / theirs[-1]:.2f}")
    print(f"median: sb3 {statistics.median(theirs):.1f}, chdrl {statistics.median(ours):.1f}, "
          f"ratio chdrl/sb3 {statistics.median(ours) / statistics.median(theirs):.2f}")


if __name__ == "__main__":
    main()
