"""Several seeds of one recipe: one after another in this process, or ``jobs`` at once in separate
processes under one progress display; each gets ``CHDRL_CORES`` = its share of the cores, which the recipe's
``threads: auto`` divides among the run's processes."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from chdrl.core.progress import progress_bar


def _latest_step(run_dir: Path | None) -> int:
    if run_dir is None or not (run_dir / "scalars").is_dir():
        return 0
    last = 0
    for csv in (run_dir / "scalars").glob("*/eval_score.csv"):
        lines = csv.read_text().split()
        if lines:
            last = max(last, int(lines[-1].split(",")[0]))
    return last


def _run_dir_from_log(log: Path) -> Path | None:
    if log.is_file():
        for line in log.read_text().splitlines():
            if line.startswith("run directory: "):
                return Path(line.split(": ", 1)[1].strip())
    return None


def run_seeds_parallel(recipe_path: str, overrides: list[str], seeds: list[int], run_root: Path, total_steps: int,
                       jobs: int, progress: bool = True) -> list[Path]:
    """Each seed in its own process; returns the run directories. Logs: ``<run_root>/seed<k>.log``."""
    run_root.mkdir(parents=True, exist_ok=True)
    pending, running, done = list(seeds), {}, {}
    bar = progress_bar(total_steps * len(seeds), progress, f"{len(seeds)} seeds, {jobs} at once")
    from chdrl.core.cores import available_cores

    env = {**os.environ, "CHDRL_CORES": str(max(1, available_cores() // jobs))}
    shown = 0
    while pending or running:
        while pending and len(running) < jobs:
            seed = pending.pop(0)
            log = run_root / f"seed{seed}.log"
            cmd = [sys.executable, "-m", "chdrl.cli", "train", recipe_path, *overrides, f"seed={seed}",
                   "--run-dir", str(run_root), "--no-progress"]
            running[seed] = (subprocess.Popen(cmd, stdout=open(log, "w"), stderr=subprocess.STDOUT, env=env), log)
        time.sleep(1.0)
        for seed, (proc, log) in list(running.items()):
            if proc.poll() is not None:
                done[seed] = (proc.returncode, log)
                del running[seed]
        steps = sum(_latest_step(_run_dir_from_log(log)) for _, log in list(running.values()) + list(done.values()))
        bar.update(max(0, steps - shown))
        shown = max(shown, steps)
        bar.set_postfix({"running": len(running), "done": len(done)}, refresh=False)
    bar.close()
    failed = [f"seed {s} (exit {rc}, see {log})" for s, (rc, log) in sorted(done.items()) if rc != 0]
    if failed:
        from chdrl.core.errors import ChdrlError

        raise ChdrlError("some seeds failed: " + "; ".join(failed))
    return [_run_dir_from_log(log) for _, (_, log) in sorted(done.items())]
