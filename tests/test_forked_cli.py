"""tests/forked_cli.py, which the kill-and-resume tests start their ``chdrl`` processes with: a forked child
behaves as a new process would (its streams, exit code, signals, no exit handlers of the test process), and a
run lock it holds counts as held."""

import atexit
import os
import signal
import subprocess
import time

from forked_cli import chdrl_process, count_as_chdrl

from chdrl.lab.runlock import lock_holders


def test_a_forked_command_has_its_own_streams_and_exit_code():
    proc = chdrl_process(["--version"], stdout=subprocess.PIPE, text=True)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0 and out.startswith("chdrl ") and proc.pid != os.getpid()
    proc = chdrl_process(["train", "no_such_recipe.yaml"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and err.count("\n") == 1 and "no_such_recipe.yaml" in err, err


def test_a_forked_command_runs_none_of_the_test_process_exit_handlers(tmp_path):
    mark, here = tmp_path / "ran", os.getpid()

    def handler():
        if os.getpid() != here:
            mark.write_text(str(os.getpid()))

    atexit.register(handler)
    try:
        proc = chdrl_process(["--version"], stdout=subprocess.DEVNULL)
        assert proc.wait(timeout=60) == 0
    finally:
        atexit.unregister(handler)
    assert not mark.exists()


def test_a_signal_reaches_the_forked_process_and_its_lock_counts_as_held(tmp_path):
    lock = tmp_path / "run.lock"
    recipe = ["train", "recipes/pendulum/sac.yaml", "total_steps=100000", "--run-dir", tmp_path / "r", "--no-progress"]
    proc = chdrl_process(recipe, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        lock.write_text(f"{proc.pid}\n")
        assert os.getpgid(proc.pid) == proc.pid  # a session, so a process group, of its own
        assert lock_holders(lock) == []  # its command line is this process's, not a chdrl one
        with count_as_chdrl():
            assert lock_holders(lock) == [proc.pid]
        deadline = time.time() + 120
        while time.time() < deadline and not list((tmp_path / "r").glob("*/scalars/sac/eval_score.csv")):
            time.sleep(0.05)  # the run's loop has started (its signal handlers are in place)
        os.killpg(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 143 and "stopped by SIGTERM" in err, err
        with count_as_chdrl():
            assert lock_holders(lock) == []
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
