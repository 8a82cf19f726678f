"""Storages of the LGM: the (global, local) pair of FIFO memories (paper Algorithm 2 lines 9-13) as one TorchRL
storage, and a memmap member storage whose state_dict references its files and restores them exactly (an undo
journal of the rows overwritten since, and a checksum of the rows in use)."""

from __future__ import annotations

import json
import os
import shutil
import struct
import warnings
from pathlib import Path
from typing import Any

import torch
from tensordict import MemoryMappedTensor, TensorDict, TensorDictBase
from torchrl.data import LazyMemmapStorage
from torchrl.data.replay_buffers.checkpointers import StorageCheckpointerBase
from torchrl.data.replay_buffers.storages import Storage

from chdrl.core.atomic import atomic_write
from chdrl.core.checkpoint import FILES_KEY, CorruptCheckpoint, register_files
from chdrl.core.compat import storage_generator, uniform_indices

__all__ = [
    "LocalGlobalStorage",
    "MemmapFilesStorage",
    "MemoryFilesError",
    "file_checksum",
    "restore_files",
    "row_checksum",
]


class LocalGlobalCheckpointer(StorageCheckpointerBase):
    """``dumps`` / ``loads`` of a :class:`LocalGlobalStorage`: each member with its own (TorchRL) checkpointer
    under ``path/global`` and ``path/local``, the members' index generators in ``path/index_rng.pt``."""

    def dumps(self, storage: LocalGlobalStorage, path) -> None:
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        for name, member in storage.members().items():
            if member.initialized:  # TorchRL's TensorStorageCheckpointer refuses a never-written storage
                member.dumps(path / name)
        torch.save(storage.rng_state(), path / "index_rng.pt")

    def loads(self, storage: LocalGlobalStorage, path) -> None:
        path = Path(path)
        for name, member in storage.members().items():
            if (path / name).is_dir():
                member.loads(path / name)
            else:
                member._empty()
        storage.set_rng_state(torch.load(path / "index_rng.pt"))


