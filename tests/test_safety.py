"""Runs stop safely: a non-finite value (exit 3), bad files and unwritable run directories (one line, exit 2), a
failing ``torch.compile`` (eager, one warning), quiet libraries. (Signals: tests/test_resume.py.)"""

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import yaml
from helpers import tiny_recipe

from chdrl import cli
from chdrl.config import load_recipe, validate_recipe
from chdrl.core.checkpoint import list_checkpoints
from chdrl.runtime.setup import resolve_threads

ROOT = Path(__file__).resolve().parents[1]
POISON = {"at": None}  # the global env step whose reward becomes NaN (None: no poison)


class _PoisonedPendulum(gym.Wrapper):
    """Pendulum whose first instance made (an agent's training env; its evaluation env comes second) returns a
    NaN reward at its ``POISON["at"]``-th step."""

    made = 0

    def __init__(self, env):
        super().__init__(env)
        self.index, self.steps = _PoisonedPendulum.made, 0
        _PoisonedPendulum.made += 1

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        self.steps += 1
        if self.index == 0 and POISON["at"] is not None and self.steps == POISON["at"]:
            reward = float("nan")
        return obs, reward, term, trunc, info


if "PoisonedPendulum-v0" not in gym.registry:
    gym.register(
        "PoisonedPendulum-v0",
        entry_point=lambda **kw: _PoisonedPendulum(gym.make("Pendulum-v1", **kw)),
        max_episode_steps=200,
    )


def _sac_recipe(tmp_path, **top) -> Path:
    raw = tiny_recipe(
        # a quarter of the gradient steps (suite time): these tests are about stops, checkpoints and messages
        {"type": "sac", "random_steps": 200, "update_after": 100, "batch_size": 32, "updates_per_step": 0.25},
        steps=1200,
        every=300,
        checkpoint={"every": 300, "keep": 5},
        **top,
    )
    path = tmp_path / "sac.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _only_run(folder: Path) -> Path:
    (run,) = [p for p in folder.iterdir() if p.is_dir()]
    return run


def _rows(run: Path, key="sac/eval_score") -> list[str]:
    return (run / "scalars" / f"{key}.csv").read_text().split()


def test_a_poisoned_reward_stops_the_run_with_exit_3_and_its_checkpoint_resumes(tmp_path, capsys):
    recipe = _sac_recipe(tmp_path, env="PoisonedPendulum-v0")
    POISON["at"], _PoisonedPendulum.made = 700, 0  # inside the episode that ends at summed step 800
    try:
        code = cli.main(["train", str(recipe), "--run-dir", str(tmp_path / "runs"), "--no-progress"])
    finally:
        POISON["at"] = None
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert code == 3
    assert "agent 'sac'" in err and "non-finite reward" in err and "summed step 800" in err, err
    run = _only_run(tmp_path / "runs")
    assert not (run / "summary.json").exists()  # not left looking complete
    assert [int(p.stem.split("_")[1]) for p in list_checkpoints(run)] == [300, 600]
    # the last checkpoint (600) loads, and the run goes on from it to the budget
    code = cli.main(["train", "--resume", str(run), "--no-progress"])
    assert code == 0
    assert json.loads((run / "summary.json").read_text())["summed_steps"] == 1200
    assert [int(r.split(",")[0]) for r in _rows(run)] == [0, 300, 600, 900, 1200]


