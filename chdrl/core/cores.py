"""Cores and threads of one process (a run's main process or its agent worker): no agent stack imported."""

from __future__ import annotations

import os

import torch


def configure_threads(threads: int, flush_denormal: bool = False) -> None:
    """Intra-op threads and denormal flushing for this process (the main one and the agent worker).

    ``torch.set_flush_denormal`` sets the calling thread's FTZ/DAZ flags only; intra-op threads started
    after it inherit them, so it comes first, before any parallel op of the process.
    """
    torch.set_flush_denormal(flush_denormal)
    torch.set_num_threads(threads)


def available_cores() -> int:
    """Cores this process may use: ``CHDRL_CORES`` (set by a study or ``--jobs`` for each of its runs), else
    the CPU affinity mask."""
    share = os.environ.get("CHDRL_CORES", "").strip()
    if share.isdigit() and int(share) > 0:
        return int(share)
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
