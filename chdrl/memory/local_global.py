"""Local-Global Memory Relay (LGM) for the CHDRL global off-policy agent, as one TorchRL replay buffer.

Writes: paper Algorithm 2, lines 9-13 (every episode -> global; qualified episodes -> local), in
:class:`~chdrl.memory.writer.LocalGlobalWriter`.
Sampling: paper Algorithm 3, lines 3-8 (o ~ Bernoulli(p); o=1 -> whole batch from local, else global), in
:class:`~chdrl.memory.sampler.BernoulliSampler`.
The memory rule of the authors' code (docs/reference-code.md): local stores an episode only if it comes from the global agent (or a local
agent that accepted a transfer) AND its return R > R_m = min of the agents' current scores.

:class:`LocalGlobalMemory` is a ``TensorDictReplayBuffer`` over a
:class:`~chdrl.memory.storage.LocalGlobalStorage` (two ``LazyTensorStorage`` s, or two memmap storages). Not
TorchRL's ``ReplayBufferEnsemble``: it splits every batch over its members (``num_buffer_sampled``), returns
``[k, B/k]`` samples carrying ``("index", "buffer_ids")``, has no readiness rule (a fixed ``p`` raises on an empty
member) and its ``len`` counts members.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from pydantic import NonNegativeInt, PositiveInt, TypeAdapter, ValidationError, model_validator
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, RoundRobinWriter, TensorDictReplayBuffer, TensorStorage

from chdrl.core.compat import NoIndexInData, plain_sample, silence_batch_size_warning, storage_tensors
from chdrl.core.episodes import EpisodeStitcher, episode_ends, split_episodes
from chdrl.memory.config import MemoryConfig
from chdrl.memory.sampler import BernoulliSampler, check_batch_fits
from chdrl.memory.storage import LocalGlobalStorage, MemmapFilesStorage
from chdrl.memory.writer import TO_LOCAL, TRANSITION_KEYS, LocalGlobalWriter, as_keys, select_keys, stored_keys

__all__ = [
    "TO_LOCAL",
    "TRANSITION_KEYS",
    "LocalGlobalMemory",
    "MemoryArgs",
    "TransitionBuffer",
    "bytes_per_transition",
]

_STATE_VERSION = 2  # 1: the two-buffer class before it became one TorchRL buffer (still loaded)


class MemoryArgs(MemoryConfig):
    """The constructor arguments of :class:`LocalGlobalMemory`: the recipe's ``MemoryConfig`` rules (one place for
    both) plus what the loop supplies."""

    batch_size: PositiveInt = 256
    seed: int | None = None
    device: str = "cpu"
    path: Path | None = None
    prefetch: NonNegativeInt | None = None

    @model_validator(mode="after")
    def _consistent(self) -> MemoryArgs:
        if self.min_local > self.local_capacity:
            raise ValueError(f"min_local ({self.min_local}) must be <= local_capacity ({self.local_capacity})")
        if self.storage == "memmap" and self.path is None:
            raise ValueError("storage 'memmap' needs path (the folder of the memory files)")
        if self.storage == "memmap" and torch.device(self.device).type != "cpu":
            raise ValueError(f"storage 'memmap' keeps the memory on the CPU, got device {self.device!r}")
        return self


def _one_line(exc: ValidationError, name: str = "") -> ValueError | TypeError:
    """pydantic's first error as one line naming the argument (TypeError for a wrong type)."""
    err = exc.errors()[0]
    field = ".".join(str(part) for part in err["loc"]) or name
    msg = err["msg"].removeprefix("Value error, ")
    text = f"{field}: {msg}, got {err['input']!r}" if field else msg
    return (TypeError if err["type"].endswith("_type") else ValueError)(text)


_POSITIVE_INT = TypeAdapter(PositiveInt)


def _positive_int(name: str, value: Any) -> int:
    try:
        return _POSITIVE_INT.validate_python(value)
    except ValidationError as exc:
        raise _one_line(exc, name) from None


