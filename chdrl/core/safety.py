"""Stopping a run safely: non-finite values stop it at once, SIGTERM / SIGINT stop it at a checkpoint.

* :class:`NonFiniteError` - an agent met a NaN or infinity in a loss, its parameters, an action or a
  return (a learning rate far too large, a poisoned reward). The loop adds the summed step; the CLI prints
  one line and exits 3. No checkpoint is written then, so the last one on disk stays a sound state.
* :class:`StopSignals` - SIGTERM / SIGINT set a flag and print at once what happens next. The turn in
  progress is cut at its next chunk (:func:`turn_cut_requested`: each agent ends its turn there as a turn
  end does, its unfinished episode to global memory as truncated; the global agent's owed gradient steps
  wait for the resumed run), the checkpoint hook writes a checkpoint at that turn's end and raises
  :class:`RunStopped`; the CLI exits 143 / 130. A second signal stops at once (``KeyboardInterrupt``),
  without a checkpoint. A run resumed from such a checkpoint continues the schedule as cut: its curve
  equals the uninterrupted run's up to the cut, and the run whose turn was cut there, beyond it.
  SIGUSR1 is a pause (what ``chdrl study`` sends its runs on Ctrl-C): no cut, the checkpoint comes at the
  turn's end, so the resumed run is the uninterrupted one (exit 138); a SIGTERM / SIGINT after it stops
  sooner, cutting the turn. While a stop is asked for, :func:`stop_signal` names its signal, so a wait on an
  agent worker that stopped answering gives it up after a short grace (chdrl/runtime/worker.py).
"""

from __future__ import annotations

import os
import signal
import threading

import torch

from chdrl.core.errors import ChdrlError


class NonFiniteError(ChdrlError):
    """A non-finite ``quantity`` of ``agent`` (exit code 3)."""

    exit_code = 3

    def __init__(self, agent: str | None, quantity: str, summed_step: int | None = None):
        super().__init__(agent, quantity, summed_step)
        self.agent, self.quantity, self.summed_step = agent, quantity, summed_step
        self.run_dir = None  # set by the CLI
        self.resumed_from = None  # set by the CLI: the checkpoint this process resumed from, if any
        self.older = None  # ... and the one before it

    def __str__(self) -> str:
        at = f" at summed step {self.summed_step}" if self.summed_step is not None else ""
        run = self.run_dir or "<the run directory>"
        if self.resumed_from is not None:  # a damaged checkpoint gives the same stop at every resume
            older = (
                f"try the older {self.older.name} (move {self.resumed_from.name} aside, then chdrl train "
                f"--resume {run})"
                if self.older is not None
                else "no older checkpoint is left to try"
            )
            return (
                f"agent '{self.agent}': non-finite {self.quantity}{at}; the run stopped. It resumed from "
                f"{self.resumed_from}, which may be damaged: {older}"
            )
        return (
            f"agent '{self.agent}': non-finite {self.quantity}{at}; the run stopped (a learning rate too "
            f"large?); no checkpoint was written after it: chdrl train --resume {run} "
            f"continues from the last one"
        )


def check_finite(value: torch.Tensor, agent: str | None, quantity: str) -> None:
    """Raise :class:`NonFiniteError` unless every element of ``value`` is finite (one sync)."""
    if not bool(torch.isfinite(value).all()):
        raise NonFiniteError(agent, quantity)


def check_parameters(module: torch.nn.Module, agent: str) -> None:
    """Every parameter of ``module`` finite (after an update that is not otherwise checked)."""
    params = [p for p in module.parameters()]
    if params and not bool(torch.stack([torch.isfinite(p).all() for p in params]).all()):
        bad = next(n for n, p in module.named_parameters() if not bool(torch.isfinite(p).all()))
        raise NonFiniteError(agent, f"parameter {bad}")