class LocalGlobalStorage(Storage):
    """The global and the local memory as one TorchRL storage.

    A ``(from_local, indices)`` pair (what :class:`~chdrl.memory.sampler.BernoulliSampler` draws) reads local when
    ``from_local``, else global; any other index (int, tensor, slice) addresses global, and so do ``len``,
    ``max_size`` and writes through ``set``: global is the replay memory, local its relay of good episodes.
    Each member keeps its own index generator (``chdrl.core.compat.storage_generator``); state_dict / dumps include them.
    """

    _default_checkpointer = LocalGlobalCheckpointer

    def __init__(self, global_storage: Storage, local_storage: Storage):
        super().__init__(max_size=global_storage.max_size)
        self.global_storage, self.local_storage = global_storage, local_storage

    def members(self) -> dict[str, Storage]:
        return {"global": self.global_storage, "local": self.local_storage}

    def get(self, index):
        if type(index) is tuple:
            from_local, index = index
            return (self.local_storage if from_local else self.global_storage).get(index)
        return self.global_storage.get(index)

    def set(self, cursor, data, *, set_cursor: bool = True):
        return self.global_storage.set(cursor, data, set_cursor=set_cursor)

    def __len__(self) -> int:
        return len(self.global_storage)

    def contains(self, item):
        return self.global_storage.contains(item)

    def _rand_given_ndim(self, batch_size: int) -> torch.Tensor:
        return uniform_indices(self.global_storage, batch_size)

    def _empty(self) -> None:
        for member in self.members().values():
            member._empty()

    def rng_state(self) -> dict[str, torch.Tensor]:
        return {name: storage_generator(member).get_state() for name, member in self.members().items()}

    def set_rng_state(self, state: dict[str, torch.Tensor]) -> None:
        # in place: the member generators are shared with the memory's global_buffer / local_buffer views
        for name, member in self.members().items():
            storage_generator(member).set_state(state[name])

    def state_dict(self) -> dict[str, Any]:
        return {**{name: member.state_dict() for name, member in self.members().items()}, "rng": self.rng_state()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        for name, member in self.members().items():
            member.load_state_dict(state_dict[name])
        self.set_rng_state(state_dict["rng"])

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(global={len(self.global_storage)}/{self.global_storage.max_size}, "
            f"local={len(self.local_storage)}/{self.local_storage.max_size})"
        )


def _rows(data: TensorDictBase) -> int:
    return data.batch_size[:1].numel()


# ---------------------------------------------------------------------------------------- memory file checksums
# A row's hash is splitmix64's finalizer (a bijection of 64-bit words) of sum_j w_j * a_j + (i + 1) * G, over the
# row's bytes read as words w_j (the widest of 8, 4, 2 or 1 bytes that divides the row), with odd multipliers a_j
# and the row's index i; a file's checksum is the sum of its rows' hashes (mod 2**64) over the rows in use. A sum
# is updated row by row (minus an overwritten row's hash, plus its new one), and one changed word always changes
# its row's hash. It detects damage; it is no defence against a crafted file (the checkpoint's SHA-256 is).
_MASK = (1 << 64) - 1


def _int64(value: int) -> int:
    return value - (1 << 64) if value >= 1 << 63 else value


_GOLDEN, _MIX1, _MIX2 = (_int64(v) for v in (0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB))
_WORDS = {8: torch.int64, 4: torch.int32, 2: torch.int16, 1: torch.uint8}
_CHUNK = 1 << 17  # words hashed at a time (1 MiB of int64)
_COEFFICIENTS: dict[int, torch.Tensor] = {}


def _shift_right(x: torch.Tensor, bits: int) -> torch.Tensor:
    return (x >> bits) & ((1 << (64 - bits)) - 1)  # logical (torch's >> on int64 is arithmetic)


def _mix(x: torch.Tensor) -> torch.Tensor:
    x = x ^ _shift_right(x, 30)
    x = x * _MIX1  # int64 arithmetic wraps: everything here is mod 2**64
    x = x ^ _shift_right(x, 27)
    x = x * _MIX2
    return x ^ _shift_right(x, 31)


def _coefficients(n: int) -> torch.Tensor:
    if n not in _COEFFICIENTS:
        _COEFFICIENTS[n] = _mix((torch.arange(n, dtype=torch.int64) + 1) * _GOLDEN) | 1
    return _COEFFICIENTS[n]


def row_checksum(rows: torch.Tensor, index: torch.Tensor) -> int:
    """The sum (mod 2**64) of the hashes of ``rows`` (``[n, ...]``, any dtype) at positions ``index`` (``[n]``).

    Args:
        rows: the rows of one memory file, the first dimension the row.
        index: each row's position in its file.

    Returns:
        The rows' share of their file's checksum, an int in ``[0, 2**64)``.
    """
    n = rows.shape[0]
    if n == 0:
        return 0
    data = rows.detach().reshape(n, -1).contiguous().view(torch.uint8)
    width = data.shape[1]
    size = next(s for s in (8, 4, 2, 1) if width % s == 0)
    words = data.view(_WORDS[size]).reshape(n, width // size)
    coefficients = _coefficients(words.shape[1])
    step = max(1, _CHUNK // words.shape[1])
    index = index.to(torch.int64)
    total = 0
    for start in range(0, n, step):
        part = words[start : start + step].to(torch.int64)
        hashed = _mix(torch.mv(part, coefficients) + (index[start : start + step] + 1) * _GOLDEN)
        total += int(hashed.sum())
    return total & _MASK


def _rows_per_read(tensor: torch.Tensor) -> int:
    return max(1, (_CHUNK * 8) // max(1, tensor[0].numel()))


def file_checksum(tensor: torch.Tensor, length: int) -> int:
    """The checksum of a memory file's first ``length`` rows, read a chunk at a time.

    Args:
        tensor: the file's tensor (a ``MemoryMappedTensor``), the first dimension the row.
        length: the rows in use.

    Returns:
        An int in ``[0, 2**64)``.
    """
    step, total = _rows_per_read(tensor), 0
    for start in range(0, length, step):
        stop = min(length, start + step)
        total += row_checksum(tensor[start:stop], torch.arange(start, stop))
    return total & _MASK


def _indexed_checksum(tensor: torch.Tensor, index: torch.Tensor) -> int:
    """:func:`row_checksum` of the rows of ``tensor`` at ``index``, read a chunk at a time."""
    step, total = _rows_per_read(tensor), 0
    for start in range(0, index.numel(), step):
        part = index[start : start + step]
        total += row_checksum(tensor[part], part)
    return total & _MASK


# ------------------------------------------------------------------------------------------------ undo journals
# undo/<epoch>.undo in a member's folder: the rows in use at a mark (a state_dict) as they were before their first
# overwrite after it. Header: magic, files id, epoch, the id of the mark it follows. Records: n, n row indices, then
# each file's n rows (files in name order). A record is appended before its rows are overwritten; one cut short
# (the process died while appending it) is of rows not yet overwritten. The next mark closes it: -1, that mark's id
# and the write count then.
_UNDO = "undo"
_MAGIC = int.from_bytes(b"chdrlUN1", "little")
_HEADER = struct.Struct("<4q")
_CLOSED = -1
_MANIFEST = "checkpoints.json"  # in undo/: each kept checkpoint's mark (what a checkpoint's save prunes by)


class MemoryFilesError(CorruptCheckpoint):
    """A memmap memory's files cannot be restored exactly to a checkpoint's state (damaged, truncated, another
    memory's, or rows written since that cannot be reverted)."""


def _leaves(td: TensorDictBase, folder: Path) -> list[tuple[str, torch.Tensor]]:
    """The memory's files as ``(name relative to its folder, tensor)``, in name order."""
    root = Path(folder).resolve()
    out = []
    for _, leaf in td.items(include_nested=True, leaves_only=True):
        out.append((Path(leaf.filename).resolve().relative_to(root).as_posix(), leaf))
    return sorted(out, key=lambda item: item[0])


def _row_nbytes(leaf: torch.Tensor) -> int:
    return leaf[0].numel() * leaf.element_size()


def _journal(folder: Path, epoch: int) -> Path:
    return folder / _UNDO / f"{epoch:012d}.undo"


def _journals(folder: Path) -> dict[int, Path]:
    undo = folder / _UNDO
    if not undo.is_dir():
        return {}
    return {int(p.stem): p for p in undo.glob("*.undo") if p.stem.isdigit()}


def _append(path: Path, data: bytes) -> None:
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)  # never created here: a mark creates it, with its header
    except FileNotFoundError:
        raise MemoryFilesError(
            f"the undo journal '{path}' is gone (another memory over these files restored them to a checkpoint): "
            f"this one cannot write to them any more; load a state into the memory that restored them"
        ) from None
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
    finally:
        os.close(fd)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _read_header(path: Path, row_nbytes: int) -> tuple[int, int, int, tuple[int, int] | None] | None:
    """``(files id, epoch, the mark it follows, (the mark that closed it, the write count then) or None)``; None:
    not a journal.

    Args:
        path: the journal.
        row_nbytes: the bytes of one row over all the memory's files (a record's size follows from it).
    """
    with open(path, "rb") as fh:
        head = fh.read(_HEADER.size)
        if len(head) < _HEADER.size:
            return None
        magic, files_id, epoch, parent = _HEADER.unpack(head)
        if magic != _MAGIC:
            return None
        size, pos, closed = path.stat().st_size, _HEADER.size, None
        while pos + 8 <= size:
            fh.seek(pos)
            (n,) = struct.unpack("<q", fh.read(8))
            if n == _CLOSED:
                tail = fh.read(16)
                closed = struct.unpack("<2q", tail) if len(tail) == 16 else None
                break
            if n < 0:  # damaged
                return None
            pos += 8 + n * (8 + row_nbytes)
    return files_id, epoch, parent, closed


def _undo(path: Path, leaves: list[tuple[str, torch.Tensor]]) -> None:
    """Write a journal's saved rows back into the files (a record cut short is skipped: nothing was overwritten)."""
    sizes = [_row_nbytes(leaf) for _, leaf in leaves]
    total = path.stat().st_size
    with open(path, "rb") as fh:
        fh.seek(_HEADER.size)
        pos = _HEADER.size
        while pos + 8 <= total:
            (n,) = struct.unpack("<q", fh.read(8))
            if n < 0 or pos + 8 + n * (8 + sum(sizes)) > total:  # its end, or a record cut short
                return
            index = torch.frombuffer(bytearray(fh.read(8 * n)), dtype=torch.int64)
            if n and (int(index.min()) < 0 or int(index.max()) >= leaves[0][1].shape[0]):
                raise MemoryFilesError(f"the undo journal '{path}' is damaged (a row index out of range)")
            for (_, leaf), size in zip(leaves, sizes, strict=True):
                rows = torch.frombuffer(bytearray(fh.read(n * size)), dtype=leaf.dtype)
                leaf[index] = rows.reshape(n, *leaf.shape[1:])
            pos += 8 + n * (8 + sum(sizes))


def _chain(folder: Path, state: dict[str, Any], files_id: int, writes: int, leaves) -> list[Path]:
    """The journals that take the files back to ``state``'s mark, newest first; a one-line error if they cannot."""
    mark = state["epoch"]
    found = {e: p for e, p in _journals(folder).items() if e > mark}
    since = writes - state["writes"]
    if since < 0:
        raise MemoryFilesError(
            f"the memory files in '{folder}' are older than this checkpoint's memory (reverted to an earlier "
            f"checkpoint since): they cannot be brought forward to it"
        )
    if not found:
        if since == 0:
            return []
        raise MemoryFilesError(
            f"the memory files in '{folder}' hold {since} writes made after this checkpoint and no undo journal "
            f"to revert them (journals are kept for the kept checkpoints only): its memory cannot be restored exactly"
        )
    row_nbytes = sum(_row_nbytes(leaf) for _, leaf in leaves)
    chain, expected, epoch = [], state["mark"], mark + 1
    while True:  # each journal follows the mark that closed the one before; the last is open, or closed unwritten
        path = found.get(epoch)
        header = None if path is None else _read_header(path, row_nbytes)
        if header is None or header[:3] != (files_id, epoch, expected):
            raise _missing_journal(folder, epoch)
        chain.append(path)
        closed = header[3]
        if closed is None or (closed[1] == writes and epoch + 1 not in found):
            return chain[::-1]
        expected, epoch = closed[0], epoch + 1


def _missing_journal(folder: Path, epoch: int) -> MemoryFilesError:
    return MemoryFilesError(
        f"the undo journal '{_journal(folder, epoch)}' is missing or not this memory's: the rows written after "
        f"this checkpoint cannot be reverted, its memory cannot be restored exactly"
    )


def restore_files(state: dict[str, Any], folder) -> None:
    """Bring a memmap member's files in ``folder`` back to a checkpoint's state, verified, or raise.

    The files' sizes are checked first (a truncated file would be zero-extended when opened), then every undo
    journal newer than the state's mark is written back, newest first, and each file's checksum over the rows in
    use is compared with the one recorded at the mark. On success the journals newer than the mark are removed
    (the rows written after it are gone) and the write count is the state's.

    Args:
        state: a :class:`MemmapFilesStorage` ``state_dict`` (of format 2: with checksums).
        folder: the member's folder (its ``scratch_dir``).

    Raises:
        MemoryFilesError: a file is missing, truncated, damaged or another memory's, or the rows written after the
            mark cannot be reverted (their journal was pruned or lost). The message names the file.
    """
    folder = Path(folder)
    writes_file = folder / "writes.memmap"
    for name, size in {**state["sizes"], "writes.memmap": 16}.items():
        path = folder / name
        if not path.is_file():
            raise MemoryFilesError(f"memory file '{path}' is missing: the checkpoint's memory cannot be restored")
        actual = path.stat().st_size
        if actual != size:
            raise MemoryFilesError(
                f"memory file '{path}' is {actual} bytes, {size} when the checkpoint was written (truncated or "
                f"replaced): the checkpoint's memory cannot be restored"
            )
    writes = MemoryMappedTensor.from_filename(writes_file, dtype=torch.int64, shape=torch.Size([2]))
    files_id, count = writes.tolist()
    if files_id != state["files"]:
        raise MemoryFilesError(
            f"memory file '{writes_file}' names other files than this checkpoint's (another memory's, or rewritten "
            f"since by a load): the checkpoint's memory cannot be restored"
        )
    td = TensorDict.load_memmap(folder)
    leaves = _leaves(td, folder)
    if [name for name, _ in leaves] != sorted(state["sizes"]):
        raise MemoryFilesError(
            f"the memory files in '{folder}' are not the checkpoint's ({', '.join(name for name, _ in leaves)} "
            f"instead of {', '.join(sorted(state['sizes']))})"
        )
    chain = _chain(folder, state, files_id, count, leaves)
    for path in chain:
        _undo(path, leaves)
    for name, leaf in leaves:
        if file_checksum(leaf, state["_len"]) != int(state["checksums"][name], 16):
            raise MemoryFilesError(
                f"memory file '{folder / name}' does not match the checksum recorded with the checkpoint (damaged "
                f"or changed since): the checkpoint's memory cannot be restored"
            )
    writes[1] = state["writes"]
    for epoch, path in _journals(folder).items():  # the rows written after the mark are gone
        if epoch > state["epoch"]:
            path.unlink(missing_ok=True)


def _saved_with_checkpoint(state: dict[str, Any], name: str, kept: list[str]) -> None:
    """After checkpoint ``name`` was written: record its mark, and remove the journals no kept checkpoint needs."""
    folder = Path(state["memmap"])
    undo = folder / _UNDO
    if not undo.is_dir():
        return
    manifest = undo / _MANIFEST
    try:
        marks = json.loads(manifest.read_text()) if manifest.is_file() else {}
    except ValueError:
        marks = {}
    marks = {k: v for k, v in marks.items() if k in kept and isinstance(v, int)}
    marks[name] = state["epoch"]
    atomic_write(manifest, lambda fh: fh.write(json.dumps(marks)))
    oldest = min(marks.values())  # restoring mark m needs the journals after it only
    for epoch, path in _journals(folder).items():
        if epoch <= oldest:
            path.unlink(missing_ok=True)


register_files("memmap", restore=restore_files, saved=_saved_with_checkpoint)


class MemmapFilesStorage(LazyMemmapStorage):
    """A ``LazyMemmapStorage`` in ``scratch_dir`` whose ``state_dict`` references its files, not the tensors.

    ``state_dict`` is a mark: the folder, the length, a write count and each file's checksum over the rows in use
    (kilobytes). The files are live: transitions written after a mark overwrite rows in place, so before a row in
    use at the last mark is overwritten for the first time, its content is appended to that mark's undo journal
    (``scratch_dir/undo/<epoch>.undo``). ``load_state_dict`` re-opens the files of THIS storage's folder (the
    run folder may have moved), writes the journals newer than the state's mark back (newest first), checks each
    file's checksum, and resumes from there: the memory is the mark's, bit for bit, or a one-line
    :class:`MemoryFilesError` names the file that is not (nothing is mixed). It also accepts TorchRL's tensor
    ``state_dict`` (an in-RAM memory's), copied into the files. ``dumps`` is TorchRL's: a full copy.

    Cost: a mark hashes the rows written since the previous one and fsyncs the files (pages not yet written
    back); a write into rows in use also writes their old content to the journal. The journals are removed
    when no kept checkpoint needs them (``chdrl.core.checkpoint.save_checkpoint`` says which are kept), and
    those older than the last ``keep_marks`` marks in any case.

    Args:
        max_size: the capacity, in transitions.
        scratch_dir: the folder of the files (made at the first write; files already there are overwritten then,
            or re-opened by ``load_state_dict``).
    """

    keep_marks = 16  # marks whose memory stays restorable without a checkpoint's save pruning the journals

    def __init__(self, max_size: int, *, scratch_dir):
        super().__init__(max_size, scratch_dir=scratch_dir, existsok=True, auto_cleanup=False)
        self._writes: MemoryMappedTensor | None = None  # [files id, rows written]
        self._epoch = 0  # marks taken: the live journal is undo/<epoch>.undo
        self._len_mark = 0  # rows in use at the last mark: the ones a first overwrite journals
        self._mark_id: int | None = None
        self._dirty: torch.Tensor | None = None  # rows written since the last mark
        self._sums: dict[str, int] = {}  # each file's checksum at the last mark
        self._undone: dict[str, int] = {}  # the hashes of the rows journaled since (their content at the mark)
        self._rehash = True  # the next mark hashes every row in use (the files were rewritten or emptied)
        self._leaf_cache: tuple[Any, list] | None = None

    def _files(self) -> list[tuple[str, torch.Tensor]]:
        """The files of the open storage, by name (see :func:`_leaves`), found once per opening."""
        if self._leaf_cache is None or self._leaf_cache[0] is not self._storage:
            self._leaf_cache = (self._storage, _leaves(self._storage, self._folder))
        return self._leaf_cache[1]

    @property
    def _folder(self) -> Path:
        return Path(self.scratch_dir)

    @property
    def _writes_file(self) -> Path:
        return self._folder / "writes.memmap"

    def _new_files(self) -> None:
        files_id = int.from_bytes(os.urandom(7), "little")  # not torch's RNG: writes draw no random numbers
        self._writes = MemoryMappedTensor.from_tensor(
            torch.tensor([files_id, 0]), filename=self._writes_file, existsok=True
        )

    def _forget_marks(self) -> None:
        """No mark to go on from: the journals go, and the next mark hashes every row in use."""
        shutil.rmtree(self._folder / _UNDO, ignore_errors=True)
        self._epoch, self._len_mark, self._mark_id = 0, 0, None
        self._dirty = torch.zeros(self.max_size, dtype=torch.bool)
        self._sums, self._undone, self._rehash = {}, {}, True

    def _new_lineage(self) -> None:
        """Files whose rows were not written through :meth:`set` (created, or rewritten whole): a new files id,
        so that no earlier mark is restored from them."""
        self._new_files()
        self._forget_marks()

    def _init(self, data) -> None:
        super()._init(data)
        self._new_lineage()

    def _empty(self) -> None:
        super()._empty()
        self._rehash = True

    def _index(self, cursor) -> torch.Tensor:
        if isinstance(cursor, slice):
            return torch.arange(*cursor.indices(self.max_size))
        return torch.as_tensor(cursor, dtype=torch.int64).reshape(-1) % self.max_size

    def _journal_rows(self, index: torch.Tensor) -> None:
        """Append the content of the rows of ``index`` in use at the last mark and not yet saved since."""
        if not self._len_mark:
            return
        index = index[index < self._len_mark]
        index = index[~self._dirty[index]].unique()
        if not index.numel():
            return
        parts = [struct.pack("<q", index.numel()), index.numpy().tobytes()]
        hashes = {}
        for name, leaf in self._files():
            rows = leaf[index]
            parts.append(rows.contiguous().view(torch.uint8).numpy().tobytes())
            hashes[name] = row_checksum(rows, index)
        _append(_journal(self._folder, self._epoch), b"".join(parts))  # before the rows are overwritten
        self._dirty[index] = True
        for name, value in hashes.items():
            self._undone[name] = (self._undone.get(name, 0) + value) & _MASK

    def set(self, cursor, data, *, set_cursor: bool = True):
        index = self._index(cursor)
        if self.initialized:
            self._journal_rows(index)
        super().set(cursor, data, set_cursor=set_cursor)
        self._dirty[index] = True
        self._writes[1] += _rows(data)

    def _open(self, state_dict: dict[str, Any]) -> None:
        try:
            self._storage = TensorDict.load_memmap(self.scratch_dir)
            self._writes = MemoryMappedTensor.from_filename(self._writes_file, dtype=torch.int64, shape=torch.Size([2]))
        except FileNotFoundError as exc:
            raise FileNotFoundError(
                f"no memory files in {self.scratch_dir} (the state_dict was taken in {state_dict['memmap']}): {exc}"
            ) from None
        self.initialized = True

    def _check_intact(self, state_dict: dict[str, Any]) -> None:
        """A state of an earlier chdrl (no checksums): a warning when rows were written over since."""
        files_id, writes = self._writes.tolist()
        since, length = writes - state_dict["writes"], state_dict["_len"]
        if files_id != state_dict["files"] or since < 0:
            problem = "are not the ones this state_dict was taken with"
        elif length + since > self.max_size:
            newer = min(length, length + since - self.max_size)
            problem = (
                f"got {since} transitions after this state_dict was taken: {newer} of its {length} "
                "transitions are newer ones"
            )
        else:
            return
        warnings.warn(
            f"the memory files in {self.scratch_dir} {problem} (the files are live, a state_dict "
            "references them): the memory is not restored exactly",
            RuntimeWarning,
            stacklevel=2,
        )

    def _mark(self) -> dict[str, Any]:
        """This moment as a mark: the files' checksums and sizes, the files synced, a new undo journal opened."""
        leaves = self._files()
        length = self._len
        if self._rehash:
            sums = {name: file_checksum(leaf, length) for name, leaf in leaves}
        else:
            rows = self._dirty[:length].nonzero().flatten()
            sums = {
                name: (self._sums.get(name, 0) - self._undone.get(name, 0) + _indexed_checksum(leaf, rows)) & _MASK
                for name, leaf in leaves
            }
        live = _journal(self._folder, self._epoch)
        for name, _ in leaves:
            _fsync(self._folder / name)
        _fsync(self._writes_file)
        mark_id = int.from_bytes(os.urandom(7), "little")
        files_id = int(self._writes[0])
        nxt = _journal(self._folder, self._epoch + 1)
        nxt.parent.mkdir(exist_ok=True)
        atomic_write(nxt, lambda fh: fh.write(_HEADER.pack(_MAGIC, files_id, self._epoch + 1, mark_id)), binary=True)
        if live.is_file():
            _append(live, struct.pack("<3q", _CLOSED, mark_id, int(self._writes[1])))
            _fsync(live)
        state = {
            "epoch": self._epoch,
            "mark": mark_id,
            "checksums": {name: f"{value:016x}" for name, value in sums.items()},
            "sizes": {name: (self._folder / name).stat().st_size for name, _ in leaves},
        }
        self._epoch += 1
        self._len_mark, self._mark_id = length, mark_id
        self._dirty.zero_()
        self._sums, self._undone, self._rehash = sums, {}, False
        for epoch, path in _journals(self._folder).items():
            if epoch <= self._epoch - self.keep_marks:  # restoring mark m needs the journals after it
                path.unlink(missing_ok=True)
        return state

    def state_dict(self) -> dict[str, Any]:
        state = {"memmap": self.scratch_dir, "initialized": self.initialized, "_len": self._len}
        if self.initialized:
            state["files"], state["writes"] = self._writes.tolist()
            state.update(self._mark())
            state[FILES_KEY] = {"kind": "memmap", "path": str(self._folder.absolute())}
        return state

    def _resume_at(self, state_dict: dict[str, Any]) -> None:
        """Go on from ``state_dict``'s mark (the files hold it): a fresh undo journal after it."""
        self._len = state_dict["_len"]
        self._epoch = state_dict["epoch"] + 1
        self._len_mark, self._mark_id = self._len, state_dict["mark"]
        self._dirty = torch.zeros(self.max_size, dtype=torch.bool)
        self._sums = {name: int(value, 16) for name, value in state_dict["checksums"].items()}
        self._undone, self._rehash = {}, False
        live = _journal(self._folder, self._epoch)
        live.parent.mkdir(exist_ok=True)
        header = _HEADER.pack(_MAGIC, int(self._writes[0]), self._epoch, self._mark_id)
        atomic_write(live, lambda fh: fh.write(header), binary=True)

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if not state_dict["initialized"]:  # an empty memory's: the files (if any) stay, unread
            self._len = 0
        elif FILES_KEY in state_dict:
            if not (self._folder / "meta.json").is_file() or not self._writes_file.is_file():
                raise FileNotFoundError(
                    f"no memory files in {self.scratch_dir} (the state_dict was taken in {state_dict['memmap']})"
                )
            restored = state_dict[FILES_KEY].get("restored")
            if restored is None or Path(restored).resolve() != self._folder.resolve():
                restore_files(state_dict, self._folder)  # (resume_checkpoint did it when restored is this folder)
            if not self.initialized:
                self._open(state_dict)
            self._resume_at(state_dict)
        elif "memmap" in state_dict:  # an earlier chdrl's reference to the files, without checksums
            if not self.initialized:
                self._open(state_dict)
            self._check_intact(state_dict)
            self._writes[1] = state_dict["writes"]
            self._len = state_dict["_len"]
            self._forget_marks()
        else:  # tensors: an in-RAM storage's state_dict
            if not self.initialized:
                self._init(TensorDict().load_state_dict(state_dict["_storage"], strict=False)[0])
            super().load_state_dict(state_dict)
            self._new_lineage()  # every row rewritten: older references to the files are void
        self._bump_mutation_revision()

    def loads(self, path) -> None:
        super().loads(path)
        self._new_lineage()  # every row rewritten (or TorchRL's checkpointer opened the files in scratch_dir)
