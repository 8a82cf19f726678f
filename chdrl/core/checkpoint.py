"""Checkpoints of a whole run, written atomically (temporary file, fsync, rename); the last K kept.

A checkpoint is taken between two exploration turns, where every agent's next turn starts fresh
episodes, so a resumed run continues exactly as the uninterrupted one would (CPU, same seed).

Checkpoints live in ``<run_dir>/checkpoints/``, or in a folder of their own (``chdrl train
--checkpoint-dir``) whose path the run directory records in ``checkpoints.txt``, so a results folder
can be kept (or committed) without them and ``--resume RUN_DIR`` still finds them.

Loading runs no code: a checkpoint is read with ``torch.load(weights_only=True)``, which rebuilds only
tensors and plain containers. What else a run's state holds (TensorDicts, numpy arrays and scalars, the
numpy RNG state) is written in a plain form by :func:`encode` and rebuilt by :func:`decode`. A file
that needs code to load (a crafted one, or one of format 1, written by an earlier chdrl) is refused
with one line; ``python -m chdrl.core.checkpoint convert FILE...`` rewrites format-1 files the user trusts.

A state may reference files outside the checkpoint (a memmap replay memory: ``chdrl.memory.storage``): such a
part holds ``{FILES_KEY: {"kind": ..., "path": ...}}``, and the module that writes it registers, with
:func:`register_files`, how a resume brings those files back to the checkpoint's state (or refuses) and what a
save may prune. A checkpoint whose files cannot be restored is passed over like a damaged one.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import random
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch

from chdrl.core.atomic import atomic_write
from chdrl.core.checkpoint_paths import LOCATION_FILE, checkpoint_dir, list_checkpoints
from chdrl.core.errors import ChdrlError

FORMAT_VERSION = 2  # 2: plain containers only, loaded with weights_only=True (1: a full pickle)


class CheckpointError(ChdrlError):
    pass


class CorruptCheckpoint(CheckpointError):
    """A checkpoint file that is truncated or damaged (a resume falls back to an older sound one)."""


FILES_KEY = "__files__"  # in a part of a state that references files outside the checkpoint: {"kind", "path"}


class _FileKind(NamedTuple):
    restore: Callable[[dict[str, Any], Path], None]
    saved: Callable[[dict[str, Any], str, list[str]], None]


_FILE_KINDS: dict[str, _FileKind] = {}


def register_files(
    kind: str,
    *,
    restore: Callable[[dict[str, Any], Path], None],
    saved: Callable[[dict[str, Any], str, list[str]], None],
) -> None:
    """Say how the files that state parts of ``kind`` reference are restored on a resume and pruned on a save.

    Args:
        kind: the ``"kind"`` of the parts' ``FILES_KEY`` entry.
        restore: ``restore(part, folder)``: bring the files in ``folder`` back to the part's state, or raise
            :class:`CorruptCheckpoint` with one line naming the file (the resume then tries an older checkpoint).
        saved: ``saved(part, name, kept)``: checkpoint ``name`` holding ``part`` was written, ``kept`` are the
            names of the checkpoints kept (``name`` among them): what no kept one needs may go.
    """
    _FILE_KINDS[kind] = _FileKind(restore, saved)


def referenced_files(state: Any) -> Iterator[dict[str, Any]]:
    """The parts of ``state`` that reference files outside the checkpoint.

    Args:
        state: a run's state, plain or encoded (:func:`encode`).

    Yields:
        Each dict that holds a ``FILES_KEY`` entry (not searched further).
    """
    if isinstance(state, dict):
        if isinstance(state.get(FILES_KEY), dict):
            yield state
            return
        for value in state.values():
            yield from referenced_files(value)
    elif isinstance(state, (list, tuple)):
        for value in state:
            yield from referenced_files(value)


OWNER_FILE = "owner.txt"  # in a checkpoint folder of its own: the run directory it belongs to


def check_owner(run_dir: Path, folder: Path) -> None:
    """The checkpoint folder belongs to ``run_dir`` (its ``owner.txt``), or to no run yet; else one line."""
    owner = Path(folder) / OWNER_FILE
    if owner.is_file():
        holder = owner.read_text().strip()
        if holder and Path(holder).resolve() != Path(run_dir).resolve():
            raise CheckpointError(
                f"checkpoint folder '{folder}' belongs to run '{holder}' (its {OWNER_FILE}), not to '{run_dir}': two "
                f"runs must not share one; give this run another --run-name or --checkpoint-dir (a run directory that moved: "
                f"write its new path into {owner})"
            )


def claim_checkpoint_dir(run_dir: Path, folder: Path) -> None:
    """Make ``folder`` this run's: ``owner.txt`` names the run directory, created exclusively (of two runs that
    start together, one claims it); a folder another run owns is refused in one line."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(folder / OWNER_FILE, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        check_owner(run_dir, folder)
        return
    with os.fdopen(fd, "w") as fh:
        fh.write(f"{Path(run_dir).resolve()}\n")