class RunStopped(ChdrlError):
    """A run stopped by a signal after writing a checkpoint (exit 128 + signal number)."""

    def __init__(self, signum: int, summed_step: int, checkpoint):
        super().__init__(signum, summed_step, checkpoint)
        self.signum, self.summed_step, self.checkpoint = signum, summed_step, checkpoint
        self.exit_code = 128 + signum
        self.run_dir = None  # set by the CLI

    def __str__(self) -> str:
        name = signal.Signals(self.signum).name
        if self.checkpoint is None:
            return f"stopped by {name} at summed step {self.summed_step}; a run without a run directory keeps no checkpoint"
        return (
            f"stopped by {name} at summed step {self.summed_step}; checkpoint written: {self.checkpoint}; "
            f"continue with: chdrl train --resume {self.run_dir or 'RUN_DIR'}"
        )


# --- the turn cut: this process's flag, and the agent workers' (multiprocessing Events) it also sets -------
_cut = threading.Event()
_peer_flags: list = []  # in the main process: each agent worker's Event
_followed = None  # in an agent worker: the Event the main process sets


def request_turn_cut() -> None:
    """Every agent of this run (here and in its workers) ends its turn at its next chunk."""
    _cut.set()
    for flag in _peer_flags:
        flag.set()


def clear_turn_cut() -> None:
    _cut.clear()
    for flag in _peer_flags:
        flag.clear()


def turn_cut_requested() -> bool:
    """A stop was asked for: the agent exploring now ends its turn after the chunk it is making."""
    return _cut.is_set() or (_followed is not None and _followed.is_set())


def share_turn_cut(flag) -> None:
    """(Main process) a worker's Event, set and cleared with this process's cut."""
    _peer_flags.append(flag)
    if _cut.is_set():
        flag.set()


def unshare_turn_cut(flag) -> None:
    if flag in _peer_flags:
        _peer_flags.remove(flag)


def follow_turn_cut(flag) -> None:
    """(Agent worker) obey the main process's Event."""
    global _followed
    _followed = flag


STOP_NOTICE = (
    "chdrl: {name} received: the turn in progress ends at its next chunk, then a checkpoint is written "
    "and the run exits {code} (usually within 25 s); send it again to stop at once without a checkpoint\n"
)
PAUSE_NOTICE = (
    "chdrl: {name} received: the run stops at the end of the turn in progress, after a checkpoint "
    "(it then resumes exactly), and exits {code}; SIGTERM or SIGINT to stop sooner\n"
)
PAUSE = signal.SIGUSR1  # a pause (chdrl study's Ctrl-C): no cut, the stop waits for the turn's end
_active = None  # the StopSignals of the run training in this process, while it is active


def stop_signal() -> int | None:
    """The signal that asked the run training in this process to stop, if one came.

    Returns:
        SIGTERM, SIGINT or SIGUSR1 (the latest that changed the stop) while a :class:`StopSignals` is active and
        has received one; None otherwise.
    """
    return None if _active is None else _active.signum


class StopSignals:
    """While active, SIGTERM / SIGINT set :attr:`signum` (the first one), say at once what happens next, and cut
    the turn in progress (:func:`request_turn_cut`); a second one interrupts. SIGUSR1 (:data:`PAUSE`) sets
    :attr:`signum` without a cut."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT, PAUSE)

    def __init__(self):
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def _handle(self, signum, frame) -> None:
        if self.signum is not None and not (self.signum == PAUSE and signum != PAUSE):
            if signum == PAUSE:
                return  # a second pause changes nothing
            raise KeyboardInterrupt  # a second signal: stop now, no checkpoint
        notice = STOP_NOTICE
        if signum == PAUSE:
            notice = PAUSE_NOTICE
        else:  # (also after a pause: stop sooner)
            request_turn_cut()
        self.signum = signum
        try:  # os.write: safe in a signal handler (print may be in the middle of a write to the same stream)
            os.write(2, notice.format(name=signal.Signals(signum).name, code=128 + signum).encode())
        except OSError:
            pass

    def __enter__(self) -> StopSignals:
        global _active
        clear_turn_cut()
        _active = self
        if threading.current_thread() is threading.main_thread():  # handlers can only be set there
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        global _active
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
        clear_turn_cut()
        if _active is self:
            _active = None
