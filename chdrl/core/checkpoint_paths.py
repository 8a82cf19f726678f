"""Where a run's checkpoints are and which there are, without torch: a study's Ray task looks for its run's
checkpoints before it starts the run (:mod:`chdrl.lab.study_ray`), and a task's worker holds no torch for a
run that goes on in a process of its own. :mod:`chdrl.core.checkpoint` writes and reads them."""

from __future__ import annotations

import re
from pathlib import Path

CHECKPOINT_NAME = re.compile(r"^checkpoint_(\d+)\.pt$")
LOCATION_FILE = "checkpoints.txt"


def checkpoint_dir(run_dir: Path, folder: Path | None = None) -> Path:
    """``folder`` if given, else the one recorded in ``<run_dir>/checkpoints.txt``, else ``<run_dir>/checkpoints``."""
    if folder is not None:
        return Path(folder)
    record = Path(run_dir) / LOCATION_FILE
    if record.is_file() and record.read_text().strip():
        return Path(record.read_text().strip())
    return Path(run_dir) / "checkpoints"


def list_checkpoints(run_dir: Path, folder: Path | None = None) -> list[Path]:
    """The run's checkpoint files (``folder``, or where :func:`checkpoint_dir` finds them), oldest first."""
    folder = checkpoint_dir(run_dir, folder)
    if not folder.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in folder.iterdir() if (m := CHECKPOINT_NAME.match(p.name))]
    return [p for _, p in sorted(found)]