def record_checkpoint_dir(run_dir: Path, folder: Path) -> Path:
    """Write where this run's checkpoints live (absolute path) into ``<run_dir>/checkpoints.txt``, and claim the
    folder for this run (:func:`claim_checkpoint_dir`)."""
    from chdrl.core.runlog import atomic_write_text

    claim_checkpoint_dir(run_dir, folder)
    folder = Path(folder).absolute()
    atomic_write_text(Path(run_dir) / LOCATION_FILE, f"{folder}\n")
    return folder


def rng_state() -> dict[str, Any]:
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


_TAG = "__chdrl__"  # marks an encoded value: {_TAG: kind, ...}


def encode(value: Any) -> Any:
    """``value`` with every TensorDict, numpy array and numpy scalar replaced by plain containers of tensors."""
    from tensordict import TensorDictBase

    if isinstance(value, torch.Tensor) or value is None or isinstance(value, (bool, int, float, str, bytes)):
        return value
    if isinstance(value, torch.Size):
        return {_TAG: "size", "items": list(value)}
    if isinstance(value, torch.device):
        return {_TAG: "device", "name": str(value)}
    metadata = getattr(value, "_metadata", None)
    if isinstance(value, dict) and metadata is not None:  # a state_dict (TensorDict's: batch sizes live there)
        return {
            _TAG: "state_dict",
            "items": {k: encode(v) for k, v in value.items()},
            "metadata": encode(dict(metadata)),
        }
    if isinstance(value, dict):
        return {k: encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        out = [encode(v) for v in value]
        return out if isinstance(value, list) else {_TAG: "tuple", "items": out}
    if isinstance(value, TensorDictBase):
        return {_TAG: "tensordict", "data": encode(value.to_dict()), "batch_size": list(value.batch_size)}
    if isinstance(value, np.ndarray):
        return (
            {_TAG: "ndarray", "data": torch.from_numpy(np.ascontiguousarray(value)).clone(), "dtype": str(value.dtype)}
            if value.dtype != object
            else {_TAG: "list", "items": encode(value.tolist())}
        )
    if isinstance(value, np.generic):
        return value.item()
    raise CheckpointError(
        f"cannot checkpoint a value of type {type(value).__name__}: a checkpoint holds tensors, "
        f"TensorDicts, numpy arrays and plain containers only"
    )


def decode(value: Any) -> Any:
    """The inverse of :func:`encode`."""
    if isinstance(value, list):
        return [decode(v) for v in value]
    if not isinstance(value, dict):
        return value
    kind = value.get(_TAG)
    if kind is None:
        return {k: decode(v) for k, v in value.items()}
    if kind == "tuple":
        return tuple(decode(v) for v in value["items"])
    if kind == "size":
        return torch.Size(value["items"])
    if kind == "device":
        return torch.device(value["name"])
    if kind == "state_dict":
        from collections import OrderedDict

        out = OrderedDict((k, decode(v)) for k, v in value["items"].items())
        out._metadata = OrderedDict(decode(value["metadata"]))
        return out
    if kind == "list":
        return np.array(decode(value["items"]), dtype=object)
    if kind == "ndarray":
        return value["data"].numpy().astype(value["dtype"], copy=False)
    if kind == "tensordict":
        from tensordict import TensorDict

        return TensorDict(decode(value["data"]), batch_size=value["batch_size"])
    raise CheckpointError(f"unknown encoded value '{kind}' in a checkpoint")


class _Hashing:
    """A file object that hashes what is written through it (torch.save writes its zip sequentially)."""

    def __init__(self, fh):
        self.fh, self.digest = fh, hashlib.sha256()

    def write(self, data) -> int:
        self.digest.update(data)
        return self.fh.write(data)

    def flush(self) -> None:
        self.fh.flush()


def checksum_path(path: Path) -> Path:
    """Where a checkpoint's SHA-256 lives: ``<checkpoint>.sha256`` beside it."""
    return Path(path).with_name(Path(path).name + ".sha256")


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 22), b""):
            digest.update(block)
    return digest.hexdigest()