def test_a_learning_rate_far_too_large_is_one_line_not_a_torch_traceback(tmp_path, tiny_sac, capsys):
    # the command's entry point in this process, on the shipped recipe made tiny (it diverges at its first updates)
    argv = ["train", str(ROOT / "recipes/pendulum/sac.yaml"), *tiny_sac, "agents.sac.lr=1e30", "--run-dir"]
    code = cli.main([*argv, str(tmp_path), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 3, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("chdrl: stopped: agent 'sac': non-finite") and "summed step" in last
    assert "Traceback" not in err
    assert not (_only_run(tmp_path) / "summary.json").exists()


def test_failing_compile_falls_back_to_eager_with_one_warning(tmp_path, monkeypatch, capsys):
    """``torch.compile`` that fails at its first call (another torch, no compiler): the run goes on eager, from
    the same random state, so it computes exactly what an eager run computes."""
    import torch

    import chdrl.agents.sac as sac_module

    def broken_compile(module, mode=None):
        def call(*args, **kwargs):
            raise torch._dynamo.exc.BackendCompilerFailed(lambda: None, RuntimeError("no C++ compiler here"))

        return call

    raw = tiny_recipe(
        {"type": "sac", "random_steps": 100, "update_after": 100, "batch_size": 32, "updates_per_step": 0.25},
        steps=500,
        every=250,
        checkpoint={"every": None},
    )
    scores = {}
    for compile_mode in ("default", False):
        if compile_mode:
            monkeypatch.setattr(sac_module.torch, "compile", broken_compile)
        else:
            monkeypatch.undo()
        raw["agents"]["sac"]["compile"] = compile_mode
        path = tmp_path / f"{compile_mode}.yaml"
        path.write_text(yaml.safe_dump(raw))
        assert cli.main(["train", str(path), "--run-dir", str(tmp_path / str(compile_mode)), "--no-progress"]) == 0
        scores[compile_mode] = _rows(_only_run(tmp_path / str(compile_mode)))
        err = capsys.readouterr().err
        warnings = [line for line in err.splitlines() if "warning" in line]
        if compile_mode:
            assert len(warnings) == 1 and "agents.sac.compile=default failed" in warnings[0], err
            assert "running eager" in warnings[0]
        else:
            assert not warnings
    assert scores["default"] == scores[False]


def test_bad_recipe_files_are_one_line_exit_2(tmp_path, capsys):
    cases = {"latin1.yaml": b"name: caf\xe9\n", "binary.yaml": bytes(range(256)), "nul.yaml": b"name: x\n\x00\x01"}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        assert cli.main(["train", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("chdrl: error: recipe file") and name in err, err


def test_cross_field_checks_run_before_the_run_directory_exists(tmp_path, capsys):
    path = tmp_path / "cem.yaml"
    path.write_text(yaml.safe_dump(tiny_recipe({"type": "cem", "pop_size": 4, "parents": 6})))
    assert cli.main(["train", str(path), "--run-dir", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert "agents.cem.parents" in err and "pop_size 4" in err and err.count("\n") == 1
    assert not (tmp_path / "runs").exists()
    path.write_text(yaml.safe_dump(tiny_recipe({"type": "sac", "impl": "torchrl"})))
    assert cli.main(["train", str(path), "--run-dir", str(tmp_path / "runs")]) == 2
    assert "q_batch: halves" in capsys.readouterr().err and not (tmp_path / "runs").exists()


def test_an_unwritable_run_directory_is_one_line_exit_2(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    recipe = _sac_recipe(tmp_path)
    assert cli.main(["train", str(recipe), "--run-dir", str(blocker / "runs"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(blocker) in err and "writable" in err, err


def test_a_full_disk_at_a_checkpoint_is_one_line_and_leaves_nothing_half_written(tmp_path, monkeypatch, capsys):
    import chdrl.core.checkpoint as ckpt

    real_save, calls = ckpt.torch.save, {"n": 0}

    def save_then_fill(obj, fh):
        calls["n"] += 1
        if calls["n"] == 2:  # the second checkpoint meets a full disk, part-way through
            fh.write(b"partial")
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_save(obj, fh)

    monkeypatch.setattr(ckpt.torch, "save", save_then_fill)
    recipe = _sac_recipe(tmp_path)
    assert cli.main(["train", str(recipe), "--run-dir", str(tmp_path / "runs"), "--no-progress"]) == 2
    err = capsys.readouterr().err.splitlines()[-1]  # (after the "run directory:" line)
    run = _only_run(tmp_path / "runs")
    assert "No space left on device" in err and "checkpoint_000000000600.pt" in err, err
    files = sorted(p.name for p in (run / "checkpoints").iterdir())
    # the earlier one intact with its checksum, no temporary file left
    assert files == ["checkpoint_000000000300.pt", "checkpoint_000000000300.pt.sha256"]
    assert not (run / "summary.json").exists()


def test_torchrl_info_lines_are_quiet_unless_verbose(tmp_path):
    """torchrl's INFO lines stay out of a run's output unless ``--verbose``: a quiet run in a fresh interpreter
    (torchrl first imported by the run, as a user's ``chdrl train``), then a ``--verbose`` run in the same one
    (the level raised after torchrl is imported). One interpreter for both (suite time); it must be fresh:
    in a process forked from the test process, torchrl's handler writes to the test process's stream."""
    recipe = _sac_recipe(tmp_path)
    code = (
        "from chdrl.cli import main\n"
        "for verbose in (False, True):\n"
        "    print('@@ verbose', verbose, flush=True)\n"
        f"    argv = ['train', {str(recipe)!r}, 'total_steps=300', '--run-dir', {str(tmp_path)!r} + f'/{{verbose}}']\n"
        "    assert main(argv + (['--verbose'] if verbose else [])) == 0\n"
    )
    out = subprocess.run(
        [sys.executable, "-u", "-c", code], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=300
    )
    assert out.returncode == 0, out.stdout[-3000:]
    _, quiet, verbose = out.stdout.split("@@ verbose ")
    assert quiet.startswith("False") and verbose.startswith("True"), out.stdout[-3000:]
    assert "[torchrl][INFO]" not in quiet, quiet
    assert "[torchrl][INFO]" in verbose, verbose


def test_threads_auto_divides_the_cores_among_the_runs_processes(monkeypatch):
    sac = validate_recipe(tiny_recipe({"type": "sac"}))
    assert sac.threads == "auto" and sac.flush_denormal is True  # the shipped defaults
    cspc = load_recipe(ROOT / "recipes/cspc_hopper.yaml")
    one_process = load_recipe(ROOT / "recipes/cspc_hopper.yaml", ["coop.worker=false"])
    monkeypatch.setenv("CHDRL_CORES", "2")
    assert (resolve_threads(sac), resolve_threads(cspc), resolve_threads(one_process)) == (2, 1, 2)
    monkeypatch.setenv("CHDRL_CORES", "5")
    assert (resolve_threads(sac), resolve_threads(cspc)) == (5, 2)
    monkeypatch.setenv("CHDRL_CORES", "1")
    assert resolve_threads(cspc) == 1
    assert resolve_threads(validate_recipe(tiny_recipe({"type": "sac"}, threads=3))) == 3
    monkeypatch.delenv("CHDRL_CORES")
    assert resolve_threads(sac) == len(os.sched_getaffinity(0))


@pytest.mark.parametrize("sig, code", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_first_signal_is_announced_and_cuts_the_turn_a_second_stops_at_once(sig, code, capfd):
    """What tests/test_resume.py's SIGTERM run shows end to end, for both signals: the first sets the flag the
    checkpoint hook stops on, cuts the turn (each agent polls ``turn_cut_requested``), says what follows
    (exit 128 + signal); a second raises KeyboardInterrupt (no checkpoint); leaving clears the cut."""
    import signal as signals

    from chdrl.core.safety import RunStopped, StopSignals, turn_cut_requested

    number = getattr(signals, sig)
    with StopSignals() as stop:
        assert not turn_cut_requested()
        os.kill(os.getpid(), number)
        assert stop.signum == number and turn_cut_requested()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), number)
    assert not turn_cut_requested()
    err = capfd.readouterr().err
    assert f"chdrl: {sig} received: the turn in progress ends at its next chunk" in err and f"exits {code}" in err
    assert RunStopped(number, 10, "ck.pt").exit_code == code


def test_a_pause_waits_for_the_turn_end_and_a_later_stop_cuts_it(capfd):
    """SIGUSR1 (chdrl study's Ctrl-C): the checkpoint hook's flag without a cut, so the run stops at its turn's
    end and resumes exactly (exit 138); a second pause changes nothing; a SIGTERM after it cuts the turn."""
    import signal as signals

    from chdrl.core.safety import RunStopped, StopSignals, turn_cut_requested

    with StopSignals() as stop:
        os.kill(os.getpid(), signals.SIGUSR1)
        os.kill(os.getpid(), signals.SIGUSR1)
        assert stop.signum == signals.SIGUSR1 and not turn_cut_requested()
        os.kill(os.getpid(), signals.SIGTERM)
        assert stop.signum == signals.SIGTERM and turn_cut_requested()
    err = capfd.readouterr().err
    assert err.count("SIGUSR1 received: the run stops at the end of the turn in progress") == 1
    assert "SIGTERM received" in err and RunStopped(signals.SIGUSR1, 1, "c").exit_code == 138


@pytest.mark.parametrize("handle", [False, True])
def test_a_run_inside_python_leaves_signals_to_the_host(tmp_path, monkeypatch, handle):
    """chdrl.coop.train installs no signal handler unless asked (handle_signals, what `chdrl train` asks for):
    inside a host program a SIGTERM or Ctrl-C does what the host says, not chdrl's checkpoint-on-signal."""
    import signal

    from chdrl.coop import train
    from chdrl.core.runlog import RunLog

    installed, real = [], signal.signal
    monkeypatch.setattr(signal, "signal", lambda sig, handler: (installed.append(sig), real(sig, handler))[1])
    recipe = validate_recipe(tiny_recipe({"type": "cem", "sigma_init": 0.1}, steps=400, every=200))
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGUSR1)}
    log = RunLog(recipe, root=tmp_path)
    summary = train(recipe, log, progress=False, handle_signals=handle)
    log.close()
    assert summary["summed_steps"] >= 400
    chdrl_signals = {signal.SIGTERM, signal.SIGINT, signal.SIGUSR1} & set(installed)
    assert chdrl_signals == ({signal.SIGTERM, signal.SIGINT, signal.SIGUSR1} if handle else set())
    assert {sig: signal.getsignal(sig) for sig in before} == before  # restored either way


def test_a_run_that_meets_a_full_disk_before_it_starts_leaves_no_run_directory(tmp_path, monkeypatch, capsys):
    import errno

    import chdrl.core.atomic as atomic

    def full(path, write, binary=False):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic, "atomic_write", full)
    monkeypatch.setattr("chdrl.core.runlog.atomic_write", full)
    recipe = _sac_recipe(tmp_path)
    assert cli.main(["train", str(recipe), "--run-dir", str(tmp_path / "runs"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "No space left on device" in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists() or list((tmp_path / "runs").iterdir()) == []


def test_a_non_finite_value_after_a_resume_names_the_checkpoint_and_the_older_one_to_try(tmp_path, capsys):
    """A damaged checkpoint stops every resume at the same place: the message says which checkpoint the run
    resumed from and which older one to try (it said 'a learning rate too large?', in a loop)."""
    recipe = _sac_recipe(tmp_path, env="PoisonedPendulum-v0")
    POISON["at"], _PoisonedPendulum.made = 700, 0
    try:
        assert cli.main(["train", str(recipe), "--run-dir", str(tmp_path / "runs"), "--no-progress"]) == 3
        run = _only_run(tmp_path / "runs")
        capsys.readouterr()
        POISON["at"], _PoisonedPendulum.made = 150, 0  # the resumed run's first env meets it again
        assert cli.main(["train", "--resume", str(run), "--no-progress"]) == 3
    finally:
        POISON["at"] = None
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert (
        "checkpoint_000000000600.pt, which may be damaged" in err and "try the older checkpoint_000000000300.pt" in err
    )
    assert f"chdrl train --resume {run}" in err
