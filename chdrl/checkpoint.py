"""Checkpoints of a whole run, written atomically (temporary file, fsync, rename); the last K kept.

A checkpoint is taken between two exploration turns, where every agent's next turn starts fresh
episodes, so a resumed run continues exactly as the uninterrupted one would (CPU, same seed).

Checkpoints live in ``<run_dir>/checkpoints/``, or in a folder of their own (``chdrl train
--checkpoint-dir``) whose path the run directory records in ``checkpoints.txt``, so a results folder
can be kept (or committed) without them and ``--resume RUN_DIR`` still finds them.
"""

from __future__ import annotations

import random
import re
from pathlib import Path
from typing import Any

import numpy as np
import torch

from chdrl.atomic import atomic_write
from chdrl.errors import ChdrlError

FORMAT_VERSION = 1
_NAME = re.compile(r"^checkpoint_(\d+)\.pt$")
LOCATION_FILE = "checkpoints.txt"


class CheckpointError(ChdrlError):
    pass


def checkpoint_dir(run_dir: Path, folder: Path | None = None) -> Path:
    """``folder`` if given, else the one recorded in ``<run_dir>/checkpoints.txt``, else ``<run_dir>/checkpoints``."""
    if folder is not None:
        return Path(folder)
    record = Path(run_dir) / LOCATION_FILE
    if record.is_file() and record.read_text().strip():
        return Path(record.read_text().strip())
    return Path(run_dir) / "checkpoints"


def record_checkpoint_dir(run_dir: Path, folder: Path) -> Path:
    """Write where this run's checkpoints live (absolute path) into ``<run_dir>/checkpoints.txt``."""
    from chdrl.runlog import atomic_write_text

    folder = Path(folder).absolute()
    atomic_write_text(Path(run_dir) / LOCATION_FILE, f"{folder}\n")
    return folder


def rng_state() -> dict[str, Any]:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


def save_checkpoint(run_dir: Path, step: int, state: dict[str, Any], keep: int = 2,
                    folder: Path | None = None) -> Path:
    folder = checkpoint_dir(run_dir, folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"checkpoint_{step:012d}.pt"
    try:  # a reader sees the old set of checkpoints or the new one, never half a file
        atomic_write(path, lambda fh: torch.save({"format": FORMAT_VERSION, **state}, fh), binary=True)
    except (OSError, RuntimeError) as exc:  # a full or failing disk (torch.save wraps some OSErrors in RuntimeError)
        raise CheckpointError(f"cannot write checkpoint '{path}' ({getattr(exc, 'strerror', None) or exc}); free "
                              f"space there or move checkpoints with --checkpoint-dir; earlier checkpoints are "
                              f"intact") from None
    for old in list_checkpoints(run_dir, folder)[:-keep]:
        old.unlink()
    return path


def list_checkpoints(run_dir: Path, folder: Path | None = None) -> list[Path]:
    folder = checkpoint_dir(run_dir, folder)
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := _NAME.match(p.name))]
    return [p for _, p in sorted(found)]


def load_checkpoint(path: Path) -> dict[str, Any]:
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # truncated zip, bad pickle, ...: name the file, not torch's internals
        raise CheckpointError(f"checkpoint '{path}' is corrupt or truncated ({type(exc).__name__}); "
                              f"delete it to resume from an earlier one") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT_VERSION:
        raise CheckpointError(f"checkpoint '{path}' is not a chdrl checkpoint of format {FORMAT_VERSION}")
    return state


def latest_checkpoint(run_dir: Path, folder: Path | None = None) -> Path:
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise CheckpointError(f"--resume: run directory '{run_dir}' not found")
    found = list_checkpoints(run_dir, folder)
    if not found:
        raise CheckpointError(f"--resume: no checkpoint in '{checkpoint_dir(run_dir, folder)}'; nothing to resume")
    return found[-1]