def verify_checkpoint(path: Path) -> bool | None:
    """True: the file's SHA-256 is the one written with it; False: it differs (the file was changed or damaged
    since); None: none was recorded (a checkpoint of an earlier chdrl)."""
    record = checksum_path(path)
    if not record.is_file():
        return None
    return record.read_text().split()[0] == file_sha256(path)


def save_checkpoint(run_dir: Path, step: int, state: dict[str, Any], keep: int = 2, folder: Path | None = None) -> Path:
    """Write the run's state as ``checkpoint_<step>.pt`` atomically, its SHA-256 beside it (``.sha256``, written
    right after, atomically too: a checkpoint without one is whole, as the rename made it), and keep the last
    ``keep``."""
    folder = checkpoint_dir(run_dir, folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"checkpoint_{step:012d}.pt"
    hashed = {}
    try:  # a reader sees the old set of checkpoints or the new one, never half a file

        def write(fh):
            hashed["w"] = _Hashing(fh)
            torch.save(data, hashed["w"])

        data = {"format": FORMAT_VERSION, **encode(state)}
        for part in referenced_files(data):  # (the encoded copy) where its files are, from the checkpoints
            spec = part[FILES_KEY]
            try:
                spec["in_checkpoints"] = Path(spec["path"]).absolute().relative_to(folder.absolute()).as_posix()
            except ValueError:  # elsewhere: only the absolute path
                pass
        atomic_write(path, write, binary=True)
        atomic_write(checksum_path(path), lambda fh: fh.write(f"{hashed['w'].digest.hexdigest()}  {path.name}\n"))
    except (OSError, RuntimeError) as exc:  # a full or failing disk (torch.save wraps some OSErrors in RuntimeError)
        raise CheckpointError(
            f"cannot write checkpoint '{path}' ({getattr(exc, 'strerror', None) or exc}); free "
            f"space there or move checkpoints with --checkpoint-dir; earlier checkpoints are "
            f"intact"
        ) from None
    for old in list_checkpoints(run_dir, folder)[:-keep]:
        old.unlink()
        checksum_path(old).unlink(missing_ok=True)
    kept = [p.name for p in list_checkpoints(run_dir, folder)]
    for part in referenced_files(state):
        kind = _FILE_KINDS.get(part[FILES_KEY]["kind"])
        if kind is not None:
            try:
                kind.saved(part, path.name, kept)
            except OSError as exc:  # only what is kept beside the files grows: the checkpoint is whole
                print(f"chdrl: warning: cannot prune the files beside {path.name}: {exc}", file=sys.stderr)
    return path


def load_checkpoint(path: Path) -> dict[str, Any]:
    """A checkpoint's state, read without running any code from the file (``weights_only=True``)."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:  # a global outside the allowed ones: code would run to load it
        raise CheckpointError(
            f"checkpoint '{path}' needs code to load (a format-1 checkpoint of an earlier chdrl, "
            f"or a file that is not a chdrl checkpoint); chdrl will not run it. If you trust "
            f"the file: python -m chdrl.core.checkpoint convert {path}"
        ) from None
    except Exception as exc:  # truncated zip, ...: name the file, not torch's internals
        raise CorruptCheckpoint(
            f"checkpoint '{path}' is corrupt or truncated ({type(exc).__name__}); "
            f"delete it to resume from an earlier one"
        ) from None
    if not isinstance(state, dict) or state.get("format") != FORMAT_VERSION:
        raise CheckpointError(f"checkpoint '{path}' is not a chdrl checkpoint of format {FORMAT_VERSION}")
    return decode(state)


def convert(path: Path) -> Path:
    """Rewrite a format-1 checkpoint (a full pickle) in format 2. It unpickles the file: only for files you trust."""
    path = Path(path)
    state = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(state, dict) or state.get("format") != 1:
        raise CheckpointError(f"'{path}' is not a format-1 chdrl checkpoint")
    state.pop("format")
    data = {"format": FORMAT_VERSION, **encode(state)}
    atomic_write(path, lambda fh: torch.save(data, fh), binary=True)
    return path


def latest_checkpoint(run_dir: Path, folder: Path | None = None) -> Path:
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise CheckpointError(f"--resume: run directory '{run_dir}' not found")
    found = list_checkpoints(run_dir, folder)
    if not found:
        raise CheckpointError(f"--resume: no checkpoint in '{checkpoint_dir(run_dir, folder)}'; nothing to resume")
    return found[-1]


def restore_referenced_files(state: dict[str, Any], folder: Path, path: Path) -> None:
    """Bring the files that a checkpoint's state references back to that state.

    A part's files are looked for where the save found them, relative to the checkpoint folder (so a moved run
    folder still finds them), else at their absolute path. Each part restored is marked so: its ``FILES_KEY``
    entry's ``"restored"`` is the folder (its own ``load_state_dict`` need not restore it again).

    Args:
        state: the checkpoint's state (:func:`load_checkpoint`).
        folder: the checkpoint folder.
        path: the checkpoint file (named in the error).

    Raises:
        CorruptCheckpoint: one line, the checkpoint and the file that cannot be restored.
    """
    for part in referenced_files(state):
        spec = part[FILES_KEY]
        kind = _FILE_KINDS.get(spec["kind"])
        if kind is None:  # no module that writes them is loaded: the part's own load_state_dict checks them
            continue
        inside = spec.get("in_checkpoints")
        if inside is None or Path(inside).is_absolute() or ".." in Path(inside).parts:  # (only inside the folder)
            where = Path(spec["path"])
        else:
            where = Path(folder) / inside
        try:
            kind.restore(part, where)
        except CorruptCheckpoint as exc:
            raise CorruptCheckpoint(f"checkpoint '{path}': {exc.args[0]}") from None
        except (OSError, RuntimeError, ValueError, KeyError, IndexError) as exc:  # a file unreadable, not of its kind
            what = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise CorruptCheckpoint(f"checkpoint '{path}': its files in '{where}' cannot be read ({what})") from None
        spec["restored"] = str(where.resolve())


def resume_checkpoint(run_dir: Path, folder: Path | None = None) -> dict[str, Any]:
    """The state of the newest sound checkpoint of a run; a corrupt or truncated newer one, or one whose referenced
    files (a memmap memory) cannot be restored to its state, is passed over with one warning line (it stays on
    disk; the run's next checkpoint replaces the set). The files of the one returned are restored to its state."""
    check_owner(run_dir, checkpoint_dir(run_dir, folder))  # only this run's own checkpoints
    found = list_checkpoints(run_dir, folder) if Path(run_dir).is_dir() else []
    latest = latest_checkpoint(run_dir, folder)  # (the one-line errors for no run / no checkpoint)
    for i, path in enumerate(reversed(found or [latest])):
        try:
            if verify_checkpoint(path) is False:  # changed since it was written: not this run's state
                raise CorruptCheckpoint(
                    f"checkpoint '{path}' does not match the SHA-256 written with it "
                    f"({checksum_path(path).name}): it was damaged or changed since"
                )
            state = load_checkpoint(path)
            restore_referenced_files(state, checkpoint_dir(run_dir, folder), path)
            return state
        except CorruptCheckpoint as exc:
            older = found[-2 - i] if len(found) >= i + 2 else None
            if older is None:
                raise
            print(f"chdrl: warning: {exc.args[0].split(';')[0]}; resuming from the older {older.name}", file=sys.stderr)
    raise CheckpointError(f"--resume: no sound checkpoint in '{checkpoint_dir(run_dir, folder)}'")


def main(argv: list[str] | None = None) -> int:
    """``python -m chdrl.core.checkpoint convert FILE...``: format-1 checkpoints you trust, rewritten in format 2."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2 or args[0] != "convert":
        print(
            "usage: python -m chdrl.core.checkpoint convert CHECKPOINT.pt [...]  (unpickles each file: trusted files "
            "only)",
            file=sys.stderr,
        )
        return 2
    for name in args[1:]:
        try:
            print(f"converted {convert(Path(name))}")
        except (CheckpointError, OSError, pickle.UnpicklingError, RuntimeError) as exc:
            print(f"chdrl: error: {exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
