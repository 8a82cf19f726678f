"""``chdrl train RECIPE [key=value ...]``: bad input is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import sys

from chdrl.errors import ChdrlError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="chdrl", description="Cooperative heterogeneous deep RL on TorchRL.")
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("train", help="train from a recipe YAML")
    train.add_argument("recipe", nargs="?", help="path to a recipe, e.g. recipes/sac_hopper.yaml")
    train.add_argument("overrides", nargs="*", help="dotted overrides, e.g. total_steps=100000 agents.sac.lr=3e-4")
    train.add_argument("--run-dir", default=None, help="parent folder of the run directory (default: recipe run_dir)")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    train.add_argument("--resume", metavar="RUN_DIR", default=None,
                       help="continue a run from its latest checkpoint (its own recipe.yaml; no overrides)")
    return parser


def _train(args):
    from pathlib import Path

    from chdrl.checkpoint import latest_checkpoint, load_checkpoint
    from chdrl.config import load_recipe
    from chdrl.loop import train
    from chdrl.runlog import RunLog

    state = None
    if args.resume is not None:
        if args.overrides:
            raise ChdrlError("--resume continues a run with its own recipe.yaml; drop the overrides")
        run_dir = Path(args.resume)
        state = load_checkpoint(latest_checkpoint(run_dir))
        recipe = load_recipe(args.recipe or run_dir / "recipe.yaml")
        run_log = RunLog(recipe, existing=run_dir)
        print(f"resuming {run_dir} at summed step {state['summed_steps']}", file=sys.stderr)
    else:
        if args.recipe is None:
            raise ChdrlError("train needs a RECIPE (e.g. recipes/cspc_hopper.yaml) or --resume RUN_DIR")
        recipe = load_recipe(args.recipe, args.overrides)
        run_log = RunLog(recipe, root=args.run_dir)
        print(f"run directory: {run_log.dir}", file=sys.stderr)
    try:
        return train(recipe, run_log, progress=not args.no_progress, resume_state=state), run_log.dir
    finally:
        run_log.close()


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "train":
            summary, run_dir = _train(args)
            print(f"done: {summary['summed_steps']} summed steps, best eval score {summary['best_score']:.1f}, "
                  f"{summary['steps_per_s']} steps/s -> {run_dir}")
    except ChdrlError as exc:
        print(f"chdrl: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
