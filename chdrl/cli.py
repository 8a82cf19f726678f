"""``chdrl train RECIPE [key=value ...]``, ``chdrl study``, ``chdrl report``.

Exit codes (:data:`EXIT_CODES`, also in ``--help`` and docs/cli.md): 0 done; 1 a failure inside chdrl or a
library (a traceback: a bug to report); 2 bad input (one line on stderr: a recipe, an argument, a file, an
unwritable run directory, a run another process writes); 3 a non-finite value stopped the run; 4 the agent
worker died or stopped answering; 130 / 143 SIGINT / SIGTERM stopped the run after a checkpoint (or, its agent
worker silent, without a new one); 138 SIGUSR1 paused it. Nothing heavy is imported
before the arguments are parsed: ``--help`` and ``--version`` answer without torch.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import logging
import os
import sys
from pathlib import Path

from chdrl.core.errors import ChdrlError

EXIT_CODES = {
    0: "done",
    1: "a failure inside chdrl or a library (a traceback: please report it)",
    2: "bad input: a recipe, an argument, a file, an unwritable folder, a run another process writes "
    "(one line on stderr)",
    3: "a non-finite value (NaN / inf) stopped the run; no checkpoint after it",
    4: "the agent worker (coop.worker) died, or gave no heartbeat for coop.worker_timeout_s and was killed; "
    "--resume continues from the latest checkpoint",
    130: "SIGINT (Ctrl-C) stopped the run after a checkpoint (its turn cut); its agent worker silent: within 10 s, "
    "no new checkpoint",
    138: "SIGUSR1 (a study's pause) stopped the run at its turn's end after a checkpoint (resumes exactly)",
    143: "SIGTERM stopped the run after a checkpoint (its turn cut); its agent worker silent: within 10 s, "
    "no new checkpoint",
}

EPILOG = """examples:
  chdrl train recipes/cspc_hopper.yaml                      CSPC on Hopper-v5 (a progress bar; runs/<name>_seed0_<time>/)
  chdrl train recipes/sac_hopper.yaml total_steps=100000 seed=3 agents.sac.lr=3e-4
  chdrl train --resume runs/cspc_hopper_seed0_20260101-120000   continue from the latest checkpoint
  chdrl study results/study-mujoco/hopper.yaml --jobs 2 --checkpoint-dir ../checkpoints
  chdrl study results/study-mujoco/hopper.yaml --status
  chdrl report runs/ --out report/                          tables, learning curves, rliable statistics

