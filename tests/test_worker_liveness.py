"""A hung agent worker does not hang the run: it beats while it lives, and a wait on one that stopped beating
(SIGSTOP here) ends, within coop.worker_timeout_s (exit 4) or, after SIGTERM, within 25 s (exit 143), with one
line naming the run and the checkpoint it resumes from; no checkpoint is written after it."""

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest
import yaml
from forked_cli import chdrl_process
from helpers import ROOT, agent_worker_pid, wait_for_checkpoint
from helpers import TINY_CSPC_OVERRIDES as OVERRIDES

from chdrl.config import load_recipe
from chdrl.core.checkpoint import list_checkpoints
from chdrl.core.errors import RecipeError
from chdrl.runtime import worker as worker_module
from chdrl.runtime.worker import WORKER_DIED_EXIT, WORKER_TIMEOUT_S, AgentWorker


class Sleeper:
    """A stand-in agent for the worker (built there from its class): ``nap`` is one long request."""

    def __init__(self, name, config, ctx):
        self.name = name

    def nap(self, seconds: float) -> float:
        time.sleep(seconds)
        return seconds

    def close(self) -> None:
        pass


def _worker(timeout_s: float) -> AgentWorker:
    return AgentWorker([("sleeper", Sleeper, None, None)], threads=1, timeout_s=timeout_s)


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return True
    return state in ("Z", "X")  # (a zombie: killed, not yet reaped)


def _release(pid: int | None) -> None:
    """No stopped process is left behind, whatever the test saw."""
    if pid is not None and not _gone(pid):
        for sig in (signal.SIGCONT, signal.SIGKILL):
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass


def test_the_timeout_key_is_a_positive_finite_number_of_seconds():
    recipe = ROOT / "recipes/cspc_hopper.yaml"
    assert load_recipe(recipe).coop.worker_timeout_s == WORKER_TIMEOUT_S == 60
    assert load_recipe(recipe, ["coop.worker_timeout_s=2.5"]).coop.worker_timeout_s == 2.5
    for bad in ("0", "-1", "inf", "nan"):
        with pytest.raises(RecipeError) as info:
            load_recipe(recipe, [f"coop.worker_timeout_s={bad}"])
        message = str(info.value)
        assert "coop.worker_timeout_s" in message and "positive finite" in message and "\n" not in message


def test_a_busy_worker_is_waited_on_and_a_second_signal_at_a_stopped_one_stops_at_once(capfd):
    """The heartbeat does not depend on how long a request takes: a 2 s request with a 1 s timeout is answered.
    Stopped (SIGSTOP), after a first SIGTERM a wait would give the worker up after a grace; a second SIGTERM
    (KeyboardInterrupt: stop at once) ends the wait at once and kills the worker; so does one that comes while
    this process does its own work (the worker is closed as the interrupt goes up)."""
    from chdrl.core.safety import StopSignals

    pids = []
    try:
        worker = _worker(timeout_s=1.0)
        pids.append(worker.process.pid)
        assert worker.call("nap", "sleeper", 2.0) == 2.0 and worker.beats.value >= 2
        os.kill(pids[-1], signal.SIGSTOP)
        with StopSignals():
            os.kill(os.getpid(), signal.SIGTERM)
            threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM)).start()
            sent = time.monotonic()
            with pytest.raises(KeyboardInterrupt):
                worker.call("nap", "sleeper", 0.0)
            assert time.monotonic() - sent < 5 and _gone(pids[-1])
        worker.close()

        worker = _worker(timeout_s=60.0)
        pids.append(worker.process.pid)
        worker.call("nap", "sleeper", 0.0)
        os.kill(pids[-1], signal.SIGSTOP)
        sent = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            try:
                raise KeyboardInterrupt  # (what the second signal's handler raises, here outside a wait)
            finally:
                worker.close()
        assert time.monotonic() - sent < 5 and _gone(pids[-1])
    finally:
        for pid in pids:
            _release(pid)
    assert "SIGTERM received" in capfd.readouterr().err


# --- `chdrl train` end to end: SIGSTOP the worker of a tiny CSPC run (Pendulum) once it has a checkpoint -------


