"""Stopping a run safely: non-finite values stop it at once, SIGTERM / SIGINT stop it at a checkpoint.

* :class:`NonFiniteError` - an agent met a NaN or infinity in a loss, its parameters, an action or a
  return (a learning rate far too large, a poisoned reward). The loop adds the summed step; the CLI prints
  one line and exits 3. No checkpoint is written then, so the last one on disk stays a sound state.
* :class:`StopSignals` - SIGTERM / SIGINT set a flag; the checkpoint hook writes a checkpoint at the next
  point where one can be taken (the end of an exploration turn) and raises :class:`RunStopped`; the CLI
  exits 143 / 130. A second signal stops at once (``KeyboardInterrupt``), without a checkpoint.
"""

from __future__ import annotations

import signal
import threading

import torch

from chdrl.errors import ChdrlError


class NonFiniteError(ChdrlError):
    """A non-finite ``quantity`` of ``agent`` (exit code 3)."""

    exit_code = 3

    def __init__(self, agent: str | None, quantity: str, summed_step: int | None = None):
        super().__init__(agent, quantity, summed_step)
        self.agent, self.quantity, self.summed_step = agent, quantity, summed_step
        self.run_dir = None  # set by the CLI

    def __str__(self) -> str:
        at = f" at summed step {self.summed_step}" if self.summed_step is not None else ""
        return (f"agent '{self.agent}': non-finite {self.quantity}{at}; the run stopped (a learning rate too "
                f"large?); no checkpoint was written after it: chdrl train --resume {self.run_dir or 'RUN_DIR'} "
                f"continues from the last one")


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
        return (f"stopped by {name} at summed step {self.summed_step}; checkpoint written: {self.checkpoint}; "
                f"continue with: chdrl train --resume {self.run_dir or 'RUN_DIR'}")


class StopSignals:
    """While active, SIGTERM / SIGINT only set :attr:`signum` (the first one); a second one interrupts."""

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self):
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def _handle(self, signum, frame) -> None:
        if self.signum is not None:  # a second signal: stop now, no checkpoint
            raise KeyboardInterrupt
        self.signum = signum

    def __enter__(self) -> "StopSignals":
        if threading.current_thread() is threading.main_thread():  # handlers can only be set there
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
