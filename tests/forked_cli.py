"""``chdrl`` commands in processes forked from the test process (suite time).

A test whose point is a separate process (a SIGKILL, a signal to a process group, a worker that dies) starts
``chdrl train`` or ``chdrl study`` with :func:`chdrl_process` instead of ``subprocess.Popen([sys.executable,
"-m", "chdrl.cli", ...])``. The child is a real process (its own pid, signals, process group, exit status,
``PR_SET_PDEATHSIG``); it is forked from this one, which has imported torch, tensordict and torchrl already,
so it does not pay their import (about 4 s of CPU a process). A study started so launches its runs the same
way, through its own ``Popen``, with the study's file descriptors, environment and ``preexec_fn``.

What a fresh interpreter would give and a fork must set by hand, the child sets before it runs the command:
default signal handlers (ignored signals stay ignored, as across ``exec``), no inherited ``atexit`` or
multiprocessing finalizers, its own standard streams, the environment it was given. Like a multiprocessing
fork, it keeps the test process's other open descriptors (objects it inherited may still use them). A run
computes the same either way: it seeds every generator it uses (the runs these tests compare were made in this
process, in processes of their own, or both). The processes that test a fresh interpreter itself (the package, the entry
point, torchrl's import-time logging) keep ``subprocess``.

:func:`study_runs_forked` does the same for the runs a launcher in this process starts (``chdrl train --seeds
--jobs``).

A forked process's command line is the test process's, which does not name chdrl; :func:`count_as_chdrl`
makes ``chdrl.lab.runlock`` count such a process as a chdrl one, as it counts a ``chdrl`` command.
"""

from __future__ import annotations

import atexit
import contextlib
import faulthandler
import os
import signal
import subprocess
import sys
import threading
import traceback
import types
from collections.abc import Callable

_IGNORED = signal.SIG_IGN


def _as_after_exec() -> None:
    """Signal handlers as a new interpreter has them: ignored signals stay ignored, SIGINT raises
    KeyboardInterrupt, every other one takes its default action."""
    for sig in signal.valid_signals():
        if sig in (signal.SIGKILL, signal.SIGSTOP):
            continue
        with contextlib.suppress(OSError, ValueError, TypeError):
            if signal.getsignal(sig) is not _IGNORED:
                signal.signal(sig, signal.default_int_handler if sig == signal.SIGINT else signal.SIG_DFL)


def _target(fd, default: int, opened: list[int]) -> int:
    """The descriptor a Popen-style ``stdout`` / ``stderr`` argument names (None: ``default``); a descriptor
    opened here is added to ``opened``."""
    if fd is None:
        return default
    if fd == subprocess.DEVNULL:
        opened.append(os.open(os.devnull, os.O_RDWR))
        return opened[-1]
    return fd if isinstance(fd, int) else fd.fileno()


def _child(args, stdout_fd: int, stderr_fd: int | None, env, preexec_fn, start_new_session, ready: int) -> None:
    """In the forked child: set it up as a new process would be, say so on ``ready`` (as ``Popen`` returns once
    its child has set up and exec'd), run ``chdrl <args>``, exit with its code."""
    code = 1
    try:
        atexit._clear()  # the test process's exit handlers are not this process's
        faulthandler.disable()
        import multiprocessing.util as mp_util

        mp_util._finalizer_registry.clear()
        mp_util._run_after_forkers()
        from chdrl.runtime.worker import set_worker_start_method

        set_worker_start_method("spawn")  # as in a new interpreter: its agent workers are its own children
        _as_after_exec()
        if start_new_session:
            os.setsid()
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        os.dup2(stdout_fd, 1)
        os.dup2(1 if stderr_fd is None else stderr_fd, 2)
        for fd in {devnull, stdout_fd, stderr_fd} - {None, 0, 1, 2}:
            with contextlib.suppress(OSError):
                os.close(fd)
        if env is not None:
            os.environ.clear()
            os.environ.update(env)
        if preexec_fn is not None:
            preexec_fn()
        if signal.getsignal(signal.SIGINT) == signal.SIG_DFL:  # as the interpreter's start-up sets it
            signal.signal(signal.SIGINT, signal.default_int_handler)
        os.write(ready, b"1")
        os.close(ready)
        sys.stdin = open(0, closefd=False)  # noqa: SIM115 - the process's streams, open until it exits
        sys.stdout = open(1, "w", buffering=1, closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", buffering=1, closefd=False)  # noqa: SIM115
        sys.argv = ["chdrl", *args]
        _fork_study_runs()
        from chdrl.cli import main

        code = main(list(args))
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except BaseException:  # noqa: BLE001 - a crash is this process's exit 1, its traceback on its stderr
        with contextlib.suppress(Exception):
            traceback.print_exc()
        code = 1
    finally:
        try:
            atexit._run_exitfuncs()
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code if isinstance(code, int) else 1)