@pytest.fixture(scope="module")
def recipe_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("recipe") / "cspc_tiny.yaml"
    short = [
        "coop.warmup_steps=200",
        "checkpoint.every=200",
        "agents.sac.random_steps=100",
        "agents.sac.update_after=100",
    ]
    recipe = load_recipe(
        ROOT / "recipes/cspc_hopper.yaml", OVERRIDES + short + ["total_steps=4000", "coop.worker=true"]
    )
    path.write_text(yaml.safe_dump(recipe.to_dict()))  # a checkpoint at 200, still running when its worker stops
    return path


def _train(recipe_file, run_dir: Path, *overrides) -> subprocess.Popen:
    """``chdrl train`` in a process of its own (forked from this one: tests/forked_cli.py)."""
    cmd = ["train", recipe_file, *overrides, "--run-dir", run_dir, "--no-progress"]
    return chdrl_process(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _worker_pid(proc, run_dir: Path) -> int:
    """The agent worker of a ``chdrl train`` once its run has a checkpoint."""
    wait_for_checkpoint(proc, run_dir, "its worker could be stopped")
    return agent_worker_pid(proc.pid)


def _settled(run_dir: Path) -> list[Path]:
    """The run's checkpoints a moment after its worker stopped (one being written when it stopped is finished by
    then; the next needs the worker's state)."""
    time.sleep(1.0)
    (run,) = run_dir.iterdir()
    return list_checkpoints(run)


def _ended(err: str, pid, checkpoints, run_dir: Path) -> str:
    """What the run's last line says, after checking it wrote no checkpoint after the stop and left no worker."""
    (run,) = run_dir.iterdir()
    assert list_checkpoints(run) == checkpoints and not (run / "summary.json").exists()
    assert _gone(pid)
    last = err.strip().splitlines()[-1]
    assert f"pid {pid}" in last and str(checkpoints[-1]) in last and f"chdrl train --resume {run} " in last, last
    return last


def test_a_stopped_worker_ends_chdrl_train_with_exit_4_within_the_timeout(tmp_path, recipe_file):
    proc, run_dir, pid = _train(recipe_file, tmp_path, "coop.worker_timeout_s=3"), tmp_path, None
    try:
        pid = _worker_pid(proc, run_dir)
        os.kill(pid, signal.SIGSTOP)
        stopped = time.time()
        checkpoints = _settled(run_dir)
        _, err = proc.communicate(timeout=120)
        waited = time.time() - stopped
        assert proc.returncode == WORKER_DIED_EXIT, err
        assert 3 <= waited < 3 + 15, err  # the timeout, then one look, the kill and the exit
        last = _ended(err, pid, checkpoints, run_dir)
        assert last.startswith("chdrl: stopped: the agent worker holding ") and "stopped answering for" in last
        assert "no new checkpoint was written" in last and "coop.worker_timeout_s is 3" in last
    finally:
        _release(pid)
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_sigterm_ends_a_run_whose_worker_is_stopped_within_25_s(tmp_path, recipe_file, monkeypatch):
    # (suite time) the grace after a stop is 3 s in the run's process, forked from this one, instead of
    # STOP_GRACE_S's 10: still the grace, not the 60 s default timeout, is what ends the wait
    monkeypatch.setattr(worker_module, "STOP_GRACE_S", 3.0)
    proc, run_dir, pid = _train(recipe_file, tmp_path), tmp_path, None  # (the 60 s default timeout)
    try:
        pid = _worker_pid(proc, run_dir)
        os.kill(pid, signal.SIGSTOP)
        checkpoints = _settled(run_dir)
        sent = time.time()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        assert time.time() - sent < 3 + 15 and proc.returncode == 143, err
        assert "SIGTERM received" in err  # said at once, as for a healthy worker
        last = _ended(err, pid, checkpoints, run_dir)
        assert last.startswith("chdrl: stopped: stopped by SIGTERM: the agent worker holding ") and "killed" in last
        assert "no new checkpoint was written; the last one is kept" in last
    finally:
        _release(pid)
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
