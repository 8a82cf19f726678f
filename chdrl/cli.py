"""``chdrl train RECIPE [key=value ...]``: bad input is one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import sys

from chdrl.errors import ChdrlError


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="chdrl", description="Cooperative heterogeneous deep RL on TorchRL.")
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser("train", help="train from a recipe YAML")
    train.add_argument("recipe", help="path to a recipe, e.g. recipes/sac_hopper.yaml")
    train.add_argument("overrides", nargs="*", help="dotted overrides, e.g. total_steps=100000 agents.sac.lr=3e-4")
    train.add_argument("--run-dir", default=None, help="parent folder of the run directory (default: recipe run_dir)")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "train":
            from chdrl.config import load_recipe
            from chdrl.loop import train
            from chdrl.runlog import RunLog

            recipe = load_recipe(args.recipe, args.overrides)
            run_log = RunLog(recipe, root=args.run_dir)
            print(f"run directory: {run_log.dir}", file=sys.stderr)
            try:
                summary = train(recipe, run_log, progress=not args.no_progress)
            finally:
                run_log.close()
            print(f"done: {summary['summed_steps']} summed steps, best eval score {summary['best_score']:.1f}, "
                  f"{summary['steps_per_s']} steps/s -> {run_log.dir}")
    except ChdrlError as exc:
        print(f"chdrl: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