def chdrl_process(
    args,
    *,
    stdout=None,
    stderr=None,
    text: bool = False,
    env: dict | None = None,
    preexec_fn: Callable[[], None] | None = None,
    start_new_session: bool = False,
) -> subprocess.Popen:
    """``chdrl <args>`` in a forked process; a :class:`subprocess.Popen` for it (``pid``, ``poll``, ``wait``,
    ``communicate``, ``send_signal``, ``kill``, the ``stdout`` / ``stderr`` pipes).

    Args:
        args: the command's arguments after ``chdrl`` (e.g. ``["train", recipe, "--no-progress"]``).
        stdout: None (this process's), ``subprocess.DEVNULL``, ``subprocess.PIPE``, a file or a descriptor.
        stderr: as ``stdout``, or ``subprocess.STDOUT``.
        text: the pipes in text mode.
        env: the child's environment (None: this process's).
        preexec_fn: called in the child before the command, as ``Popen``'s.
        start_new_session: the child in a session (and process group) of its own.

    Returns:
        The child's ``Popen``.
    """
    args = [str(a) for a in args]
    pipes: dict[str, tuple[int, int]] = {}
    opened: list[int] = []  # this side's copies of the child's ends, closed once it has forked
    for name, fd in (("stdout", stdout), ("stderr", stderr)):
        if fd == subprocess.PIPE:
            pipes[name] = os.pipe()
            opened.append(pipes[name][1])
    out_fd = pipes["stdout"][1] if "stdout" in pipes else _target(stdout, 1, opened)
    if stderr == subprocess.STDOUT:
        err_fd = None
    else:
        err_fd = pipes["stderr"][1] if "stderr" in pipes else _target(stderr, 2, opened)
    sys.stdout.flush()
    sys.stderr.flush()
    ready_r, ready_w = os.pipe()
    pid = os.fork()
    if pid == 0:
        for read, _ in pipes.values():
            os.close(read)
        os.close(ready_r)
        _child(args, out_fd, err_fd, env, preexec_fn, start_new_session, ready_w)
    os.close(ready_w)
    for fd in opened:
        os.close(fd)
    os.read(ready_r, 1)  # set up (or gone: end of file)
    os.close(ready_r)
    return _popen(args, pid, pipes, text)


def _popen(args, pid: int, pipes: dict[str, tuple[int, int]], text: bool) -> subprocess.Popen:
    """A ``Popen`` for a child this process forked itself (Popen's own poll, wait, communicate and signals)."""
    proc = subprocess.Popen.__new__(subprocess.Popen)
    mode = "r" if text else "rb"
    proc.__dict__.update(
        args=["chdrl", *args],
        pid=pid,
        returncode=None,
        stdin=None,
        stdout=open(pipes["stdout"][0], mode) if "stdout" in pipes else None,  # noqa: SIM115 - Popen's to close
        stderr=open(pipes["stderr"][0], mode) if "stderr" in pipes else None,  # noqa: SIM115
        encoding=None,
        errors=None,
        pipesize=-1,
        text_mode=text,  # (universal_newlines is Popen's property over it)
        _sigint_wait_secs=0.25,
        _closed_child_pipe_fds=True,
        _communication_started=False,
        _waitpid_lock=threading.Lock(),
        _input=None,
        _child_created=True,
    )
    return proc


def _fork_study_runs():
    """The study launcher's runs (each a ``chdrl train`` command, a study's or ``chdrl train --seeds``'s) forked
    from this process the same way; the launcher's ``subprocess`` module as it was, to put back."""
    from chdrl.lab import study as study_mod

    real = study_mod.subprocess

    def popen(cmd, stdout=None, stderr=None, stdin=None, env=None, preexec_fn=None, **kwargs):
        if cmd[1:3] != ["-m", "chdrl.cli"] or kwargs:
            return real.Popen(cmd, stdout=stdout, stderr=stderr, stdin=stdin, env=env, preexec_fn=preexec_fn, **kwargs)
        return chdrl_process(cmd[3:], stdout=stdout, stderr=stderr, env=env, preexec_fn=preexec_fn)

    study_mod.subprocess = types.SimpleNamespace(**{**vars(real), "Popen": popen})
    return real


@contextlib.contextmanager
def study_runs_forked():
    """While it is open, the runs that the study launcher starts from this process are forked from it."""
    from chdrl.lab import study as study_mod

    real = _fork_study_runs()
    try:
        yield
    finally:
        study_mod.subprocess = real


@contextlib.contextmanager
def count_as_chdrl():
    """While it is open, ``chdrl.lab.runlock`` counts a process forked from this one (its command line is this
    process's) as a chdrl process, as it counts one whose command line names chdrl."""
    from pathlib import Path

    from chdrl.lab import runlock

    real = runlock._runs_chdrl
    own = Path("/proc/self/cmdline").read_bytes()

    def runs_chdrl(pid: int) -> bool:
        try:
            if Path(f"/proc/{pid}/cmdline").read_bytes() == own:
                return True
        except OSError:
            pass
        return real(pid)

    runlock._runs_chdrl = runs_chdrl
    try:
        yield
    finally:
        runlock._runs_chdrl = real
