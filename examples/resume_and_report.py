"""Resume a run from Python, and report on it.

    python examples/resume_and_report.py [--steps 3000] [--out DIR]

A CSPC run on Pendulum-v1 with a checkpoint every ``steps // 3`` summed steps is cut short, as a crash or a
cluster's time limit would cut it: a TorchRL trainer hook of our own stops it once its first checkpoint is written.
``Run.resume`` continues it from that checkpoint to the end of its budget. The same recipe and seed also run once
without a break; ``chdrl.make_report`` then writes the report (tables, curves, the rliable statistics) of the two.

It asserts what it shows: the resumed run computed exactly what the uninterrupted one did (every agent's curve
and every transfer event), and the report lists both runs.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from cspc_from_python import recipe as cspc_recipe

import chdrl
from chdrl.core.checkpoint import list_checkpoints


class Interrupted(Exception):
    """Stands for whatever cut the run (a crash, a time limit)."""


def cut_after_first_checkpoint(run: chdrl.Run) -> None:
    """A hook of one's own, after the loop's parts for each chunk: raise once a checkpoint is on disk."""

    def hook(chunk):
        if list_checkpoints(run.run_log.dir, run.checkpoints.folder):
            raise Interrupted(f"cut at summed step {run.pool.summed_steps}")

    run.add_hook(hook)


def main(steps: int = 3000, out: Path | None = None) -> dict:
    root = Path(out or tempfile.mkdtemp(prefix="chdrl-"))
    recipe = cspc_recipe(steps)
    # coop.gap=always: every arrow of the hierarchy fires at every scoring, so that even a tiny budget has transfer
    # events to compare
    overrides = [f"checkpoint.every={steps // 3}", "coop.gap=always"]

    whole = chdrl.Run.from_recipe(recipe, overrides, run_dir=root / "runs").fit()

    run = chdrl.Run.from_recipe(recipe, overrides, run_dir=root / "runs")
    cut_after_first_checkpoint(run)
    try:
        run.fit()
        raise AssertionError("the run was not cut")
    except Interrupted as cut:
        print(f"{run.run_log.dir.name}: {cut}")
    resumed = chdrl.Run.resume(run.run_log.dir).fit()  # from its latest checkpoint, to the end of the budget

    assert resumed.run_dir == run.run_log.dir and resumed.summed_steps == whole.summed_steps
    assert resumed.curves == whole.curves, "the resumed run's curves differ from the uninterrupted run's"
    assert resumed.transfers == whole.transfers and resumed.transfers, "the transfers differ (or none fired)"

    written = chdrl.make_report([root / "runs"], root / "report")
    index = written["README.md"].read_text()
    assert whole.run_dir.name in index and resumed.run_dir.name in index, "the report does not list both runs"
    print(f"resumed run equal to the uninterrupted one ({len(resumed.transfers)} transfers): {written['README.md']}")
    return {"whole": whole, "resumed": resumed, "written": written}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Resume a run from Python, and report on it.")
    parser.add_argument("--steps", type=int, default=3000, help="summed env steps of each run")
    parser.add_argument(
        "--out", type=Path, default=None, help="the runs' and the report's folder (default: a new temporary one)"
    )
    main(**vars(parser.parse_args()))
