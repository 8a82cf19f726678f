"""The cost of a study's runs in core-hours, read off finished runs' ``summary.json``, scaled to another budget.

A run of a ``chdrl study --jobs N`` on an N-core machine has one core for its wall time (its processes share
it: ``CHDRL_CORES``), so its wall hours are its core-hours. The scaled figure assumes a cost linear in summed
steps (one SAC gradient step per env step dominates; the memory's size does not change a step's cost).

    python bench/run_costs.py results/study-mujoco/walker2d --to 1000000
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import defaultdict
from pathlib import Path

from chdrl.core.machine import cpu_kind


def costs(folders: list[Path]) -> dict[tuple[str, str, str], list[tuple[float, int]]]:
    """(env, method, CPU kind) -> [(wall hours, summed steps)] of every finished run in ``folders``."""
    out = defaultdict(list)
    for folder in folders:
        for summary in sorted(Path(folder).glob("*/summary.json")):
            s = json.loads(summary.read_text())
            kind = cpu_kind(s.get("machine") or {}) or "not recorded"
            out[(s["env"], s["method"], kind)].append((s["wall_time_s"] / 3600, s["summed_steps"]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--to", type=int, default=1_000_000, help="the budget to scale to (summed steps)")
    args = ap.parse_args(argv)
    print(f"# python bench/run_costs.py {' '.join(map(str, args.folders))} --to {args.to}")
    print(
        f"| env | method | CPU kind | runs | core-hours per run (min / median / max) | at {args.to:.0e} summed steps "
        f"(median, linear) |"
    )
    print("| --- | --- | --- | ---: | ---: | ---: |")
    for (env, method, kind), rows in sorted(costs(args.folders).items()):
        hours = [h for h, _ in rows]
        per_step = statistics.median(h / steps for h, steps in rows)
        print(
            f"| {env} | {method} | {kind} | {len(rows)} | {min(hours):.2f} / {statistics.median(hours):.2f} / "
            f"{max(hours):.2f} | {per_step * args.to:.1f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
