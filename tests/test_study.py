"""``chdrl study``: a tiny 2 recipes x 2 seeds study on Pendulum-v1, SIGKILLed mid-way and run again, ends
like an uninterrupted one; finished runs are not re-run; bad study files are one line, exit 2."""

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from forked_cli import chdrl_process, count_as_chdrl

from chdrl.cli import main
from chdrl.config import load_recipe
from chdrl.core.checkpoint import checkpoint_dir, list_checkpoints, record_checkpoint_dir
from chdrl.core.errors import ChdrlError, RecipeError
from chdrl.lab.study import (
    LAUNCH_MARK,
    Study,
    StudyError,
    load_study,
    lock_holders,
    plan,
    report_runs,
    run_study,
    select,
    study_status,
)

ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "network.hidden=[32,32]",
    "eval.episodes=2",
    "eval.heldout_episodes=1",
    "checkpoint.every=200",
    "checkpoint.keep=2",
    "agents.sac.random_steps=200",
    "agents.sac.update_after=200",
    "agents.sac.batch_size=32",
    "agents.sac.updates_per_step=0.25",
]  # the study's machinery is under test, not SAC: a quarter of the updates
SAC = ["name=tiny_sac", "eval.every=200"]
CSPC = [
    "name=tiny_cspc",
    "coop.worker=false",
    "coop.warmup_steps=200",
    "coop.iteration_steps=200",
    "memory.global_capacity=5000",
    "memory.local_capacity=1000",
    "memory.min_local=200",
    "agents.ppo.rollout_steps=200",
    "agents.ppo.epochs=2",
    "agents.ppo.value_epochs=2",
    "agents.cem.pop_size=4",
    "agents.cem.parents=2",
]
TOTAL = 800  # CSPC: warm-up 200, then one iteration of 3 x 200
RECIPES = "study_recipes"
RUNS = ["tiny_sac_seed0", "tiny_cspc_seed0", "tiny_sac_seed1", "tiny_cspc_seed1"]


def _study_cmd(path, *args):
    return [sys.executable, "-m", "chdrl.cli", "study", str(path), "--no-progress", *map(str, args)]


def _study_process(path, *args, **popen) -> subprocess.Popen:
    """``chdrl study`` in a process of its own, its runs in theirs (each forked from its parent:
    tests/forked_cli.py)."""
    return chdrl_process(_study_cmd(path, *args)[3:], **popen)


@pytest.fixture
def forked_runs_are_chdrl():
    """Run locks held by processes forked from this one count as held (their command line is this process's)."""
    with count_as_chdrl():
        yield


class _Ended:
    """A run's process as the study loop polls it, for a run made in this process (it has ended)."""

    def __init__(self, code: int):
        self.returncode, self.pid = code, os.getpid()

    def poll(self) -> int:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        return self.returncode


@contextlib.contextmanager
def _runs_here():
    """The study's runs made in this process: each ``chdrl train`` command the study launches (its lock, its
    log's launch line, its output into that log, its CHDRL_CORES share) runs through ``chdrl.cli.main`` here, not
    in a new Python process (suite time: torch's import per run). The study loop is the same; the tests below that
    start a study as a process (SIGKILL, Ctrl-C) keep its runs in their own processes, so a seed computes the same
    in either."""
    import types

    from chdrl.lab import study as study_mod

    def popen(cmd, stdout, stderr, stdin, env, preexec_fn):
        assert cmd[1:4] == ["-m", "chdrl.cli", "train"] and stderr == subprocess.STDOUT, cmd
        with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stdout):
            mp.setenv("CHDRL_CORES", env["CHDRL_CORES"])
            code = main(cmd[3:])
        return _Ended(code)

    with pytest.MonkeyPatch.context() as mp:  # the study module's Popen only (a run's own git calls keep theirs)
        mp.setattr(study_mod, "subprocess", types.SimpleNamespace(**{**vars(subprocess), "Popen": popen}))
        yield


@pytest.fixture(scope="module", autouse=True)
def lighter_reports():
    """The study's machinery is under test here, not its report's statistics or figures (tests/test_report.py
    tests both): the reports it renders in this process (run_study renders in its caller) bootstrap 200
    resamples, not the shipped 2000, and draw no PNG (``figures=False``, as ``chdrl report --no-figures``)."""
    from helpers import reports_without_figures

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr("chdrl.lab.report.stats.RESAMPLES", 200)
        reports_without_figures(mp)
        yield


