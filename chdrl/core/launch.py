"""Launching a run's process from a study (or ``--seeds --jobs``): its own process group, and no run outliving
the process that launched it."""

from __future__ import annotations

import os
import signal
import sys

_PR_SET_PDEATHSIG = 1


def child_setup():
    """A ``preexec_fn``: the run gets its own process group (a Ctrl-C reaches the study only, which then
    stops each run once, at its next checkpoint) and, on Linux, SIGKILL when the study dies, so that no run
    outlives it (``PR_SET_PDEATHSIG``)."""
    prctl = None
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up before the fork
        except (OSError, AttributeError):
            prctl = None
    parent = os.getpid()

    def preexec():
        os.setpgid(0, 0)
        if prctl is not None:
            prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
            if os.getppid() != parent:  # the study died before prctl took effect
                os._exit(1)

    return preexec
