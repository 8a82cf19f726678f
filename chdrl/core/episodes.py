"""Episodes from a collector's batches: where they end, and whole ones across batches (Algorithm 2's M_e).

One implementation for the agents (each joins its collector's batches into the finished episodes of its turn)
and the memory (:meth:`chdrl.memory.LocalGlobalMemory.add_collector_batch`, a user's collector):
:func:`split_episodes` cuts one batch, and an :class:`EpisodeStitcher` keeps the unfinished tail of each env's
row until a later batch finishes it.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase


def _flag(td: TensorDictBase, key) -> torch.Tensor | None:
    """A done-like flag of ``td`` as a bool vector over its first dim (TorchRL's ``[T]`` or ``[T, 1]``)."""
    value = td.get(key, None)
    return None if value is None else value.reshape(td.shape[0], -1).any(-1).bool()


def episode_ends(td: TensorDictBase) -> torch.Tensor:
    """Where an episode ends in a ``[T]`` batch: ``("next", "done")`` or ``("next", "truncated")``."""
    ends = torch.zeros(td.shape[0], dtype=torch.bool, device=td.device)
    for key in (("next", "done"), ("next", "truncated")):
        flag = _flag(td, key)
        if flag is not None:
            ends |= flag
    return ends


def _cuts(row: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """A ``[T]`` row's episode ends, and where it is cut: at an end, or where the collector's trajectory id
    changes (the last step of a trajectory the collector left)."""
    ends = episode_ends(row)
    cuts = ends.clone()
    traj = row.get(("collector", "traj_ids"), None)
    if traj is not None:
        traj = traj.reshape(row.shape[0], -1)[:, 0]
        cuts[:-1] |= traj[1:] != traj[:-1]
    return ends, cuts


def split_episodes(batch: TensorDictBase) -> tuple[list[TensorDictBase], list[TensorDictBase]]:
    """Split a collector batch ``[T]`` (or ``[N, T]``: N envs) into ``(finished, unfinished)`` episodes.

    Args:
        batch: a collector batch, a TensorDict of batch_size ``[T]`` or ``[N, T]``.

    Returns:
        ``(finished, unfinished)``: lists of ``[t]`` TensorDicts, one per episode piece.

    An episode ends where ``("next", "done")`` or ``("next", "truncated")`` is set (shapes ``[..., T]`` or
    ``[..., T, 1]``); with ``("collector", "traj_ids")`` a change of trajectory id also starts a new one. The
    pieces after the last end of each env's row are ``unfinished`` (an episode the next batch continues).
    """
    if not isinstance(batch, TensorDictBase) or batch.batch_dims not in (1, 2):
        raise ValueError("split_episodes takes a TensorDict of batch_size [T] or [N, T]")
    rows = [batch] if batch.batch_dims == 1 else list(batch.unbind(0))
    finished, unfinished = [], []
    for row in rows:
        ends, cuts = _cuts(row)
        start = 0
        for end in cuts.nonzero().flatten().tolist():
            (finished if bool(ends[end]) else unfinished).append(row[start : end + 1])
            start = end + 1
        if start < row.shape[0]:
            unfinished.append(row[start:])
    return finished, unfinished


def _join(pieces: list[TensorDictBase]) -> TensorDictBase:
    return torch.cat(pieces) if len(pieces) > 1 else pieces[0]


class EpisodeStitcher:
    """Whole episodes from a collector's batches: the unfinished tail of each env's row is kept and completed by
    the next batch, so a gate on the episode's return (the memory rule) sees whole episodes.

    ``push(batch)`` takes a collector batch ``[T]`` or ``[N, T]`` (N envs, each row continued by the same row of
    the next batch) and returns the episodes it finished, a kept tail in front of its row's first episode. A piece
    the collector left without an end (its ``traj_ids`` change) is no episode to continue: it is in
    ``abandoned`` until :meth:`flush`. ``flush()`` returns, and forgets, the tails still running and the
    abandoned pieces (e.g. at the end of a turn: global memory only, they have no return).
    :meth:`chdrl.memory.LocalGlobalMemory.add_collector_batch` takes one as ``stitcher=``. It takes no argument: a
    stitcher starts empty; keep one per collector. A tail is kept as its pieces and joined once, when its episode
    ends (no copy per batch).
    """

    def __init__(self):
        self._tails: dict[int, list[TensorDictBase]] = {}  # env row -> the pieces of its episode in progress
        self.abandoned: list[TensorDictBase] = []

    @property
    def pending(self) -> dict[int, TensorDictBase]:
        """Each env row's episode still running, its pieces joined (row -> ``[t]`` TensorDict)."""
        return {i: _join(pieces) for i, pieces in self._tails.items()}

    @property
    def running(self) -> bool:
        """An episode is in progress in some row (steps kept, not yet finished)."""
        return bool(self._tails)

    def push(self, batch: TensorDictBase) -> list[TensorDictBase]:
        if not isinstance(batch, TensorDictBase) or batch.batch_dims not in (1, 2):
            raise ValueError("EpisodeStitcher.push takes a collector batch: a TensorDict of batch_size [T] or [N, T]")
        rows = [batch] if batch.batch_dims == 1 else list(batch.unbind(0))
        finished = []
        for i, row in enumerate(rows):
            pieces = self._tails.pop(i, [])
            if pieces:
                keys = pieces[0].keys(True, True)
                try:
                    row = row.select(*keys)
                except KeyError as exc:
                    raise ValueError(
                        f"EpisodeStitcher.push: this batch's row {i} does not continue the last one's "
                        f"(its keys differ: {exc})"
                    ) from None
            ends, cuts = _cuts(row)
            start = 0
            for end in cuts.nonzero().flatten().tolist():
                try:
                    episode = _join(pieces + [row[start : end + 1]])
                except RuntimeError as exc:
                    raise ValueError(
                        f"EpisodeStitcher.push: this batch's row {i} does not continue the last one's "
                        f"(its shapes differ: {exc})"
                    ) from None
                (finished if bool(ends[end]) else self.abandoned).append(episode)
                pieces, start = [], end + 1
            if start < row.shape[0]:
                pieces.append(row[start:] if start else row)
            if pieces:
                self._tails[i] = pieces
        return finished

    def flush(self) -> list[TensorDictBase]:
        out = self.abandoned + [_join(self._tails[i]) for i in sorted(self._tails)]
        self._tails, self.abandoned = {}, []
        return out

    def flush_truncated(self) -> TensorDictBase | None:
        """The one row's episode still running, its last step marked done (truncated, not terminated), and
        forgotten; None when none runs (an agent's turn ends: its unfinished episode, as Algorithm 2 keeps it)."""
        pieces = self._tails.pop(0, None)
        if pieces is None:
            return None
        episode = torch.cat(pieces) if len(pieces) > 1 else pieces[0].clone()
        episode["next", "done"][-1] = True
        if ("next", "truncated") in episode.keys(True):
            episode["next", "truncated"][-1] = True
        return episode

    def clear(self) -> None:
        """Forget every tail and abandoned piece."""
        self._tails, self.abandoned = {}, []