exit codes:
""" + "\n".join(f"  {code:<4} {what}" for code, what in EXIT_CODES.items())


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="chdrl",
        description="Cooperative heterogeneous deep RL on TorchRL.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"chdrl {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    train = sub.add_parser(
        "train", help="train from a recipe YAML", epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    train.add_argument("recipe", nargs="?", help="path to a recipe, e.g. recipes/sac_hopper.yaml")
    train.add_argument("overrides", nargs="*", help="dotted overrides, e.g. total_steps=100000 agents.sac.lr=3e-4")
    train.add_argument("--run-dir", default=None, help="parent folder of the run directory (default: recipe run_dir)")
    train.add_argument("--no-progress", action="store_true", help="no progress bar")
    train.add_argument("--verbose", action="store_true", help="library log lines (torchrl's INFO) too")
    train.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        metavar="SEED",
        help="run these seeds, each in its own run directory (overrides the recipe's seed)",
    )
    train.add_argument("--jobs", type=int, default=1, help="with --seeds: how many seeds run at once (processes)")
    train.add_argument(
        "--resume",
        metavar="RUN_DIR",
        default=None,
        help="continue a run from its latest checkpoint (its own recipe.yaml; no overrides)",
    )
    train.add_argument(
        "--run-name",
        default=None,
        metavar="NAME",
        help="exact run directory name under --run-dir (no timestamp); an existing run is an error",
    )
    train.add_argument(
        "--checkpoint-dir",
        default=None,
        metavar="DIR",
        help="checkpoints in DIR/<run name>/ instead of the run directory (with --resume: read from there)",
    )
    report = sub.add_parser(
        "report",
        help="tables and learning curves from run directories",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    report.add_argument("runs", nargs="+", help="run directories, or folders holding them")
    report.add_argument("--out", default="report", help="output folder (default: report/)")
    report.add_argument(
        "--allow-damaged",
        action="store_true",
        help="render even when a run's files are damaged (non-finite, or not what its summary.json "
        "records): such runs are left out of every figure and marked in every table they belong to",
    )
    report.add_argument(
        "--no-figures",
        action="store_true",
        help="write the tables and the README only, no PNG figures (drawing is most of a small report's time)",
    )
    study = sub.add_parser(
        "study",
        help="every (recipe, seed) of a study file, resumable, then its report",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    study.add_argument("study", help="path to a study YAML (recipes, seeds, total_steps, overrides, out)")
    study.add_argument("--jobs", type=int, default=1, help="how many runs at once (processes)")
    study.add_argument(
        "--checkpoint-dir",
        default=None,
        metavar="DIR",
        help="checkpoints in DIR/<run name>/, outside the results folder",
    )
    study.add_argument("--no-progress", action="store_true", help="no progress bar")
    study.add_argument(
        "--status",
        action="store_true",
        help="print each run's state (finished / running / resumes / starts) and latest scores; run none",
    )
    study.add_argument(
        "--only",
        nargs="+",
        default=None,
        metavar="RUN",
        help="run just these runs (names such as c3sac_walker2d_seed1, or globs), in this order; "
        "the report waits until every run of the study is finished",
    )
    study.add_argument(
        "--backend",
        choices=["process", "ray", "processes"],
        default="process",
        help="process: a process per run, --jobs at once on this machine (processes: the same); "
        "ray: each run a Ray task (chdrl[ray])",
    )
    study.add_argument(
        "--address",
        default=None,
        metavar="ADDR",
        help="with --backend ray: the Ray cluster (HOST:PORT or auto); default: a local Ray",
    )
    parser.set_defaults(_subparsers={"train": train, "report": report, "study": study})
    return parser


def _parse(argv):
    """The arguments; an unknown flag is reported with the usage of its command (train's, study's), not the top
    level's."""
    parser = _parser()
    args, extra = parser.parse_known_args(argv)
    if extra:
        parser.get_default("_subparsers")[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("chdrl")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _train(args):
    from chdrl.config import load_recipe
    from chdrl.coop import train
    from chdrl.core.checkpoint import list_checkpoints, record_checkpoint_dir, resume_checkpoint
    from chdrl.core.runlog import RunLog
    from chdrl.lab.runlock import RunLock
    from chdrl.runtime.setup import check_device, check_memory_fits

    state, lock, fresh, resumed = None, None, False, None
    if args.resume is not None:
        if args.overrides:
            raise ChdrlError("--resume continues a run with its own recipe.yaml; drop the overrides")
        run_dir = Path(args.resume)
        if run_dir.exists() and not (run_dir / "recipe.yaml").is_file():
            raise ChdrlError(
                f"--resume: '{run_dir}' is not a chdrl run directory (no recipe.yaml in it); give the "
                f"folder a run was made in, e.g. runs/cspc_hopper_seed0_<timestamp>"
            )
        folder = Path(args.checkpoint_dir) / run_dir.name if args.checkpoint_dir else None
        if run_dir.is_dir():
            lock = RunLock(run_dir).acquire()  # one writer per run: before anything is read or changed
        try:
            state = resume_checkpoint(run_dir, folder)
            found = list_checkpoints(run_dir, folder)  # the one loaded (its step), and the one before it
            loaded = [i for i, p in enumerate(found) if p.name == f"checkpoint_{state['summed_steps']:012d}.pt"]
            if loaded:
                resumed = (found[loaded[0]], found[loaded[0] - 1] if loaded[0] else None)
            if folder is not None:  # later checkpoints, and a later --resume alone, use this folder too
                record_checkpoint_dir(run_dir, folder)
            recipe = load_recipe(args.recipe or run_dir / "recipe.yaml")
            run_log = RunLog(recipe, existing=run_dir)
        except BaseException:
            if lock is not None:
                lock.release()
            raise
        print(f"resuming {run_dir} at summed step {state['summed_steps']}", file=sys.stderr)
    else:
        if args.recipe is None:
            raise ChdrlError("train needs a RECIPE (e.g. recipes/cspc_hopper.yaml) or --resume RUN_DIR")
        recipe = load_recipe(args.recipe, args.overrides)
        check_device(recipe.device)  # before the run directory exists
        check_memory_fits(recipe)
        if args.run_name is not None and (
            not args.run_name or Path(args.run_name).name != args.run_name or args.run_name in (".", "..")
        ):
            raise ChdrlError(f"--run-name {args.run_name!r}: give a plain folder name (no '/'), e.g. sac_hopper_seed0")
        if (
            args.checkpoint_dir
            and args.run_name
            and list_checkpoints(Path(), Path(args.checkpoint_dir) / args.run_name)
        ):
            raise ChdrlError(
                f"--checkpoint-dir: '{Path(args.checkpoint_dir) / args.run_name}' already holds "
                f"checkpoints of an earlier run; delete them or choose another --run-name"
            )
        run_log = RunLog(recipe, root=args.run_dir, name=args.run_name, exact=args.run_name is not None)
        fresh = True
        try:
            lock = RunLock(run_log.dir).acquire()
            if args.checkpoint_dir:  # (claims the folder: another run's is refused)
                record_checkpoint_dir(run_log.dir, Path(args.checkpoint_dir) / run_log.dir.name)
        except BaseException:
            run_log.close()
            if lock is not None:
                lock.release()
            _remove_unstarted(run_log.dir)  # a run refused before it started leaves nothing behind
            raise
        print(f"run directory: {run_log.dir}", file=sys.stderr)
    started = []
    try:
        with _library_logs(getattr(args, "verbose", False)):
            return train(
                recipe,
                run_log,
                progress=not args.no_progress,
                resume_state=state,
                on_start=lambda: started.append(True),
                handle_signals=True,
            ), run_log.dir
    except ChdrlError as exc:  # NonFiniteError, RunStopped, WorkerDied: name this run in the message
        if hasattr(exc, "run_dir"):
            exc.run_dir = run_log.dir
        if hasattr(exc, "resumed_from") and resumed is not None:
            exc.resumed_from, exc.older = resumed
        raise
    except KeyboardInterrupt as exc:  # (Python's SIGINT) the message that says how to continue names this run
        exc.run_dir = run_log.dir
        raise
    finally:
        run_log.close()
        if fresh and not started:  # a start-up failure (nothing trained, no checkpoint): leave no half-made run
            _remove_unstarted(run_log.dir)
        if lock is not None:
            lock.release()


def _remove_unstarted(run_dir) -> None:
    """The run directory of a run that failed before it trained, so that the same command can start it again."""
    import shutil

    from chdrl.core.checkpoint import list_checkpoints

    if not list_checkpoints(run_dir):
        shutil.rmtree(run_dir, ignore_errors=True)


def _library_logs(verbose: bool):
    """torchrl logs at WARNING (its INFO lines would break the progress bar); ``--verbose``: INFO, written
    through the bar. ``RL_LOGGING_LEVEL`` is torchrl's own switch, read when it is imported (also by the worker)."""
    level = "INFO" if verbose else "WARNING"
    os.environ["RL_LOGGING_LEVEL"] = level
    logger = logging.getLogger("torchrl")
    logger.setLevel(level)
    for handler in logger.handlers:
        handler.setLevel(level)
    if not verbose:
        return contextlib.nullcontext()
    from tqdm.contrib.logging import logging_redirect_tqdm

    return logging_redirect_tqdm(loggers=[logger])


def _train_seeds(args) -> None:
    """``--seeds``: one after another in this process, or with ``--jobs N`` as a study of one recipe (the study's
    launcher: N processes at once, each with its share of the cores; run again, it resumes what was cut)."""
    from chdrl.config import load_recipe
    from chdrl.lab.study import Study, run_study

    if args.resume is not None or args.recipe is None:
        raise ChdrlError("--seeds needs a RECIPE and cannot be combined with --resume (resume each run directory)")
    if args.run_name is not None:
        raise ChdrlError("--run-name names one run directory; drop it with --seeds (or use chdrl study)")
    if args.jobs < 1:
        raise ChdrlError(f"--jobs must be >= 1, got {args.jobs}")
    recipe = load_recipe(args.recipe, args.overrides)  # validate once, before any seed starts
    overrides = [o for o in args.overrides if o.split("=", 1)[0].strip() not in ("seed", "total_steps")]
    if args.jobs == 1:
        for seed in args.seeds:
            args.overrides = overrides + [f"seed={seed}", f"total_steps={recipe.total_steps}"]
            summary, run_dir = _train(args)
            print(f"seed {seed}: best eval score {summary['best_score']:.1f} -> {run_dir}")
        return
    if len(set(args.seeds)) != len(args.seeds):
        raise ChdrlError(f"--seeds lists a seed twice ({' '.join(map(str, args.seeds))})")
    study = Study(
        source=Path(args.recipe),
        recipes=[Path(args.recipe)],
        seeds=list(args.seeds),
        total_steps=recipe.total_steps,
        overrides=overrides,
        out=Path(args.run_dir or recipe.run_dir),
    )
    result = run_study(
        study, jobs=args.jobs, checkpoint_dir=args.checkpoint_dir, progress=not args.no_progress, render_report=False
    )
    print(
        "done: "
        + ", ".join(str(study.out / f"{recipe.name}_seed{seed}") for seed in args.seeds)
        + f" ({result.describe()})"
    )


def _study(args) -> None:
    from chdrl.lab.study import run_study, study_status

    if args.status:
        print(study_status(args.study, checkpoint_dir=args.checkpoint_dir), end="")
        return
    try:
        result = run_study(
            args.study,
            jobs=args.jobs,
            checkpoint_dir=args.checkpoint_dir,
            progress=not args.no_progress,
            backend=args.backend,
            address=args.address,
            only=args.only,
        )
    except KeyboardInterrupt as exc:  # the runs stopped with the study: say how to go on
        if getattr(exc, "not_started", None) is not None:  # chdrl.lab.study.StudyPaused: a run paused from outside
            print(
                f"chdrl study: a run was paused (SIGUSR1), so {len(exc.not_started)} run(s) did not start",
                file=sys.stderr,
            )
        stopped = ChdrlError(
            f"study interrupted; continue it with: chdrl study {args.study} (finished runs are "
            f"kept, the others resume from their latest checkpoints)"
        )
        stopped.exit_code = 130
        raise stopped from None
    print(result.describe())


# a run directory or checkpoint folder that cannot be made or written: bad input, not a crash
_FILE_ERRNOS = {
    errno.EACCES,
    errno.EPERM,
    errno.EROFS,
    errno.ENOSPC,
    errno.EDQUOT,
    errno.ENOTDIR,
    errno.EISDIR,
    errno.EEXIST,
    errno.ENAMETOOLONG,
}


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")  # before torchrl is first imported (see _library_logs)
    try:
        if args.command == "train" and args.recipe is not None and args.resume is None:
            from chdrl.config.files import check_recipe_file

            check_recipe_file(Path(args.recipe))  # a wrong path is one line before torch is imported
        if args.command == "train" and args.seeds:
            _train_seeds(args)
        elif args.command == "train":
            summary, run_dir = _train(args)
            print(
                f"done: {summary['summed_steps']} summed steps, best eval score {summary['best_score']:.1f}, "
                f"{summary['steps_per_s']} steps/s -> {run_dir}"
            )
        elif args.command == "report":
            from chdrl.lab.report import make_report

            written = make_report(
                args.runs,
                args.out,
                command="chdrl " + " ".join(sys.argv[1:]) if argv is None else None,
                allow_damaged=args.allow_damaged,
                figures=not args.no_figures,
            )
            print(f"wrote {len(written)} files to {args.out}: {', '.join(sorted(written))}")
        elif args.command == "study":
            _study(args)
    except ChdrlError as exc:
        code = getattr(exc, "exit_code", 2)
        print(f"chdrl: {'error' if code == 2 else 'stopped'}: {exc}", file=sys.stderr)
        return code
    except OSError as exc:
        if exc.errno not in _FILE_ERRNOS:
            raise
        print(
            f"chdrl: error: cannot write '{exc.filename}' ({exc.strerror}); choose a writable --run-dir "
            f"(or --checkpoint-dir) or free space there",
            file=sys.stderr,
        )
        return 2
    except KeyboardInterrupt as exc:
        run_dir = getattr(exc, "run_dir", None)
        how = f"chdrl train --resume {run_dir}" if run_dir is not None else "chdrl train --resume <the run directory>"
        print(f"chdrl: interrupted; continue with: {how} (from its latest checkpoint)", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