@pytest.fixture(scope="module")
def recipes(tmp_path_factory):
    folder = tmp_path_factory.mktemp(RECIPES, numbered=False)
    for name, base, extra in [("sac.yaml", "sac.yaml", SAC), ("cspc.yaml", "cspc.yaml", CSPC)]:
        recipe = load_recipe(ROOT / "recipes/pendulum" / base, TINY + extra)
        (folder / name).write_text(yaml.safe_dump(recipe.to_dict()))
    return folder


def _write_study(folder: Path, results: str, **changes) -> Path:
    """A study file in ``folder``; its recipes (the ``recipes`` fixture's folder beside it) by relative path."""
    recipes = [f"../{RECIPES}/sac.yaml", f"../{RECIPES}/cspc.yaml"]
    study = {
        "recipes": recipes,
        "seeds": [0, 1],
        "total_steps": TOTAL,
        "overrides": ["eval.episodes=1"],
        "out": results,
        **changes,
    }
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "study.yaml"
    path.write_text(yaml.safe_dump(study))
    return path


def _eval_curves(out: Path) -> dict[str, str]:
    return {
        f"{run}/{p.parent.name}": p.read_text()
        for run in RUNS
        for p in sorted((out / run / "scalars").glob("*/eval_score.csv"))
    }


@pytest.fixture(scope="module")
def reference(recipes):
    """The same study, uninterrupted (the study loop and its runs in this process: ``_runs_here``)."""
    path = _write_study(recipes.parent / "ref", "results")
    with _runs_here():
        result = run_study(path, jobs=2, progress=False)
    assert sorted(result.started) == sorted(RUNS) and not result.skipped and not result.resumed
    return result.out


def _run_lines(log: Path) -> list[str]:
    """A run's log lines, less multiprocessing's resource-tracker warning, which that run's tracker process
    may append a moment after the run itself has ended (a race with reading the log, not a re-run)."""
    return [
        line for line in log.read_text().splitlines() if "resource_tracker" not in line and "warnings.warn(" not in line
    ]


def _finished(out: Path) -> list[str]:
    return [r for r in RUNS if (out / r / "summary.json").is_file()]


def _midway(out: Path, ck: Path) -> list[str]:
    """Once a run has finished: the runs with no summary whose latest checkpoint is short of the budget (they
    resume part-way); else none."""
    finished = _finished(out)
    if not finished:
        return []
    steps = {r: [int(c.stem.split("_")[1]) for c in list_checkpoints(out / r, ck / r)] for r in RUNS}
    return [r for r in RUNS if r not in finished and steps[r] and steps[r][-1] < TOTAL]


def _stat(pid: int) -> tuple[str, int] | None:
    """A process's state letter and parent pid (/proc/<pid>/stat), None once it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return fields[0], int(fields[1])


def _tree(pid: int) -> list[int]:
    """``pid`` and every process under it."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (stat := _stat(int(entry.name))):
            children.setdefault(stat[1], []).append(int(entry.name))
    tree, todo = [], [pid]
    while todo:
        tree.append(todo.pop())
        todo += children.get(tree[-1], [])
    return tree


def _freeze(pid: int) -> list[int]:
    """SIGSTOP ``pid`` (first: it starts no run after) and every process under it, until no new one appears, each
    waited for until /proc shows it stopped (or gone): none of them writes a file until thawed. Their pids."""
    frozen: list[int] = []
    while new := [p for p in _tree(pid) if p not in frozen]:
        for p in new:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p, signal.SIGSTOP)
        frozen += new
        deadline = time.time() + 60
        while any((s := _stat(p)) and s[0] not in "tTZX" for p in new):
            if time.time() > deadline:
                _thaw(frozen)
                raise AssertionError(f"a process under {pid} did not stop on SIGSTOP")
            time.sleep(0.01)
    return frozen


def _thaw(pids: list[int]) -> None:
    for p in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(p, signal.SIGCONT)