def _select(td: TensorDictBase, name: str, keys: tuple | None, *, one_dim: bool) -> TensorDictBase:
    """Validate ``td`` and return a flat view holding only ``keys`` (None: its tensor keys)."""
    if not isinstance(td, TensorDictBase):
        raise TypeError(f"{name} must be a TensorDict, got {type(td).__name__}")
    if one_dim and td.batch_dims != 1:
        raise ValueError(f"{name} must be 1-D (batch_size [T]), got batch_size {list(td.batch_size)}")
    if td.batch_dims < 1:
        raise ValueError(f"{name} must have at least one batch dimension, got batch_size []")
    out = select_keys(td, keys if keys is not None else stored_keys(td), name)
    if td.batch_size.numel() == 0:
        raise ValueError(f"{name} is empty (batch_size {list(td.batch_size)})")
    if out.batch_dims != 1:
        out = out.reshape(-1)
    return out


def _check_one_episode(td: TensorDictBase) -> None:
    ends = episode_ends(td)[:-1].nonzero().flatten()
    traj = td.get(("collector", "traj_ids"), None)
    several_trajectories = traj is not None and bool((traj.reshape(-1) != traj.reshape(-1)[0]).any())
    if ends.numel() or several_trajectories:
        where = f"an episode ends at step {int(ends[0])} of {td.shape[0]}" if ends.numel() else "traj_ids differ"
        raise ValueError(
            f"add_episode takes one episode, but {where}; split a batch of several with "
            f"chdrl.memory.split_episodes (or add it with add_collector_batch)"
        )


def _storage_nbytes(storage) -> int:
    if not storage.initialized:
        return 0
    return int(sum(t.nbytes for t in storage_tensors(storage).values(True, True)))


def _user_storage(storage, name: str) -> int:
    """The capacity of a user-given member storage; a one-line error for one the memory cannot use."""
    if not isinstance(storage, TensorStorage):
        raise TypeError(
            f"from_storages: {name}_storage must be a TorchRL TensorStorage (LazyTensorStorage, "
            f"LazyMemmapStorage, ...), got {type(storage).__name__}"
        )
    if len(storage):
        raise ValueError(f"from_storages: {name}_storage must be empty, it holds {len(storage)} transitions")
    return storage.max_size


def _identity(batch):
    return batch


class _Setting:
    """A memory setting that lives on its sampler and / or writer (the first owner is read, every owner set)."""

    def __init__(self, *owners: str):
        self.owners = owners

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, memory, objtype=None):
        return self if memory is None else getattr(getattr(memory, self.owners[0]), self.name)

    def __set__(self, memory, value) -> None:
        for owner in self.owners:
            setattr(getattr(memory, owner), self.name, value)


class TransitionBuffer(NoIndexInData, TensorDictReplayBuffer):
    """A ``TensorDictReplayBuffer`` whose batches hold exactly the stored keys.

    No ``"index"`` entry is added to samples nor written into the data given to ``extend`` / ``add``: no
    sampler here uses priorities, and the memory's writer may store fewer rows than it is given (FIFO).
    """

    def sample(self, batch_size: int | None = None, return_info: bool = False):
        return plain_sample(self, batch_size, return_info=return_info)


