"""``chdrl study STUDY.yaml [--jobs N] [--checkpoint-dir DIR] [--backend ray [--address ADDR]]``: every (recipe,
seed) of a study, resumable.

A study file (paths relative to it)::

    recipes: [../recipes/cspc_hopper.yaml, ../recipes/sac_hopper.yaml]
    seeds: [0, 1, 2]
    total_steps: 300000                      # one summed-step budget for every run
    overrides: [flush_denormal=true]         # common to all runs (optional)
    out: results                             # the results folder
    report_with: [../study/cspc_hopper_seed*]   # other runs its report shows beside its own (optional)

Run ``<recipe name>_seed<seed>`` has the fixed directory ``<out>/<recipe name>_seed<seed>/`` and its log
at ``<out>/logs/<run>.log``. Each time the study is run, every run that is finished (``summary.json``
with ``summed_steps >= total_steps``) is skipped, one with a checkpoint is resumed (``chdrl train
--resume``), the others start afresh (a directory a killed run left before its first checkpoint is
cleared first): the same command continues an interrupted study where it stopped. Each run is a
``python -m chdrl.cli train`` process, ``jobs`` at once, with ``CHDRL_CORES`` (this process's cores:
its own ``CHDRL_CORES`` if set, else its CPU affinity; divided by ``jobs``) in its environment, in its
own process group; on Linux each dies with the study (``PR_SET_PDEATHSIG``). Ctrl-C (or SIGUSR1, for a
study in the background, which ignores SIGINT) pauses every run at
the end of its turn, after a checkpoint (SIGUSR1: the run resumes exactly); SIGTERM to the study stops them
within seconds, their turns cut (SIGTERM); a second Ctrl-C stops them at once. A run paused on its own
(SIGUSR1 to it) pauses the study: no later run starts, and the study ends when the runs going on end. A lock file ``<out>/logs/<run>.lock`` (the study's pid and
the run's) keeps a second study off a run that a live one is running. At the end the report of the
finished runs goes to ``<out>/report/``. ``--only RUN ...`` (run names or globs) runs just those, in
the order named, e.g. the ones that fit in the hours a machine is free; the report is then rendered only
once every run of the study is finished. With ``--backend ray`` each run is a Ray task instead, on a
local Ray or a cluster (:mod:`chdrl.lab.study_ray`).
"""

from __future__ import annotations

import difflib
import fnmatch
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from chdrl.core.errors import ChdrlError, RecipeError
from chdrl.core.launch import child_setup
from chdrl.lab.runlock import lock_holders

KEYS = {
    "recipes": "a list of recipe files, relative to the study file",
    "seeds": "a list of integer seeds, e.g. [0, 1, 2]",
    "total_steps": "one summed-step budget for every run, e.g. 300000",
    "overrides": "a list of 'key=value' recipe overrides common to every run (optional)",
    "out": "the results folder, relative to the study file unless absolute",
    "report_with": "a list of other run directories (globs, relative to the study file) its report shows beside "
    "its own runs, e.g. [../hopper/cspc_hopper_seed*] (optional)",
}
REQUIRED = ("recipes", "seeds", "total_steps", "out")


class StudyError(RecipeError):
    """A study file is invalid, or its folder holds something the study cannot continue from."""


@dataclass
class Study:
    source: Path
    recipes: list[Path]
    seeds: list[int]
    total_steps: int
    overrides: list[str]
    out: Path
    report_with: list[str] = field(default_factory=list)  # globs of other runs its report shows (not run by it)


@dataclass
class StudyRun:
    name: str
    recipe: Path
    seed: int
    dir: Path
    log: Path
    lock: Path
    resolved: dict  # the recipe this run trains (its recipe.yaml)
    recipe_model: object = field(default=None, repr=False)  # the same, validated (chdrl.config.Recipe)
    status: str = "fresh"  # finished | resume | fresh
    proc: subprocess.Popen | None = field(default=None, repr=False)


# --- the study file ---------------------------------------------------------------------------------