def test_sigkill_mid_study_then_rerun_matches_uninterrupted(recipes, reference, tmp_path, forked_runs_are_chdrl):
    path = _write_study(recipes.parent / "killed", "results")
    out, ck = path.parent / "results", tmp_path / "ck"
    proc = _study_process(
        path, "--jobs", 2, "--checkpoint-dir", ck, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    # The kill lands mid-way under any load: once the files show one run finished and another part-way (a
    # checkpoint short of the budget, no summary), the study and its runs are stopped (SIGSTOP) and the files
    # read again; the SIGKILL goes to the study while they still show that, so it is what the kill leaves
    deadline, partial, frozen = time.time() + 300, [], []
    while time.time() < deadline and proc.poll() is None:
        if _midway(out, ck):
            frozen = _freeze(proc.pid)
            partial = _midway(out, ck)
            if partial:
                break
            _thaw(frozen)
        time.sleep(0.05)
    assert proc.poll() is None, "the study ended before it could be killed"
    assert partial, "no run was part-way with a checkpoint once another had finished"
    children = [int(p.read_text().split()[1]) for p in (out / "logs").glob("*.lock") if len(p.read_text().split()) > 1]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    _thaw(frozen)  # the runs died with the study (PR_SET_PDEATHSIG); anything else under it may end
    assert children
    deadline = time.time() + 20
    while time.time() < deadline and any(lock_holders(out / "logs" / f"{r}.lock") for r in RUNS):
        time.sleep(0.1)
    assert not any(lock_holders(out / "logs" / f"{r}.lock") for r in RUNS), "a run outlived the killed study"
    finished = _finished(out)
    kept = {r: ((out / r / "summary.json").stat().st_mtime_ns, _run_lines(out / "logs" / f"{r}.log")) for r in finished}
    status = {
        line.split(" | ")[0][2:]: line.split(" | ")[1:3]
        for line in study_status(path, checkpoint_dir=ck).splitlines()
        if line.startswith("| tiny_")
    }  # read-only
    for run in RUNS:
        state, where = status[run]
        step = max((int(c.stem.split("_")[1]) for c in list_checkpoints(out / run, ck / run)), default=None)
        if run in finished:
            summary = json.loads((out / run / "summary.json").read_text())
            assert state == "finished" and f"| {summary['final_score']:.1f} / {summary['best_score']:.1f} | " in next(
                line for line in study_status(path, checkpoint_dir=ck).splitlines() if line.startswith(f"| {run} |")
            )
        elif step is not None:
            assert state == "resumes" and where.endswith(f"(checkpoint {step})")
        else:
            assert state == "starts"
    assert {s for s, _ in status.values()} >= {"finished", "resumes"}

    with _runs_here():  # the same study, run again (its runs in this process)
        again = run_study(path, jobs=2, checkpoint_dir=ck, progress=False)
    assert sorted(again.skipped) == sorted(finished) and set(partial) <= set(again.resumed)
    assert sorted(again.skipped + again.resumed + again.started) == sorted(RUNS)
    assert _eval_curves(out) == _eval_curves(reference) and len(_eval_curves(out)) == 8  # 1 + 3 agents, 2 seeds
    for run in RUNS:
        summary = json.loads((out / run / "summary.json").read_text())
        assert summary["summed_steps"] == TOTAL
        assert checkpoint_dir(out / run) == (ck / run).absolute()  # recorded in the run's checkpoints.txt
    for run, (mtime, log) in kept.items():  # finished runs were not re-run
        assert (out / run / "summary.json").stat().st_mtime_ns == mtime
        assert _run_lines(out / "logs" / f"{run}.log") == log
    assert not list(out.rglob("checkpoint_*.pt")) and len(list(ck.rglob("checkpoint_*.pt"))) == 8
    assert not list((out / "logs").glob("*.lock"))
    readme = (out / "report" / "README.md").read_text()
    assert f"Pendulum-v1 at {TOTAL} steps" in readme and "tiny_cspc" in readme


def test_ctrl_c_pauses_a_study_whose_runs_then_resume_exactly(recipes, reference, forked_runs_are_chdrl):
    """Ctrl-C to a study pauses its runs (SIGUSR1: each stops at the end of its turn, after a checkpoint, with
    no cut), so the study run again ends with the uninterrupted study's curves, whenever it was paused."""
    path = _write_study(recipes.parent / "paused", "results")
    out = path.parent / "results"
    # (SIGINT as at a terminal: a test session started in the background passes SIGINT on ignored)
    proc = _study_process(
        path,
        "--only",
        "tiny_cspc_seed0",
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:  # mid-run: past the warm-up's first scoring
        rows = out / "tiny_cspc_seed0" / "scalars" / "sac" / "eval_score.csv"
        if rows.is_file() and len(rows.read_text().split()) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the study ended before it could be paused"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130 and "at the end of their turns (they resume exactly)" in err, err
    log = (out / "logs" / "tiny_cspc_seed0.log").read_text()
    assert "SIGUSR1 received" in log and "stopped by SIGUSR1" in log, log
    with _runs_here():
        again = run_study(path, jobs=1, progress=False, only=["tiny_cspc_seed0"])
    assert again.resumed == ["tiny_cspc_seed0"]
    curves = {k: v for k, v in _eval_curves(out).items() if k.startswith("tiny_cspc_seed0/")}
    assert curves and curves == {k: v for k, v in _eval_curves(reference).items() if k in curves}


def test_sigusr1_pauses_a_study_as_ctrl_c_does():
    """A study under ``nohup ... &`` ignores SIGINT: SIGUSR1 is its pause, the same KeyboardInterrupt path that
    the Ctrl-C test above follows to the end (SIGTERM stays the quick stop); the old handlers come back."""
    from chdrl.lab.study import _on_signals_interrupt, _Terminated

    before = signal.getsignal(signal.SIGUSR1), signal.getsignal(signal.SIGTERM)
    previous = _on_signals_interrupt()
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            os.kill(os.getpid(), signal.SIGUSR1)
            time.sleep(5)
        assert not isinstance(info.value, _Terminated)
        with pytest.raises(_Terminated):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    assert (signal.getsignal(signal.SIGUSR1), signal.getsignal(signal.SIGTERM)) == before


def test_a_run_paused_from_outside_pauses_the_study(monkeypatch, tmp_path):
    """SIGUSR1 to one run (exit 138) pauses the study: no later run starts, the one going on ends its way, and
    the study raises StudyPaused (the CLI's exit 130, "continue it with") naming the runs it did not start."""
    import types

    from chdrl.lab import study as study_mod

    plan_ = {"a": (0.2, 138), "b": (1.0, 0), "c": (0.0, 0), "d": (0.0, 0)}  # a pauses while b still runs
    launched = []

    def launch(run, study, checkpoint_dir, env, preexec):
        launched.append(run.name)
        delay, code = plan_[run.name]
        run.proc = subprocess.Popen([sys.executable, "-c", f"import sys, time; time.sleep({delay}); sys.exit({code})"])

    monkeypatch.setattr(study_mod, "_launch", launch)
    monkeypatch.setattr(study_mod, "release_lock", lambda run: None)
    monkeypatch.setattr(study_mod, "reached_budget", lambda d, total: True)
    runs = [types.SimpleNamespace(name=n, log=tmp_path / f"{n}.log", dir=tmp_path / n, proc=None) for n in plan_]
    fake = types.SimpleNamespace(total_steps=1)
    with pytest.raises(study_mod.StudyPaused) as info:
        study_mod._run_processes(runs, fake, None, 2, lambda running, ended: None, 0.05)
    assert launched == ["a", "b"] and info.value.not_started == ["c", "d"]
    assert len(info.value.failed) == 1 and "exit 138" in info.value.failed[0]
    assert runs[1].proc.returncode == 0  # b was left to finish


@pytest.mark.parametrize(
    "change, words",
    [
        ({"report_with": "../ref"}, "key 'report_with' must be a list of other run directories"),
        ({"sedes": [0]}, "unknown key 'sedes' (did you mean 'seeds'?)"),
        ({"recipes": ["nope.yaml"]}, "'recipes.0' names 'nope.yaml', not found"),
        ({"seeds": "0, 1"}, "'seeds' must be a list of integer seeds"),
        ({"seeds": [0, 0]}, "lists a seed twice"),
        ({"total_steps": "1e5"}, "'total_steps' must be a positive integer"),
        ({"overrides": ["seed=3"]}, "sets 'seed'"),
        ({"overrides": ["agents.sac.lr=abc"]}, "agents.sac.lr"),
        ({"out": None}, "'out' must be"),
    ],
)
def test_bad_study_file_is_one_line(recipes, tmp_path, change, words):
    absolute = [str(recipes / "sac.yaml"), str(recipes / "cspc.yaml")]  # paths may also be absolute
    path = _write_study(tmp_path, "results", **{"recipes": absolute, **change})
    with pytest.raises(RecipeError) as info:
        load_study(path)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_bad_study_file_cli_exit_2(recipes, tmp_path, capsys):
    path = _write_study(tmp_path / "s", "results", recipes=["missing.yaml"])
    # the command's entry point in this process (test_ray_bad_input_is_one_line runs the real command line)
    assert main(["study", str(path), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "not found" in err and "Traceback" not in err and err.strip().count("\n") == 0, err


def test_run_locked_by_a_live_process_is_refused(recipes):
    path = _write_study(recipes.parent / "locked", "results", seeds=[0])
    study = load_study(path)
    lock = study.out / "logs" / "tiny_sac_seed0.lock"
    lock.parent.mkdir(parents=True)
    # both outlive the test however loaded the machine (killed in finally), as in the --only test below
    sleep = [sys.executable, "-c", "import time; time.sleep(3600)"]
    holder, other = subprocess.Popen(sleep + ["chdrl", "study"]), subprocess.Popen(sleep)
    try:
        lock.write_text(f"{holder.pid}\n")
        with pytest.raises(StudyError, match="locked by live process"):
            plan(study)
        assert f"| tiny_sac_seed0 | running | 0 (pids {holder.pid}) | - | - | - |" in study_status(path)  # no refusal
        coop = study.out / "tiny_sac_seed0" / "scalars" / "coop"
        coop.mkdir(parents=True)  # its pace: over its last 300 s or more of run time (from 100 s to 400 s: 1 step/s)
        (coop / "wall_time_s.csv").write_text("0,0.0\n50,10.0\n100,100.0\n400,400.0\n")
        assert f"| tiny_sac_seed0 | running | 400 (pids {holder.pid}; 1.0 steps/s, ~7 min left) |" in study_status(path)
        sac = study.out / "tiny_sac_seed0" / "scalars" / "sac"
        sac.mkdir()  # a later row, written 300 s after the last time row: the pace is now this process's (100 in 300 s)
        (sac / "train_return.csv").write_text("450,1.0\n500,2.0\n")
        stamp = (coop / "wall_time_s.csv").stat().st_mtime
        os.utime(sac / "train_return.csv", (stamp + 300, stamp + 300))
        assert f"| tiny_sac_seed0 | running | 500 (pids {holder.pid}; 0.3 steps/s, ~15 min left) |" in study_status(
            path
        )
        lock.write_text(f"{other.pid}\n")  # alive, but not a chdrl process (a pid reused since)
        assert [r.status for r in plan(study)] == ["fresh", "fresh"]
    finally:
        for proc in (holder, other):
            proc.kill()
            proc.wait()
    lock.write_text(f"{holder.pid}\n")
    assert [r.status for r in plan(study)] == ["fresh", "fresh"]  # a stale lock (dead pid) is no obstacle


def test_report_with_shows_other_runs_beside_the_studys_own(recipes, reference, capsys):
    path = _write_study(
        recipes.parent / "with", "results", seeds=[0], report_with=["../ref/results/*_seed1", "../nowhere/*"]
    )
    for run in ("tiny_sac_seed0", "tiny_cspc_seed0"):  # the study's own runs, finished: nothing runs
        shutil.copytree(reference / run, path.parent / "results" / run)
    result = run_study(path, progress=False)
    assert sorted(result.skipped) == ["tiny_cspc_seed0", "tiny_sac_seed0"] and not result.started
    readme = (result.report / "README.md").read_text()
    assert "from 4 runs" in readme
    assert "ref/results/tiny_cspc_seed1" in readme and "ref/results/tiny_sac_seed1" in readme
    assert "with/../ref" not in readme  # the paths are normalised
    assert "report_with '../nowhere/*' matches no run directory (yet)" in capsys.readouterr().err
    table = (result.report / "table1.md").read_text()
    assert "(n=2)" in table  # both seeds of each method: seed 0 its own, seed 1 from report_with


def test_report_with_paths_are_normalised_and_listed_once(tmp_path):
    """`../walker2d/*` from results/study-mujoco/ablations/ names results/study-mujoco/walker2d/..., not ablations/../."""
    for run in ("sac_seed0", "cspc_seed0", "cspc_seed1"):
        (tmp_path / "study" / run).mkdir(parents=True)
        (tmp_path / "study" / run / "recipe.yaml").write_text("name: x\n")
    (tmp_path / "study" / "notes_seed0").mkdir()  # no recipe.yaml: no run
    (tmp_path / "ablations").mkdir()
    study = Study(
        source=tmp_path / "ablations" / "s.yaml",
        recipes=[],
        seeds=[0],
        total_steps=1,
        overrides=[],
        out=tmp_path / "ablations" / "out",
        report_with=["../study/*_seed*", "../study/cspc_*"],
    )
    assert report_runs(study) == [tmp_path / "study" / r for r in ("cspc_seed0", "cspc_seed1", "sac_seed0")]


def test_run_without_its_checkpoint_starts_again_and_says_so(recipes, reference, capsys):
    """A run folder whose checkpoints are gone (a fresh machine, --checkpoint-dir elsewhere) starts over at 0,
    said by --status and by the study, and ends as the uninterrupted run did."""
    path = _write_study(recipes.parent / "lost", "results", seeds=[0], recipes=[f"../{RECIPES}/sac.yaml"])
    run = path.parent / "results" / "tiny_sac_seed0"
    shutil.copytree(reference / "tiny_sac_seed0", run)
    (run / "summary.json").unlink()  # cut short: results up to the end, no summary, no checkpoint
    shutil.rmtree(run / "checkpoints")
    assert f"| tiny_sac_seed0 | starts | {TOTAL} (no checkpoint: starts again at 0) |" in study_status(path)
    with _runs_here():
        result = run_study(path, jobs=1, progress=False)
    assert result.started == ["tiny_sac_seed0"] and not result.resumed
    assert (
        f"run 'tiny_sac_seed0' reached summed step {TOTAL} but has no checkpoint in {run}, so it starts again at 0"
    ) in capsys.readouterr().err
    ours = (run / "scalars/sac/eval_score.csv").read_text()
    assert ours == (reference / "tiny_sac_seed0/scalars/sac/eval_score.csv").read_text()


def test_status_flag_starts_nothing(recipes, capsys):
    path = _write_study(recipes.parent / "status", "results", seeds=[0])
    assert main(["study", str(path), "--status"]) in (0, None)
    printed = capsys.readouterr().out
    assert f"2 runs at {TOTAL} summed steps: 2 starts" in printed
    assert "| tiny_cspc_seed0 | starts | 0 | - | - | - |" in printed
    assert not (path.parent / "results").exists()  # no folder, log or lock made


def test_status_counts_a_finished_runs_scores_only_to_its_budget(recipes, reference, capsys):
    """A finished run whose curve holds a scoring past its budget (as a run made before the cap may) shows, in
    --status, its latest, final and best score as the report counts them: that scoring is left out of each."""
    path = _write_study(recipes.parent / "capped", "results", seeds=[0])
    run = path.parent / "results" / "tiny_sac_seed0"
    shutil.copytree(reference / "tiny_sac_seed0", run)
    curve = run / "scalars" / "sac" / "eval_score.csv"
    rows = [(int(s), float(v)) for s, v in (line.split(",") for line in curve.read_text().split())]
    assert rows[-1][0] <= TOTAL
    curve.write_text(curve.read_text() + f"{TOTAL + 500},99999.0\n")  # a scoring past the budget, the best
    summary = json.loads((run / "summary.json").read_text())
    (run / "summary.json").write_text(json.dumps({**summary, "final_score": 99999.0, "best_score": 99999.0}))
    assert main(["study", str(path), "--status"]) in (0, None)
    (line,) = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| tiny_sac_seed0 |")]
    final, best = rows[-1][1], max(v for _, v in rows)
    assert f"| sac {final:.1f} | {final:.1f} / {best:.1f} |" in line and "99999" not in line, line


def test_status_names_a_run_whose_last_process_failed(recipes, capsys):
    """A run whose last process ended in a traceback is flagged with its log; one whose failed process was
    followed by another (a resume) is not."""
    path = _write_study(recipes.parent / "failed", "results", seeds=[0])
    runs = {r.name: r for r in plan(load_study(path))}
    sac, cspc = runs["tiny_sac_seed0"], runs["tiny_cspc_seed0"]
    sac.log.parent.mkdir(parents=True)
    sac.log.write_text(
        f"{LAUNCH_MARK}study.yaml (fresh) 2026-01-01 00:00:00: cmd\n"
        "Traceback (most recent call last):\n  File x\nTypeError: boom\n"
    )
    cspc.log.write_text(
        f"{LAUNCH_MARK}study.yaml (fresh) 2026-01-01 00:00:00: cmd\nTraceback (most recent call "
        f"last):\nTypeError: boom\n{LAUNCH_MARK}study.yaml (resume) 2026-01-01 01:00:00: cmd\n"
    )
    assert main(["study", str(path), "--status"]) in (0, None)
    lines = {
        line.split("|")[1].strip(): line for line in capsys.readouterr().out.splitlines() if line.startswith("| tiny_")
    }
    assert f"its last process failed: see {sac.log}" in lines["tiny_sac_seed0"]
    assert "failed" not in lines["tiny_cspc_seed0"]


def test_study_refuses_a_run_made_with_another_recipe(recipes):
    path = _write_study(recipes.parent / "changed", "results", seeds=[0])
    run = path.parent / "results" / "tiny_sac_seed0"
    run.mkdir(parents=True)
    raw = load_recipe(recipes / "sac.yaml", ["seed=0", "total_steps=999", "eval.episodes=1"]).to_dict()
    (run / "recipe.yaml").write_text(yaml.safe_dump(raw))
    with pytest.raises(StudyError, match=r"another recipe \(differs in: total_steps\)"):
        plan(load_study(path))


def test_checkpoint_location_is_recorded(tmp_path):
    run, folder = tmp_path / "run", tmp_path / "elsewhere" / "run"
    run.mkdir()
    assert checkpoint_dir(run) == run / "checkpoints"
    record_checkpoint_dir(run, folder)
    assert checkpoint_dir(run) == folder.absolute() and checkpoint_dir(run, tmp_path / "x") == tmp_path / "x"


def test_train_run_name_exists_is_an_error(recipes, tmp_path, capsys):
    (tmp_path / "runs" / "mine").mkdir(parents=True)
    (tmp_path / "runs" / "mine" / "recipe.yaml").write_text("name: x\n")
    train = ["train", str(recipes / "sac.yaml"), "--run-dir", str(tmp_path / "runs"), "--no-progress"]
    assert main(train + ["--run-name", "mine"]) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and "--resume" in err and err.strip().count("\n") == 0
    assert main(train + ["--run-name", "a/b"]) == 2 and "plain folder name" in capsys.readouterr().err
    assert main(train + ["--seeds", "0", "1", "--run-name", "x"]) == 2 and "--run-name" in capsys.readouterr().err


# --- on Ray (chdrl[ray]; a local Ray with this machine's CPUs) -----------------------------------------------


def test_ray_study_survives_a_killed_worker_and_matches_processes(recipes, reference, tmp_path):
    """Each run a Ray task; one task's worker process is SIGKILLed once the run has a checkpoint: Ray retries the
    task, which resumes the run from that checkpoint; the study ends with the eval curves of the process study."""
    pytest.importorskip("ray")
    # The SAC recipe's two seeds (the backend runs each as `chdrl train`, whatever its recipe): half the runs of
    # the process study, compared with their reference curves.
    path = _write_study(recipes.parent / "on_ray", "results", recipes=[f"../{RECIPES}/sac.yaml"])
    runs = [r for r in RUNS if r.startswith("tiny_sac")]
    out, ck = path.parent / "results", tmp_path / "ck"
    # (suite time) a local Ray of 2 CPUs: the two runs side by side, not one after the other; each run still asks
    # for one CPU and gets CHDRL_CORES=1 (one thread), as the reference runs had, so it computes the same
    proc = subprocess.Popen(
        _study_cmd(path, "--backend", "ray", "--checkpoint-dir", ck),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "CHDRL_CORES": "2"},
    )
    victim, deadline = None, time.time() + 300
    try:
        while victim is None and time.time() < deadline and proc.poll() is None:
            for run in runs:
                pids = out / "logs" / f"{run}.ray"
                if run not in _finished(out) and list_checkpoints(out / run, ck / run) and pids.is_file():
                    victim = run
                    os.kill(int(pids.read_text().split()[0]), signal.SIGKILL)  # the Ray worker running that task
                    break
            time.sleep(0.05)
        assert victim is not None, "no run was caught part-way"
        _, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:  # the study stops its runs and its local Ray
            proc.terminate()
            proc.wait(timeout=120)
    assert proc.returncode == 0, err
    expected = {k: v for k, v in _eval_curves(reference).items() if k.split("/")[0] in runs}
    assert _eval_curves(out) == expected and len(expected) == 2
    log = (out / "logs" / f"{victim}.log").read_text()
    assert "(ray task, resume)" in log and "resuming" in log  # the retry went on from the checkpoint
    for run in runs:
        assert json.loads((out / run / "summary.json").read_text())["summed_steps"] == TOTAL
    assert not list((out / "logs").glob("*.lock"))


def test_ray_bad_input_is_one_line(recipes, tmp_path, monkeypatch, capsys):
    path = _write_study(tmp_path / "s", "results", seeds=[0], recipes=[str(recipes / "sac.yaml")])
    out = subprocess.run(
        _study_cmd(path, "--backend", "ray", "--address", "127.0.0.1:9"), capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2 and "no Ray cluster answers there" in out.stderr and "Traceback" not in out.stderr
    assert out.stderr.strip().count("\n") == 0
    monkeypatch.setitem(sys.modules, "ray", None)  # the extra not installed: `import ray` fails
    assert main(["study", str(path), "--backend", "ray", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "pip install 'chdrl[ray]'" in err and err.strip().count("\n") == 0
    assert main(["study", str(path), "--address", "10.0.0.1:6379", "--no-progress"]) == 2
    assert "add --backend ray" in capsys.readouterr().err


@pytest.mark.parametrize("cores, jobs, share", [("4", 2, "2"), ("1", 1, "1"), ("3", 2, "1")])
def test_each_run_gets_its_share_of_chdrl_cores(recipes, tmp_path, monkeypatch, cores, jobs, share):
    """``CHDRL_CORES`` given to a study is what it divides among its runs (a study beside other work on one
    machine), not the whole CPU affinity mask: each run process sees its share."""
    from chdrl.lab import study as study_mod

    path = _write_study(recipes.parent / f"cores{cores}_{jobs}", "results", seeds=[0])
    shown = [sys.executable, "-c", "import os, sys; print('CHDRL_CORES=' + os.environ['CHDRL_CORES']); sys.exit(1)"]
    monkeypatch.setattr(study_mod, "command", lambda run, study, checkpoint_dir, status=None: shown)
    monkeypatch.setenv("CHDRL_CORES", cores)
    with pytest.raises(ChdrlError, match="2 of 2 runs failed"):  # each prints its share and exits 1
        run_study(path, jobs=jobs, progress=False, poll_s=0.05)
    for run in ("tiny_sac_seed0", "tiny_cspc_seed0"):
        assert f"CHDRL_CORES={share}\n" in (path.parent / "results" / "logs" / f"{run}.log").read_text()


def test_run_that_exits_0_short_of_its_budget_is_a_failure(recipes, monkeypatch):
    """A run process that exits 0 but leaves no summary at the study's budget is not done: the study says which
    run and where, instead of reporting the study done (the next study run would start it again)."""
    from chdrl.lab import study as study_mod

    path = _write_study(recipes.parent / "short", "results", seeds=[0])
    exits_0 = [sys.executable, "-c", ""]
    monkeypatch.setattr(study_mod, "command", lambda run, study, checkpoint_dir, status=None: exits_0)
    with pytest.raises(
        ChdrlError,
        match=r"2 of 2 runs failed: tiny_sac_seed0 \(exited 0 without a summary.json at "
        rf"{TOTAL} summed steps",
    ):
        run_study(path, jobs=1, progress=False, poll_s=0.05)  # one at a time: sac first, as planned


def test_only_runs_the_named_runs_in_order_and_reports_once_all_are_in(recipes, reference):
    """``--only``: just the runs named (names or globs, in that order), beside a live study that holds another
    run's lock; no report of part of a study; a name that matches no run is one line naming the runs."""
    path = _write_study(recipes.parent / "only", "results")
    study = load_study(path)
    assert [r.name for r in select(plan(study), ["tiny_sac_seed1", "tiny_*_seed0"], path)] == [
        "tiny_sac_seed1",
        "tiny_sac_seed0",
        "tiny_cspc_seed0",
    ]
    with pytest.raises(
        StudyError,
        match=r"--only 'tiny_cspc_seed' names no run of study .*\(did you mean "
        r"'tiny_cspc_seed[01]'\?\); its runs: tiny_sac_seed0, tiny_cspc_seed0, tiny_sac_seed1, "
        r"tiny_cspc_seed1$",
    ):
        run_study(path, only=["tiny_cspc_seed"], progress=False)
    lock = study.out / "logs" / "tiny_sac_seed0.lock"
    lock.parent.mkdir(parents=True)
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(3600)", "chdrl", "study"])
    try:
        lock.write_text(f"{holder.pid}\n")  # another study runs tiny_sac_seed0
        with _runs_here():
            result = run_study(path, only=["tiny_cspc_seed1"], progress=False)
        with pytest.raises(StudyError, match="locked by live process"):
            run_study(path, only=["tiny_sac_seed0"], progress=False)
    finally:
        holder.kill()
        holder.wait()
    assert result.started == ["tiny_cspc_seed1"] and result.report is None
    assert _finished(study.out) == ["tiny_cspc_seed1"] and not (study.out / "report").exists()
    ours = (study.out / "tiny_cspc_seed1/scalars/sac/eval_score.csv").read_text()
    assert ours == (reference / "tiny_cspc_seed1/scalars/sac/eval_score.csv").read_text()
    for run in ("tiny_sac_seed0", "tiny_cspc_seed0", "tiny_sac_seed1"):  # the rest, finished by the other study
        shutil.copytree(reference / run, study.out / run)
    result = run_study(path, only=["tiny_sac_*"], progress=False)
    assert sorted(result.skipped) == ["tiny_sac_seed0", "tiny_sac_seed1"] and not result.started
    assert "from 4 runs" in (result.report / "README.md").read_text()  # the whole study is in: its report


def test_the_backend_word_is_process_as_in_coop_backend():
    """``--backend process`` (the word of the recipe's ``coop.backend``); ``processes`` is accepted as the same."""
    from chdrl.cli import _parser
    from chdrl.core.errors import ChdrlError
    from chdrl.lab.study import run_study

    assert _parser().parse_args(["study", "s.yaml"]).backend == "process"
    assert _parser().parse_args(["study", "s.yaml", "--backend", "processes"]).backend == "processes"
    with pytest.raises(ChdrlError, match="--backend must be 'process' or 'ray', got 'threads'"):
        run_study("s.yaml", backend="threads")
