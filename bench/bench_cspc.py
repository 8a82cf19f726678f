"""Benchmark: wall time of a CSPC run against a SAC-alone run at the same summed env steps.

Both from the shipped recipes (``recipes/cspc_hopper.yaml``, ``recipes/sac_hopper.yaml``) scaled to a
short budget, one after the other (alternating order over rounds), one torch thread each; the ratio
is CSPC wall / SAC wall for the whole run (evaluation included, as a user sees it).

    python bench/bench_cspc.py --steps 8000 --rounds 2
    python bench/bench_cspc.py --quick        # smoke run (Pendulum, tiny)
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from chdrl.config import load_recipe  # noqa: E402
from chdrl.loop.cooperative import Run  # noqa: E402
from chdrl.runlog import RunLog  # noqa: E402


def wall(recipe_path: Path, overrides: list[str]) -> tuple[float, dict]:
    recipe = load_recipe(recipe_path, overrides)
    with tempfile.TemporaryDirectory() as tmp:
        log = RunLog(recipe, root=tmp)
        start = time.perf_counter()
        summary = Run(recipe, log, progress=False).train()
        log.close()
        return time.perf_counter() - start, summary


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    extra = []
    if args.quick:
        args.env, args.steps, args.rounds = "Pendulum-v1", 800, 1
        extra = ["network.hidden=[16,16]", "eval.episodes=1", "agents.ppo.rollout_steps=200", "agents.ppo.epochs=2",
                 "agents.ppo.value_epochs=2"]
    n = args.steps
    common = [f"env={args.env}", f"total_steps={n}", "checkpoint.every=null", "eval.episodes=5",
              f"memory.global_capacity={n + 1}", f"agents.sac.random_steps={n // 8}", f"agents.sac.update_after={n // 8}"]
    cspc = common + [f"coop.warmup_steps={n // 4}", f"coop.iteration_steps={n // 8}", f"memory.min_local={n // 16}",
                     f"memory.local_capacity={n // 4}"] + extra
    sac = common + [f"eval.every={n // 8}"] + [e for e in extra if e.startswith(("network", "eval"))]
    print(f"# {time.strftime('%Y-%m-%d')} {args.env}, {n} summed steps per run; CSPC T_g={n // 4}, T={n // 8}")
    ratios = []
    for r in range(args.rounds):
        order = ("sac", "cspc") if r % 2 == 0 else ("cspc", "sac")
        times = {}
        for who in order:
            path = ROOT / "recipes" / ("sac_hopper.yaml" if who == "sac" else "cspc_hopper.yaml")
            times[who], summary = wall(path, (sac if who == "sac" else cspc) + [f"seed={r}"])
            assert summary["summed_steps"] >= n
        ratios.append(times["cspc"] / times["sac"])
        print(f"round {r}: SAC {times['sac']:.1f} s, CSPC {times['cspc']:.1f} s, ratio CSPC/SAC {ratios[-1]:.2f}")
    print(f"median ratio CSPC/SAC wall time {statistics.median(ratios):.2f}")


if __name__ == "__main__":
    main()
