"""CSPC from Python, without a YAML file: a recipe as a dict (the keys of docs/recipes.md), validated, trained,
and its result read.

    python examples/cspc_from_python.py [--steps 3000]

It asserts what it shows: the run reached its budget, each of the three agents has its own curve, and every
transfer in the summary is an event in the run's events.jsonl.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import chdrl


def recipe(steps: int) -> dict:
    return {
        "name": "cspc_pendulum_py", "method": "CSPC", "env": "Pendulum-v1", "seed": 0, "total_steps": steps,
        "network": {"hidden": [64, 64]}, "eval": {"episodes": 2, "heldout_episodes": 2},
        "memory": {"global_capacity": 100_000, "local_capacity": 4_000, "p_local": 0.3, "min_local": 200},
        "checkpoint": {"every": None},
        "coop": {"global_agent": "sac", "order": ["cem", "ppo", "sac"], "warmup_steps": steps // 3,
                 "iteration_steps": steps // 6, "gap": 100,
                 "transfers": [{"src": "sac", "dst": "ppo"}, {"src": "sac", "dst": "cem", "member": 0},
                               {"src": "ppo", "dst": "cem", "member": 1}]},
        "agents": {"sac": {"type": "sac", "random_steps": 500, "update_after": 200, "updates_per_step": 0.25},
                   "ppo": {"type": "ppo", "rollout_steps": 250, "epochs": 5, "value_epochs": 5},
                   "cem": {"type": "cem", "pop_size": 4, "parents": 2}},
    }


def main(steps: int = 3000, root: Path | None = None) -> dict:
    root = Path(root or tempfile.mkdtemp(prefix="chdrl-"))
    r = chdrl.validate_recipe(recipe(steps))  # one-line errors naming the key, as for a YAML recipe
    log = chdrl.RunLog(r, root=root)
    summary = chdrl.train(r, log, progress=False)  # no signal handler is installed: the host keeps its own
    log.close()
    events = [json.loads(line) for line in (log.dir / "events.jsonl").read_text().splitlines()]
    assert summary["summed_steps"] >= steps and set(summary["curves"]) == {"sac", "ppo", "cem"}
    assert summary["transfers"] == sum(e["kind"] == "transfer" for e in events)
    print(f"{log.dir}: elite {summary['elite_agent']}, final {summary['final_score']:.1f}, best "
          f"{summary['best_score']:.1f}, {summary['transfers']} transfers, local fraction "
          f"{summary['local_fraction']:.2f}")
    return summary


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=3000)
    main(parser.parse_args().steps)
