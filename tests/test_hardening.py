"""Probes a new user or a scheduler makes: each ends in one clear line, or continues exactly, and leaves
nothing half-made (a run directory that neither starts nor resumes, two writers on one run)."""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from chdrl.cli import EXIT_CODES, main
from chdrl.core.checkpoint import list_checkpoints

ROOT = Path(__file__).resolve().parents[1]
PENDULUM = ROOT / "recipes/pendulum/sac.yaml"
# SAC alone on Pendulum, checkpoints at 400, 800, 1200 (the last two kept), a scoring every 400
SHORT = [
    "total_steps=1200",
    "eval.every=400",
    "eval.episodes=1",
    "eval.heldout_episodes=1",
    "checkpoint.every=400",
    "checkpoint.keep=2",
    "network.hidden=[16,16]",
    "agents.sac.random_steps=200",
    "agents.sac.update_after=200",
    "agents.sac.batch_size=32",
    "agents.sac.updates_per_step=0.25",
    "memory.global_capacity=5000",
]


def _cli(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "chdrl.cli", *map(str, args)], capture_output=True, text=True, cwd=ROOT, timeout=timeout
    )


def _here(capsys, *args) -> tuple[int, str]:
    """``chdrl <args>`` through its entry point in this process (suite time: no interpreter start and torch import
    per probe; test_help_and_version_answer_without_torch_and_list_every_exit_code runs the real command line):
    the exit code and what it wrote to stderr."""
    capsys.readouterr()
    code = main([*map(str, args)])
    return code, capsys.readouterr().err


def _scalars(run: Path) -> dict[str, str]:
    return {
        str(p.relative_to(run)): p.read_text()
        for p in sorted((run / "scalars").rglob("*.csv"))
        if p.name != "wall_time_s.csv"
    }


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """One short finished run with two checkpoints, shared by the resume probes (each works on a copy)."""
    root = tmp_path_factory.mktemp("finished")
    args = ["train", str(PENDULUM), *SHORT, "--run-dir", str(root), "--run-name", "run", "--no-progress"]
    assert main(args) == 0  # in this process
    return root / "run"


def _copy(run: Path, dest: Path) -> Path:
    import shutil

    shutil.copytree(run, dest)
    return dest


def test_help_and_version_answer_without_torch_and_list_every_exit_code():
    probe = subprocess.run(
        [sys.executable, "-c", "import sys, chdrl.cli; chdrl.cli._parser(); print('torch' in sys.modules)"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert probe.stdout.strip() == "False", probe.stderr  # lazy imports: --help is instant
    helped = _cli("--help")
    assert helped.returncode == 0 and "examples:" in helped.stdout and "chdrl train --resume" in helped.stdout
    page = (ROOT / "docs" / "cli.md").read_text()
    for code in EXIT_CODES:
        assert re.search(rf"^\s+{code}\s", helped.stdout, re.M), code
        assert re.search(rf"^\| {code} \|", page, re.M), f"docs/cli.md's exit-code table lacks {code}"


def test_an_impossible_memory_is_refused_before_the_run_directory_exists(tmp_path, capsys):
    code, err = _here(
        capsys,
        "train",
        PENDULUM,
        "memory.global_capacity=1000000000000",
        "--run-dir",
        tmp_path,
        "--run-name",
        "big",
        "--no-progress",
    )
    assert code == 2 and "Traceback" not in err
    assert "memory.global_capacity" in err and "memmap" in err
    assert err.strip().count("\n") == 0 and not (tmp_path / "big").exists()


def test_a_start_up_failure_leaves_no_run_directory_and_the_same_command_starts(tmp_path, monkeypatch, capsys):
    import chdrl.coop.run as cooperative

    args = [
        "train",
        str(PENDULUM),
        *SHORT,
        "total_steps=400",
        "--run-dir",
        str(tmp_path),
        "--run-name",
        "r",
        "--no-progress",
    ]

    def broken(*a, **k):
        raise RuntimeError("the machine ran out of something while building the run")

    with monkeypatch.context() as patch:
        patch.setattr(cooperative.Run, "__init__", broken)
        with pytest.raises(RuntimeError):
            main(args)
    assert not (tmp_path / "r").exists()  # nothing half-made
    assert main(args) == 0  # the same command now starts the run
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["summed_steps"] == 400
    assert not (tmp_path / "r" / "run.lock").exists()  # released at the end


def test_resume_drops_damaged_lines_and_passes_over_a_corrupt_newest_checkpoint(tmp_path, finished_run, capsys):
    run = _copy(finished_run, tmp_path / "run")
    newest, older = list_checkpoints(run)[-1], list_checkpoints(run)[-2]
    newest.write_bytes(newest.read_bytes()[:300])  # truncated while written by hand or a failing disk
    with open(run / "scalars" / "sac" / "eval_score.csv", "a") as fh:
        fh.write("garbage,,\n")
    with open(run / "events.jsonl", "a") as fh:
        fh.write('{"summed_step": 12')  # half a line: the process died mid-write
    code, err = _here(capsys, "train", "--resume", run, "--no-progress")
    assert code == 0, err
    warnings = [line for line in err.splitlines() if "warning" in line]
    assert any(newest.name in line and f"older {older.name}" in line for line in warnings), err
    assert any("dropped 2 damaged line(s)" in line for line in warnings), err
    assert _scalars(run) == _scalars(finished_run)  # resumed from 800 exactly: the same rows to the end


def test_a_second_writer_is_refused_naming_the_holder(tmp_path, finished_run, capsys):
    run = _copy(finished_run, tmp_path / "run")
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)", "chdrl"])  # a live chdrl pid
    try:
        (run / "run.lock").write_text(f"{holder.pid}\n")
        code, err = _here(capsys, "train", "--resume", run, "--no-progress")
        assert code == 2 and f"being written by chdrl process {holder.pid}" in err
        assert err.strip().count("\n") == 0
    finally:
        holder.kill()
        holder.wait()
    code, err = _here(capsys, "train", "--resume", run, "--no-progress")  # a stale lock (its process gone) is taken
    assert code == 0, err
    assert not (run / "run.lock").exists()