class LocalGlobalMemory(TransitionBuffer):
    """Paper mechanism LGM: Algorithm 2 lines 9-13 (writes), Algorithm 3 lines 3-8 (Bernoulli sampling).

    One TorchRL replay buffer: storage :class:`~chdrl.memory.storage.LocalGlobalStorage` (global, local), sampler
    :class:`~chdrl.memory.sampler.BernoulliSampler`, writer :class:`~chdrl.memory.writer.LocalGlobalWriter`.
    ``len`` is the global memory's. TorchRL's ``extend`` / ``add`` write every transition to global (FIFO) and,
    when ``use_local``, the ones whose boolean ``TO_LOCAL`` (``"to_local"``) entry is True to local too: that entry
    is how :meth:`add_episode` hands its gate's decision to the writer; a collector or ``ReplayBufferTrainer``
    feeding ``extend`` writes global only. Only ``keys`` are stored (default: the tensor keys of the first write;
    chdrl's own runs store ``TRANSITION_KEYS``). ``sample`` returns a flat batch ``[B]`` of them (no ``"index"``),
    drawn from one memory; ``last_from_local`` says which (with ``return_info`` also ``info["from_local"]``).
    ``global_buffer`` / ``local_buffer`` are uniform TorchRL buffers over one member (same storage, writer and
    index generator). A transform (``transform=`` or ``append_transform``) applies to ``sample`` (not to
    ``sample_global``); ``prefetch=k`` draws k batches ahead (TorchRL's prefetch).

    Seeding: ``seed`` derives three seeds: the Bernoulli draw (the buffer's generator), and the global and local
    index sampling (each member storage's generator).

    Checkpoints: ``state_dict`` is ``{"version": 2, "config", "buffer": TorchRL's ReplayBuffer.state_dict (storage,
    writer cursors, generators, transforms, prefetch queue), "n_batches", "n_local_batches", "last_from_local"}``;
    ``dumps`` / ``loads`` (a folder) are TorchRL's,
    plus ``local_global.json`` (config and counters).

    With ``storage="memmap"`` both members are files under ``path/global`` and ``path/local``
    (:class:`~chdrl.memory.storage.MemmapFilesStorage`): ``state_dict`` references them (kilobytes) and
    ``load_state_dict`` re-opens this memory's ``path``. Each ``state_dict`` is a mark: the files are live, and
    before a row in use at the last mark is first overwritten, its content goes to that mark's undo journal, so
    ``load_state_dict`` takes the files back to the state's mark exactly (the rows written after it reverted,
    each file checked against the checksum recorded with the mark), or refuses with a one-line
    :class:`~chdrl.memory.storage.MemoryFilesError` naming the file (damaged, truncated, or its journal pruned:
    kept for the run's kept checkpoints). docs/api-memory.md gives the design and its cost.

    Args:
        global_capacity: FIFO capacity of the global memory (all episodes of all agents).
        local_capacity: FIFO capacity of the local memory (qualified episodes only).
        p_local: probability ``p`` that a whole batch is drawn from local memory.
        min_local: local memory is sampled only once it holds at least this many transitions
            (and at least one).
        batch_size: default batch size of :meth:`sample`.
        use_local: ``False`` is ablation CSPC-LM (uniform replay from global only; nothing stored locally).
        share_global: ``False`` is ablation CSPC-GM (episodes of local agents are dropped entirely).
        seed: seeds the Bernoulli draw and both memories' index sampling (``None``: non-deterministic).
        device: storage device.
        storage: ``"memory"`` (``LazyTensorStorage``) or ``"memmap"`` (files under ``path``).
        path: the folder of the memmap files (required with ``storage="memmap"``, unused otherwise).
        prefetch: batches sampled ahead in a thread (TorchRL ``prefetch``; None: off).
        transform: a TorchRL transform applied to sampled batches.
        keys: the TensorDict keys to store (strings or tuples of strings); ``None``: the tensor keys of the first
            write, fixed from then on. A later write without one of them is a one-line ``ValueError``; keys
            beyond them are not stored. Storages of your own: :meth:`from_storages`.
    """

    def __init__(
        self,
        global_capacity: int = 1_000_000,
        local_capacity: int = 20_000,
        p_local: float = 0.3,
        min_local: int = 10_000,
        batch_size: int = 256,
        use_local: bool = True,
        share_global: bool = True,
        seed: int | None = None,
        device: str = "cpu",
        *,
        storage: str = "memory",
        path: str | Path | None = None,
        prefetch: int | None = None,
        transform=None,
        keys=None,
        _storages: tuple | None = None,
    ):
        if _storages is not None:
            global_capacity = _user_storage(_storages[0], "global")
            local_capacity = _user_storage(_storages[1], "local")
            device = _storages[0].device if _storages[0].device != "auto" else device
        try:
            args = MemoryArgs(
                global_capacity=global_capacity,
                local_capacity=local_capacity,
                p_local=p_local,
                min_local=min_local,
                batch_size=batch_size,
                use_local=use_local,
                share_global=share_global,
                seed=seed,
                device=str(device),
                storage=storage,
                path=path,
                prefetch=prefetch,
            )
        except ValidationError as exc:
            raise _one_line(exc) from None
        self.global_capacity, self.local_capacity = args.global_capacity, args.local_capacity
        self.seed, self.device = seed, torch.device(args.device)
        self.storage_type = "custom" if _storages is not None else args.storage
        self.path = None if args.path is None else args.path.absolute()
        self.n_batches = self.n_local_batches = 0
        self.last_from_local = False

        root = torch.Generator().seed() if args.seed is None else args.seed
        seeds = torch.randint(2**62, (3,), generator=torch.Generator().manual_seed(root)).tolist()
        given = _storages or (None, None)
        self._global = self._member_buffer("global", self.global_capacity, seeds[1], given[0])
        self._local = self._member_buffer("local", self.local_capacity, seeds[2], given[1])
        super().__init__(
            storage=LocalGlobalStorage(self._global.storage, self._local.storage),
            sampler=BernoulliSampler(args.p_local, args.min_local, args.use_local),
            writer=LocalGlobalWriter(
                self._global.writer,
                self._local.writer,
                use_local=args.use_local,
                share_global=args.share_global,
                keys=keys,
            ),
            collate_fn=_identity,  # torchrl 0.14 gap: no default collate_fn for a Storage subclass
            batch_size=args.batch_size,
            prefetch=args.prefetch,
            transform=transform,
            generator=torch.Generator().manual_seed(seeds[0]),  # Bernoulli draw o ~ B(p)
        )
        # sample(batch_size) with another size than the default is this API's (as in sample_global):
        # silence TorchRL's one-time "conflicting batch_sizes" warning
        silence_batch_size_warning(self)

    @classmethod
    def from_storages(
        cls,
        global_storage,
        local_storage,
        *,
        p_local: float = 0.3,
        min_local: int = 10_000,
        batch_size: int = 256,
        use_local: bool = True,
        share_global: bool = True,
        seed: int | None = None,
        prefetch: int | None = None,
        transform=None,
        keys=None,
    ) -> LocalGlobalMemory:
        """The memory over two TorchRL storages of your own: global and local, each an empty ``TensorStorage``
        (``LazyTensorStorage``, ``LazyMemmapStorage``, ...; not a ``ListStorage``, whose samples are lists). The
        capacities are the storages' ``max_size``; the other arguments are the constructor's. The memory takes the
        storages over: it seeds their index generators and writes them through its own round-robin writers.

        The memory's parts (:class:`~chdrl.memory.storage.LocalGlobalStorage`,
        :class:`~chdrl.memory.sampler.BernoulliSampler`, :class:`~chdrl.memory.writer.LocalGlobalWriter`) do not
        assemble into a plain ``TensorDictReplayBuffer`` by hand: the writer writes each member through a writer
        registered on that member's storage, and sampling returns the stored keys without TorchRL's ``"index"``
        entry (:class:`TransitionBuffer`). This constructor is the way in for storages of your own; the writer
        refuses a hand-made assembly with a one-line ``TypeError`` saying so.
        """
        if global_storage is local_storage:
            raise ValueError("from_storages: global_storage and local_storage must be two storages, got one twice")
        return cls(
            p_local=p_local,
            min_local=min_local,
            batch_size=batch_size,
            use_local=use_local,
            share_global=share_global,
            seed=seed,
            prefetch=prefetch,
            transform=transform,
            keys=keys,
            _storages=(global_storage, local_storage),
        )

    @property
    def keys(self) -> tuple | None:
        """The stored keys (``None`` until the first write of a memory made with ``keys=None``)."""
        return self._writer.keys

    def _member_buffer(self, name: str, capacity: int, seed: int, storage=None) -> TransitionBuffer:
        if storage is None and self.storage_type == "memmap":
            storage = MemmapFilesStorage(capacity, scratch_dir=self.path / name)
        elif storage is None:
            storage = LazyTensorStorage(capacity, device=self.device)
        generator = torch.Generator(device=self.device)
        generator.manual_seed(seed)
        # RoundRobinWriter (not the TensorDict default writer): that one would also store an int64 "index"
        # entry per transition; we keep only the memory's keys.
        return TransitionBuffer(storage=storage, writer=RoundRobinWriter(), generator=generator)

    # ------------------------------------------------------------------ settings (live in sampler / writer)
    p_local = _Setting("_sampler")
    min_local = _Setting("_sampler")
    use_local = _Setting("_writer", "_sampler")
    share_global = _Setting("_writer")

    # ------------------------------------------------------------------ writes
    def add_episode(
        self,
        episode: TensorDictBase,
        *,
        from_global_agent: bool,
        accepted_transfer: bool = False,
        episode_return: float | None = None,
        min_score: float = float("-inf"),
    ) -> bool:
        """Store one episode (Algorithm 2, lines 9-13). Returns ``True`` when it also went to local.

        The gate is :meth:`LocalGlobalWriter.route <chdrl.memory.writer.LocalGlobalWriter.route>`: global always,
        except with ``share_global=False`` where local-agent episodes are dropped; local when ``use_local`` and
        (``from_global_agent`` or ``accepted_transfer``) and ``episode_return > min_score`` (``min_score`` = R_m,
        the minimum of the agents' current scores). ``episode_return`` defaults to the sum of ``("next", "reward")``.
        """
        data = _select(episode, "episode", self.keys, one_dim=True)
        _check_one_episode(episode)
        to_global, to_local = self._writer.route(
            data,
            from_global_agent=from_global_agent,
            accepted_transfer=accepted_transfer,
            episode_return=episode_return,
            min_score=min_score,
        )
        if to_global:
            data.set(TO_LOCAL, torch.full(data.batch_size, to_local, device=data.device))
            self.extend(data)
        return to_local

    def add_collector_batch(
        self,
        batch: TensorDictBase,
        *,
        from_global_agent: bool,
        accepted_transfer: bool = False,
        min_score: float = float("-inf"),
        stitcher: EpisodeStitcher | None = None,
    ) -> list[bool]:
        """Store a collector batch episode by episode under the memory rule; returns each finished episode's
        ``to_local``.

        Args:
            batch: a collector batch, ``[T]`` or ``[N, T]``.
            from_global_agent: the episodes are the global agent's (the memory rule's first case).
            accepted_transfer: their agent has received a transfer from the global agent.
            min_score: R_m; an episode goes to local memory when its return (the sum of its rewards) beats it.
            stitcher: an :class:`EpisodeStitcher` kept across the collector's batches: an episode that straddles
                two batches is completed and gated whole (its tail waits in the stitcher; ``stitcher.flush()`` at
                the end returns what is still running, for :meth:`add_transitions`). None: the batch is split by
                :func:`split_episodes`, and an episode still running at its end goes to global memory only.

        Returns:
            Each finished episode's ``to_local``, in order.
        """
        if stitcher is not None:
            if not isinstance(stitcher, EpisodeStitcher):
                raise TypeError(f"stitcher: a chdrl.memory.EpisodeStitcher or None, got {type(stitcher).__name__}")
            return [
                self.add_episode(
                    ep, from_global_agent=from_global_agent, accepted_transfer=accepted_transfer, min_score=min_score
                )
                for ep in stitcher.push(batch)
            ]
        finished, unfinished = split_episodes(batch)
        gates = [
            self.add_episode(
                ep, from_global_agent=from_global_agent, accepted_transfer=accepted_transfer, min_score=min_score
            )
            for ep in finished
        ]
        for tail in unfinished:
            self.add_episode(tail, from_global_agent=from_global_agent, min_score=float("inf"))
        return gates

    def add_transitions(self, td: TensorDictBase) -> None:
        """Plain write to global memory only (SAC warm-up / single-agent SAC). Any batch shape."""
        self.extend(_select(td, "td", self.keys, one_dim=False))

    # ---------------------------------------------------------------- sampling
    def sample(self, batch_size: int | None = None, return_info: bool = False):
        """One batch for one SAC gradient step (Algorithm 3, lines 3-8): never mixed.

        Sets ``self.last_from_local``. Returns a flat TensorDict [B] with exactly the stored keys (plus what
        a transform adds), and with ``return_info`` the sampler's info too.
        """
        if batch_size is None:
            batch_size = self._batch_size
        elif type(batch_size) is not int or batch_size <= 0:
            batch_size = _positive_int("batch_size", batch_size)
        data, info = plain_sample(self, batch_size, return_info=True)
        from_local = info["from_local"]
        self.n_batches += 1
        self.n_local_batches += from_local
        self.last_from_local = from_local
        return (data, info) if return_info else data

    def sample_global(self, batch_size: int | None = None) -> TensorDictBase:
        """A uniform batch from global memory alone (local off-policy agents, e.g. C3SAC / 3SAC); not counted."""
        batch_size = self._batch_size if batch_size is None else _positive_int("batch_size", batch_size)
        check_batch_fits(batch_size, self.len_global, "global")
        return self._global.sample(batch_size)

    @property
    def local_fraction(self) -> float:
        """Realized fraction of batches drawn from local memory (for logging)."""
        return self.n_local_batches / self.n_batches if self.n_batches else 0.0

    @property
    def local_ready(self) -> bool:
        return self._sampler.local_ready(self._storage)

    # ------------------------------------------------------------------- sizes
    @property
    def len_global(self) -> int:
        return len(self._storage.global_storage)

    @property
    def len_local(self) -> int:
        return len(self._storage.local_storage)

    @property
    def global_buffer(self) -> TransitionBuffer:
        return self._global

    @property
    def local_buffer(self) -> TransitionBuffer:
        return self._local

    def storage_nbytes(self) -> dict[str, int]:
        """Bytes held by the allocated storage tensors (0 for a not-yet-allocated memory)."""
        return {name: _storage_nbytes(member) for name, member in self._storage.members().items()}

    def bytes_per_transition(self) -> float:
        """Global storage bytes / global capacity (the storage is allocated at full capacity)."""
        nbytes = _storage_nbytes(self._storage.global_storage)
        if nbytes == 0:
            raise RuntimeError("global memory is not allocated yet (write data first)")
        return nbytes / self.global_capacity

    # ------------------------------------------------------------- checkpoint
    def _config(self) -> dict[str, Any]:
        return {
            "global_capacity": self.global_capacity,
            "local_capacity": self.local_capacity,
            "p_local": self.p_local,
            "min_local": self.min_local,
            "batch_size": self._batch_size,
            "use_local": self.use_local,
            "share_global": self.share_global,
            "storage": self.storage_type,
            "keys": None if self.keys is None else [list(k) if isinstance(k, tuple) else k for k in self.keys],
        }

    def _counters(self) -> dict[str, Any]:
        return {
            "n_batches": self.n_batches,
            "n_local_batches": self.n_local_batches,
            "last_from_local": self.last_from_local,
        }

    def _check_capacities(self, cfg: dict[str, Any]) -> None:
        for key in ("global_capacity", "local_capacity"):
            if cfg[key] != getattr(self, key):
                raise ValueError(f"state_dict {key} ({cfg[key]}) does not match this memory ({getattr(self, key)})")

    def _restore(self, cfg: dict[str, Any], counters: dict[str, Any]) -> None:
        self.p_local, self.min_local, self._batch_size = cfg["p_local"], cfg["min_local"], cfg["batch_size"]
        self.use_local, self.share_global = cfg["use_local"], cfg["share_global"]
        keys = cfg.get("keys", TRANSITION_KEYS)  # a state without "keys" is of a memory that stored the six
        self._writer.keys = None if keys is None else as_keys(keys)
        self.n_batches = int(counters["n_batches"])
        self.n_local_batches = int(counters["n_local_batches"])
        self.last_from_local = bool(counters["last_from_local"])

    def state_dict(self) -> dict[str, Any]:
        """Storage contents (memmap: a reference to the files, and a mark to restore them to), write cursors, all RNG
        states and counters.

        Like ``nn.Module.state_dict``, in-RAM storage tensors are shared with the live memory (not copied).
        """
        return {"version": _STATE_VERSION, "config": self._config(), "buffer": super().state_dict(), **self._counters()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        version = state_dict.get("version")
        if version != _STATE_VERSION:
            raise ValueError(f"state_dict version {version!r} is not supported")
        cfg = state_dict["config"]
        self._check_capacities(cfg)
        if cfg.get("storage") == "memmap" and self.storage_type != "memmap":
            raise ValueError(
                f"state_dict references memmap files (storage 'memmap'); this memory's storage is {self.storage_type!r}"
            )
        super().load_state_dict(state_dict["buffer"])
        self._restore(cfg, state_dict)

    def dumps(self, path) -> None:
        """TorchRL's ``dumps`` (a full copy of the storage, memmap or not) plus ``local_global.json``."""
        super().dumps(path)
        meta = {"version": _STATE_VERSION, "config": self._config(), **self._counters()}
        (Path(path).absolute() / "local_global.json").write_text(json.dumps(meta))

    def loads(self, path) -> None:
        meta = json.loads((Path(path).absolute() / "local_global.json").read_text())
        self._check_capacities(meta["config"])
        super().loads(path)
        self._restore(meta["config"], meta)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(global={self.len_global}/{self.global_capacity}, "
            f"local={self.len_local}/{self.local_capacity}, p_local={self.p_local}, "
            f"min_local={self.min_local}, batch_size={self._batch_size}, use_local={self.use_local}, "
            f"share_global={self.share_global}, storage={self.storage_type!r}, "
            f"local_fraction={self.local_fraction:.3f})"
        )


def bytes_per_transition(obs_dim: int, act_dim: int) -> float:
    """Measured storage bytes per transition for the six TRANSITION_KEYS (float32 obs/act/reward, bool flags).

    Allocates a tiny memory, writes one dummy transition and divides storage nbytes by capacity.
    """
    from tensordict import TensorDict

    obs_dim = _positive_int("obs_dim", obs_dim)
    act_dim = _positive_int("act_dim", act_dim)
    capacity = 8
    mem = LocalGlobalMemory(
        global_capacity=capacity, local_capacity=1, min_local=0, batch_size=1, seed=0, keys=TRANSITION_KEYS
    )
    mem.add_transitions(
        TensorDict(
            {
                "observation": torch.zeros(1, obs_dim),
                "action": torch.zeros(1, act_dim),
                ("next", "observation"): torch.zeros(1, obs_dim),
                ("next", "reward"): torch.zeros(1, 1),
                ("next", "done"): torch.zeros(1, 1, dtype=torch.bool),
                ("next", "terminated"): torch.zeros(1, 1, dtype=torch.bool),
            },
            batch_size=[1],
        )
    )
    return mem.bytes_per_transition()