def _fail(path: Path, key: str, what: str) -> StudyError:
    return StudyError(f"study file '{path}': key '{key}' {what}")


def _str_list(path: Path, raw: dict, key: str, allow_empty: bool = False) -> list[str]:
    value = raw[key]
    if not isinstance(value, list) or (not value and not allow_empty) or not all(isinstance(v, str) for v in value):
        raise _fail(path, key, f"must be {KEYS[key]} (got {value!r})")
    return value


def load_study(path: str | Path) -> Study:
    """Read and validate a study file and every recipe it names (with the study's overrides, seeds, budget)."""
    from chdrl.config import load_recipe
    from chdrl.config.files import read_yaml_file

    path = Path(path)
    if not path.is_file():
        raise StudyError(f"study file '{path}' not found")
    raw = read_yaml_file(path, "study file", StudyError)
    if not isinstance(raw, dict):
        raise StudyError(f"study file '{path}': must be a YAML mapping with keys {', '.join(KEYS)}")
    for key in raw:
        if key not in KEYS:
            close = difflib.get_close_matches(str(key), list(KEYS), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise StudyError(f"study file '{path}': unknown key '{key}'{hint}; valid keys: {', '.join(KEYS)}")
    for key in REQUIRED:
        if key not in raw:
            raise _fail(path, key, f"is required: {KEYS[key]}")
    recipes = _str_list(path, raw, "recipes")
    seeds = raw["seeds"]
    if not isinstance(seeds, list) or not seeds or not all(type(s) is int for s in seeds):  # bool is no seed
        raise _fail(path, "seeds", f"must be {KEYS['seeds']} (got {seeds!r})")
    if len(set(seeds)) != len(seeds):
        raise _fail(path, "seeds", f"lists a seed twice (got {seeds!r})")
    total = raw["total_steps"]
    if not isinstance(total, int) or isinstance(total, bool) or total <= 0:
        raise _fail(path, "total_steps", f"must be a positive integer, {KEYS['total_steps']} (got {total!r})")
    overrides = _str_list(path, raw, "overrides", allow_empty=True) if raw.get("overrides") is not None else []
    for text in overrides:
        key = text.split("=", 1)[0].strip()
        if key in ("seed", "total_steps"):
            raise _fail(
                path,
                "overrides",
                f"sets '{key}', which the study's '{'seeds' if key == 'seed' else key}' key sets; drop '{text}'",
            )
    if not isinstance(raw["out"], str) or not raw["out"]:
        raise _fail(path, "out", f"must be {KEYS['out']} (got {raw['out']!r})")
    base = path.parent
    files = [base / r for r in recipes]
    for i, file in enumerate(files):
        if not file.is_file():
            raise _fail(
                path,
                f"recipes.{i}",
                f"names '{recipes[i]}', not found at '{file}' (recipe paths are relative to the study file)",
            )
    for file in files:  # every recipe and override is valid before any run starts
        try:
            load_recipe(file, overrides + [f"total_steps={total}", f"seed={seeds[0]}"])
        except RecipeError as exc:
            raise StudyError(f"study file '{path}', recipe '{file}': {exc}") from None
    report_with = _str_list(path, raw, "report_with") if raw.get("report_with") is not None else []
    return Study(
        source=path,
        recipes=files,
        seeds=list(seeds),
        total_steps=total,
        overrides=overrides,
        out=base / raw["out"],
        report_with=report_with,
    )


def report_runs(study: Study) -> list[Path]:
    """The run directories ``report_with`` names now (a pattern that matches none yet: a note on stderr)."""
    found: list[Path] = []
    for pattern in study.report_with:
        matched = sorted(
            Path(os.path.normpath(p))
            for p in study.source.parent.glob(pattern)  # no 'x/../y' in reports
            if (p / "recipe.yaml").is_file()
        )
        if not matched:
            print(
                f"chdrl study: note: report_with '{pattern}' matches no run directory (yet) under "
                f"'{study.source.parent}'; its report leaves it out",
                file=sys.stderr,
            )
        found += [p for p in matched if p not in found]
    return found


# --- the runs and their state -------------------------------------------------------------------------


def take_lock(run: StudyRun) -> None:
    for _ in range(2):
        try:
            fd = os.open(run.lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            if lock_holders(run.lock):
                raise StudyError(_locked_message(run)) from None
            run.lock.unlink(missing_ok=True)  # stale: its study and run are gone
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()}\n")
        return
    raise StudyError(_locked_message(run))


def _locked_message(run: StudyRun) -> str:
    return (
        f"run directory '{run.dir}' is locked by live process(es) {lock_holders(run.lock)} (lock file "
        f"'{run.lock}'); wait for that study to end or stop it (a lock whose processes are gone is ignored)"
    )


def release_lock(run: StudyRun) -> None:
    try:
        if int(run.lock.read_text().split()[0]) == os.getpid():
            run.lock.unlink()
    except (OSError, ValueError, IndexError):
        pass


def reached_budget(run_dir: Path, total_steps: int) -> bool:
    """A run is finished when its ``summary.json`` (written only at the end) says it reached the study's budget."""
    try:
        return json.loads((run_dir / "summary.json").read_text()).get("summed_steps", 0) >= total_steps
    except (OSError, json.JSONDecodeError, AttributeError):
        return False


def run_failure(run: StudyRun, study: Study, code: int) -> str | None:
    """Why an ended run process counts as failed (``None``: it did not): an exit code other than 0, or exit 0
    without a summary at the study's budget (the next study continues it, so it must not pass as done)."""
    if code != 0:
        return f"{run.name} (exit {code}, see {run.log})"
    if not reached_budget(run.dir, study.total_steps):
        return (
            f"{run.name} (exited 0 without a summary.json at {study.total_steps} summed steps in {run.dir}, "
            f"see {run.log})"
        )
    return None


def plan(study: Study, checkpoint_dir: Path | None = None, check_locks: bool = True) -> list[StudyRun]:
    """Every (recipe, seed), seed by seed, with its status; raises on a folder the study cannot continue (and,
    with ``check_locks``, on a run a live study is running)."""
    from chdrl.config import load_recipe, recipe_differences
    from chdrl.core.checkpoint import checkpoint_dir as recorded_dir
    from chdrl.core.checkpoint import list_checkpoints

    runs, names = [], {}
    for seed in study.seeds:
        for file in study.recipes:
            recipe = load_recipe(file, study.overrides + [f"total_steps={study.total_steps}", f"seed={seed}"])
            name = f"{recipe.name}_seed{seed}"
            if name in names:
                raise StudyError(
                    f"study file '{study.source}': recipes '{names[name]}' and '{file}' share the name "
                    f"'{recipe.name}' (run directory {name}); give one of them another 'name'"
                )
            names[name] = file
            logs = study.out / "logs"
            runs.append(
                StudyRun(
                    name=name,
                    recipe=file,
                    seed=seed,
                    dir=study.out / name,
                    log=logs / f"{name}.log",
                    lock=logs / f"{name}.lock",
                    resolved=recipe.to_dict(),
                    recipe_model=recipe,
                )
            )
    for run in runs:
        folder = checkpoint_dir / run.name if checkpoint_dir is not None else None
        has_recipe = (run.dir / "recipe.yaml").is_file()
        if has_recipe:
            made = yaml.safe_load((run.dir / "recipe.yaml").read_text()) or {}
            keys = recipe_differences(made, run.recipe_model)  # a key added to chdrl since is no difference
            if keys:
                raise StudyError(
                    f"run directory '{run.dir}' was made with another recipe (differs in: "
                    f"{', '.join(keys)}); move it away, or restore the study file it came from"
                )
        if has_recipe and reached_budget(run.dir, study.total_steps):
            run.status = "finished"
            if run.lock.exists() and not lock_holders(run.lock):  # killed before it saw this run end
                run.lock.unlink(missing_ok=True)
            continue
        found = list_checkpoints(run.dir, folder)
        if folder is not None and not found and has_recipe and list_checkpoints(run.dir):
            raise StudyError(
                f"run '{run.name}' has its checkpoints in '{recorded_dir(run.dir)}', not under "
                f"--checkpoint-dir {checkpoint_dir}; pass that folder's parent, or move them there"
            )
        if found and has_recipe:
            run.status = "resume"
        elif found:
            raise StudyError(
                f"'{checkpoint_dir / run.name if folder else run.dir}' holds checkpoints but run "
                f"directory '{run.dir}' has no recipe.yaml; delete the checkpoints to start afresh"
            )
        if check_locks and lock_holders(run.lock):
            raise StudyError(_locked_message(run))
    return runs


def select(runs: list[StudyRun], only: list[str], source: Path) -> list[StudyRun]:
    """The runs ``--only`` names (run names or shell globs such as ``c3sac_*``), in the order named."""
    names = [r.name for r in runs]
    chosen: list[StudyRun] = []
    for pattern in only:
        hits = [r for r in runs if fnmatch.fnmatchcase(r.name, pattern)]
        if not hits:
            close = difflib.get_close_matches(pattern, names, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise StudyError(f"--only '{pattern}' names no run of study '{source}'{hint}; its runs: {', '.join(names)}")
        chosen += [r for r in hits if r not in chosen]
    return chosen


LAUNCH_MARK = "# chdrl study "  # the line _launch writes into a run's log before each process it starts


def last_process_failed(log: Path) -> bool:
    """Whether the run's log shows a traceback after the last process the study started for it."""
    try:
        text = log.read_text(errors="replace")
    except OSError:
        return False
    return "Traceback (most recent call last)" in text[text.rfind(LAUNCH_MARK) + 1 :]


def _finished_figures(run_dir: Path) -> tuple[dict[str, float], str, str]:
    """A finished run's latest score of each agent, and its final / best score as the report counts them, all
    capped at its budget (a scoring past ``total_steps``, which a run made before the cap may hold, counts in
    none), and its wall time."""
    from chdrl.core.curves import capped
    from chdrl.lab.report.runs import ReportError, load_run

    summary = json.loads((run_dir / "summary.json").read_text())  # valid JSON: plan() read it as finished
    wall = f"{summary['wall_time_s']:.0f}" if "wall_time_s" in summary else "-"
    try:
        record = load_run(run_dir)
        budget = record.budget
        latest = {a: c[-1][1] for a, c in capped(record.curves, budget).items() if c}
        return latest, f"{record.final_return_at(budget):.1f} / {record.max_average_return_at(budget):.1f}", wall
    except (ReportError, ValueError, IndexError):  # no scoring within the budget, or files the report refuses
        return {}, "-", wall


def study_status(path: str | Path, checkpoint_dir: str | Path | None = None) -> str:
    """``chdrl study STUDY --status``: each run's state (finished, running, resumes at its checkpoint, starts) with
    its latest summed step and scores, read from the folders only: nothing is started, locked or changed. A
    finished run's scores count only its scorings within the budget, as the report's figures do."""
    study = path if isinstance(path, Study) else load_study(path)
    checkpoint_dir = Path(checkpoint_dir) if checkpoint_dir is not None else None
    runs = plan(study, checkpoint_dir, check_locks=False)
    counts: dict[str, int] = {}
    lines = [
        "| run | state | summed step | latest scores | final / best | wall time (s) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for run in runs:
        holders = lock_holders(run.lock) if run.status != "finished" else []
        state = "running" if holders else {"finished": "finished", "resume": "resumes", "fresh": "starts"}[run.status]
        counts[state] = counts.get(state, 0) + 1
        step, scores = run_progress(run.dir) if run.dir.is_dir() else (0, {})
        where = f"{step}"
        if state == "resumes":
            where += f" (checkpoint {_checkpoint_step(run, checkpoint_dir)})"
        elif state == "starts" and step > 0:
            where += " (no checkpoint: starts again at 0)"
        if state in ("resumes", "starts") and last_process_failed(run.log):
            where += f"; its last process failed: see {run.log}"
        elif state == "running":
            pace = run_pace(run.dir, study.total_steps)
            shown_pace = (
                f"; {pace[0]:.{0 if pace[0] >= 10 else 1}f} steps/s, ~{pace[1] / 60:.0f} min left" if pace else ""
            )
            where += f" (pids {' '.join(map(str, holders))}{shown_pace})"
        final = wall = "-"
        if state == "finished":
            scores, final, wall = _finished_figures(run.dir)
        shown = ", ".join(f"{a} {v:.1f}" for a, v in sorted(scores.items())) or "-"
        lines.append(f"| {run.name} | {state} | {where} | {shown} | {final} | {wall} |")
    order = ("finished", "running", "resumes", "starts")
    head = f"study {study.source}: {len(runs)} runs at {study.total_steps} summed steps: " + ", ".join(
        f"{counts[k]} {k}" for k in order if k in counts
    )
    return "\n".join([head, ""] + lines) + "\n"


# --- running ------------------------------------------------------------------------------------------


def _cores() -> int:
    """The cores this study shares among its runs: ``CHDRL_CORES`` when set (a study given part of a machine that
    runs something else: two studies at once, each with all the cores, over-subscribe it), else the affinity mask."""
    from chdrl.core.cores import available_cores

    return available_cores()


PAUSED_EXIT = 138  # a run's exit code when SIGUSR1 paused it (chdrl.cli.EXIT_CODES)


class StudyPaused(KeyboardInterrupt):
    """A run was paused from outside (SIGUSR1 to the run): the study started no run after it and ended once the
    runs going on ended; running the study again continues every run."""

    def __init__(self, failed: list[str], not_started: list[str]):
        super().__init__(f"a run was paused; {len(not_started)} run(s) not started")
        self.failed, self.not_started = failed, not_started


class _Terminated(KeyboardInterrupt):
    """SIGTERM to the study (a scheduler's): its runs are stopped quickly, each cutting its turn (chdrl.core.safety)."""


def _on_signals_interrupt() -> dict | None:
    """SIGTERM to the study stops it as Ctrl-C does, but its runs stop quickly (:class:`_Terminated`). SIGUSR1
    pauses it as Ctrl-C does: a study started in the background (``nohup ... &``) ignores SIGINT, so SIGUSR1 is
    its pause. Returns the old handlers."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def terminate(signum, frame):
        raise _Terminated

    def pause(signum, frame):
        raise KeyboardInterrupt

    return {
        signal.SIGTERM: signal.signal(signal.SIGTERM, terminate),
        signal.SIGUSR1: signal.signal(signal.SIGUSR1, pause),
    }


def _stop(running: list[StudyRun], patient: bool, quick: bool = False) -> None:
    """Stop the runs still going, each once, with a checkpoint: SIGUSR1 (a pause: each run stops at the end of
    its turn, so its resume continues exactly as if it had never stopped), or with ``quick`` (the study got
    SIGTERM) SIGTERM (each run cuts its turn at its next chunk: seconds, and the schedule as cut). Wait for them
    (``patient``: as long as they need, a second Ctrl-C kills them; else 30 s), then kill what is left."""
    alive = [r for r in running if r.proc.poll() is None]
    for run in alive:
        run.proc.send_signal(signal.SIGTERM if quick else signal.SIGUSR1)
    if alive and patient:
        when = "within seconds (their turns cut)" if quick else "at the end of their turns (they resume exactly)"
        print(
            f"chdrl study: stopping {len(alive)} run(s) {when}, after a checkpoint (Ctrl-C again: stop them now)",
            file=sys.stderr,
        )
    try:
        for run in alive:
            run.proc.wait(timeout=None if patient else 30)
    except (KeyboardInterrupt, subprocess.TimeoutExpired):
        for run in alive:
            if run.proc.poll() is None:
                run.proc.kill()
            run.proc.wait()
    finally:
        for run in running:
            release_lock(run)


def command(run: StudyRun, study: Study, checkpoint_dir: Path | None, status: str | None = None) -> list[str]:
    """The ``chdrl train`` command of a run, for its status (or ``status``: "fresh" / "resume")."""
    cmd = [sys.executable, "-m", "chdrl.cli", "train"]
    if (status or run.status) == "resume":
        cmd += ["--resume", str(run.dir.absolute())]
    else:
        cmd += [
            str(run.recipe.absolute()),
            *study.overrides,
            f"total_steps={study.total_steps}",
            f"seed={run.seed}",
            "--run-dir",
            str(study.out.absolute()),
            "--run-name",
            run.name,
        ]
    if checkpoint_dir is not None:
        cmd += ["--checkpoint-dir", str(checkpoint_dir.absolute())]
    return cmd + ["--no-progress"]


def _launch(run: StudyRun, study: Study, checkpoint_dir: Path | None, env: dict, preexec) -> None:
    take_lock(run)
    if run.status == "fresh" and run.dir.exists():  # a killed run's start, before its first checkpoint
        shutil.rmtree(run.dir)
    cmd = command(run, study, checkpoint_dir)
    log = open(run.log, "a" if run.status == "resume" else "w")
    log.write(f"{LAUNCH_MARK}{study.source} ({run.status}) {time.strftime('%Y-%m-%d %H:%M:%S')}: {' '.join(cmd)}\n")
    log.flush()
    try:
        run.proc = subprocess.Popen(
            cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env, preexec_fn=preexec
        )
    finally:
        log.close()
    run.lock.write_text(f"{os.getpid()}\n{run.proc.pid}\n")


def _last_row(csv: Path) -> tuple[int, float] | None:
    try:
        with open(csv, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - 256))
            lines = fh.read().decode(errors="replace").split()
        step, value = lines[-1].split(",")
        return int(step), float(value)
    except (OSError, IndexError, ValueError):
        return None


def run_progress(run_dir: Path) -> tuple[int, dict[str, float]]:
    """A running run's latest summed step (any scalar row) and each agent's latest evaluation score."""
    step, scores = 0, {}
    for csv in sorted((run_dir / "scalars").glob("*/*.csv")):
        row = _last_row(csv)
        if row is not None:
            step = max(step, row[0])
            if csv.name == "eval_score.csv":
                scores[csv.parent.name] = row[1]
    return step, scores


def run_pace(run_dir: Path, total_steps: int, window_s: float = 300.0) -> tuple[float, float] | None:
    """A running run's pace now: summed steps per second over at least its last ``window_s`` seconds of run time, and
    the seconds its budget still needs at that pace. The times are the ``coop/wall_time_s`` rows (summed step, seconds
    since the run began, carried over resumes), extended to the latest scalar row written since (its file's mtime,
    past the time file's), so the pace is the process's own once it has run a while, not a pace from before a resume
    or under another load. ``None`` before there are two points or when no time passed between them."""
    wall_csv = run_dir / "scalars" / "coop" / "wall_time_s.csv"
    try:
        points = [(int(a), float(b)) for a, b in (line.split(",") for line in wall_csv.read_text().split())]
        wall_mtime = wall_csv.stat().st_mtime
    except (OSError, ValueError):
        return None
    latest = max(
        (
            (row[0], csv.stat().st_mtime)
            for csv in (run_dir / "scalars").glob("*/*.csv")
            if (row := _last_row(csv)) is not None
        ),
        default=None,
    )
    if points and latest is not None and latest[0] > points[-1][0] and latest[1] > wall_mtime:
        points.append((latest[0], points[-1][1] + latest[1] - wall_mtime))
    if len(points) < 2:
        return None
    step, wall = points[-1]
    since = next((p for p in reversed(points[:-1]) if wall - p[1] >= window_s), points[0])
    if wall <= since[1] or step <= since[0]:
        return None
    rate = (step - since[0]) / (wall - since[1])
    return rate, max(0, total_steps - step) / rate


def _checkpoint_step(run: StudyRun, checkpoint_dir: Path | None) -> int:
    from chdrl.core.checkpoint import list_checkpoints

    found = list_checkpoints(run.dir, checkpoint_dir / run.name if checkpoint_dir is not None else None)
    return int(found[-1].stem.split("_")[1]) if found else 0


@dataclass
class StudyResult:
    out: Path
    skipped: list[str]
    resumed: list[str]
    started: list[str]
    report: Path | None

    def describe(self) -> str:
        parts = [f"{len(self.skipped)} finished before", f"{len(self.resumed)} resumed", f"{len(self.started)} started"]
        where = f"; report -> {self.report}" if self.report else ""
        return f"study done: {', '.join(parts)} ({self.out}){where}"


def _run_processes(
    pending: list[StudyRun], study: Study, checkpoint_dir: Path | None, jobs: int, on_poll, poll_s: float
) -> list[str]:
    """Each run a ``chdrl train`` process on this machine, ``jobs`` at once; returns the failed runs."""
    env = {**os.environ, "CHDRL_CORES": str(max(1, _cores() // jobs))}
    preexec = child_setup()
    pending, running, ended, failed = list(pending), [], [], []
    paused = False  # a run paused from outside (SIGUSR1 to it): no new run starts, the others go on
    try:
        while pending or running:
            while pending and len(running) < jobs and not paused:
                run = pending.pop(0)
                _launch(run, study, checkpoint_dir, env, preexec)
                running.append(run)
            if paused and not running:
                break
            time.sleep(poll_s)
            for run in list(running):
                if run.proc.poll() is not None:
                    running.remove(run)
                    release_lock(run)
                    ended.append(run)
                    paused = paused or run.proc.returncode == PAUSED_EXIT
                    if (why := run_failure(run, study, run.proc.returncode)) is not None:
                        failed.append(why)
            on_poll(running, ended)
    except BaseException as exc:  # Ctrl-C, SIGTERM (as an exception), a bug: no run goes on without the study
        _stop(running, patient=isinstance(exc, KeyboardInterrupt), quick=isinstance(exc, _Terminated))
        raise
    if paused:
        raise StudyPaused(failed, [r.name for r in pending])
    return failed


def run_study(
    path: str | Path | Study,
    jobs: int = 1,
    checkpoint_dir: str | Path | None = None,
    progress: bool = True,
    poll_s: float = 0.5,
    backend: str = "process",
    address: str | None = None,
    only: list[str] | None = None,
    render_report: bool = True,
) -> StudyResult:
    """Every run of a study, resumable, then its report.

    Args:
        path: a study file, or a :class:`Study` built in code (``chdrl train --seeds --jobs``).
        jobs: how many runs at once (``backend: process``).
        checkpoint_dir: checkpoints in ``<checkpoint_dir>/<run>/``, outside the results folder.
        progress: one progress bar for the study.
        poll_s: how often the runs are polled, in seconds.
        backend: "process" (a process per run, ``jobs`` at once, here; "processes" is accepted too) or "ray"
            (Ray tasks, on a local Ray or the cluster at ``address``: :mod:`chdrl.lab.study_ray`).
        address: with ``backend="ray"``, the cluster (``HOST:PORT`` or ``auto``).
        only: the runs these names or globs match, in that order.
        render_report: render ``<out>/report/`` at the end (with ``only``: once every run is finished).

    Returns:
        A ``StudyResult``: the runs and how each ended (``describe()`` says it in lines).
    """
    from chdrl.core.progress import progress_bar
    from chdrl.lab.report import make_report

    backend = "process" if backend == "processes" else backend
    if backend not in ("process", "ray"):
        raise ChdrlError(f"--backend must be 'process' or 'ray', got '{backend}'")
    if jobs < 1:
        raise ChdrlError(f"--jobs must be >= 1, got {jobs}")
    if address is not None and backend != "ray":
        raise ChdrlError("--address is the Ray cluster to run on; add --backend ray")
    if backend == "ray":
        from chdrl.core.ray_runtime import check_reachable, import_ray

        import_ray()  # the extra missing, or nothing at --address: say so before anything starts
        if address is not None:
            check_reachable(address)
    study = path if isinstance(path, Study) else load_study(path)
    checkpoint_dir = Path(checkpoint_dir) if checkpoint_dir is not None else None
    runs = plan(study, checkpoint_dir, check_locks=False)
    chosen = select(runs, only, study.source) if only else runs
    for run in chosen:  # a run that a live study runs is refused; with --only, another may run the rest
        if run.status != "finished" and lock_holders(run.lock):
            raise StudyError(_locked_message(run))
    for file in study.recipes:
        every = next(r.resolved for r in runs if r.recipe == file).get("checkpoint", {}).get("every")
        if every is None:
            print(
                f"chdrl study: note: '{file}' has checkpoint.every: null, so an interrupted run of it starts "
                f"over (add e.g. checkpoint.every={max(1, study.total_steps // 10)} to the overrides)",
                file=sys.stderr,
            )
    for run in chosen:
        step = run_progress(run.dir)[0] if run.status == "fresh" and run.dir.is_dir() else 0
        if step > 0:
            where = f"under --checkpoint-dir {checkpoint_dir}" if checkpoint_dir is not None else f"in {run.dir}"
            print(
                f"chdrl study: note: run '{run.name}' reached summed step {step} but has no checkpoint {where}, "
                f"so it starts again at 0 (its folder is replaced)",
                file=sys.stderr,
            )
    (study.out / "logs").mkdir(parents=True, exist_ok=True)
    total = study.total_steps
    pending = [r for r in chosen if r.status != "finished"]
    skipped = [r.name for r in chosen if r.status == "finished"]
    resumed = [r.name for r in pending if r.status == "resume"]
    started = [r.name for r in pending if r.status == "fresh"]
    base = {r.name: total if r.status == "finished" else _checkpoint_step(r, checkpoint_dir) for r in chosen}
    bar = progress_bar(total * len(chosen), progress, "study")

    def on_poll(running: list[StudyRun], ended: list[StudyRun]) -> None:
        """One progress display for the whole study: runs done / running / left, each running run's step and scores."""
        postfix = {}
        for run in ended:
            base[run.name] = total
        for run in running:
            step, scores = run_progress(run.dir)
            base[run.name] = max(base[run.name], step)
            postfix[run.name] = f"{step} " + " ".join(f"{a}={s:.0f}" for a, s in sorted(scores.items()))
        done = len(skipped) + len(ended)
        bar.set_description(
            f"study: {done} done, {len(running)} running, {len(chosen) - done - len(running)} left", refresh=False
        )
        bar.set_postfix(postfix, refresh=False)
        bar.update(max(0, sum(base.values()) - bar.n))

    previous = _on_signals_interrupt()
    try:
        if backend == "ray":
            from chdrl.lab.study_ray import run_on_ray

            failed = run_on_ray(
                study,
                pending,
                checkpoint_dir,
                address,
                on_poll,
                poll_s,
                _cores(),
                command=command,
                take_lock=take_lock,
                release_lock=release_lock,
                run_failure=run_failure,
            )
        else:
            failed = _run_processes(pending, study, checkpoint_dir, jobs, on_poll, poll_s)
    finally:
        bar.close()
        for signum, handler in (previous or {}).items():
            signal.signal(signum, handler)
    report = None
    whole = not only or all(reached_budget(r.dir, total) for r in runs)  # --only: no report of part of a study
    if render_report and whole and any((r.dir / "summary.json").is_file() for r in runs):
        report = study.out / "report"
        make_report([study.out, *report_runs(study)], report, command=f"chdrl study {study.source}")
    if failed:
        raise ChdrlError(
            f"{len(failed)} of {len(runs)} runs failed: {'; '.join(failed)}; run the study again to retry them"
        )
    return StudyResult(out=study.out, skipped=skipped, resumed=resumed, started=started, report=report)
