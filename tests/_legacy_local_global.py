"""Frozen copy of chdrl/memory/local_global.py at commit 0bc20eb (two TensorDictReplayBuffers, the Bernoulli
choice in ``sample``): the bitwise reference of tests/test_memory_parity.py. Do not edit.

Local-Global Memory Relay (LGM) for the CHDRL global off-policy agent.

Writes: paper Algorithm 2, lines 9-13 (every episode -> global; qualified episodes -> local).
Sampling: paper Algorithm 3, lines 3-8 (o ~ Bernoulli(p); o=1 -> whole batch from local, else global).
REFERENCE_NOTES memory rule: local stores an episode only if it comes from the global agent (or a local
agent that accepted a transfer) AND its return R > R_m = min of the agents' current scores.

Both memories are plain TorchRL ``TensorDictReplayBuffer`` s over ``LazyTensorStorage`` with a FIFO
``RoundRobinWriter``; the Bernoulli buffer choice is made here (see ``LocalGlobalMemory.sample``).
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, RoundRobinWriter, TensorDictReplayBuffer

__all__ = ["TRANSITION_KEYS", "LocalGlobalMemory", "bytes_per_transition"]

TRANSITION_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "done"),
    ("next", "terminated"),
)

_STATE_VERSION = 1


def _check_int(name: str, value: Any, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return value


def _key_name(key) -> str:
    return repr(key) if isinstance(key, tuple) else f"'{key}'"


def _select(td: TensorDictBase, name: str, *, one_dim: bool) -> TensorDictBase:
    """Validate ``td`` and return a flat view holding only ``TRANSITION_KEYS``."""
    if not isinstance(td, TensorDictBase):
        raise TypeError(f"{name} must be a TensorDict, got {type(td).__name__}")
    if one_dim and td.batch_dims != 1:
        raise ValueError(
            f"{name} must be 1-D (batch_size [T]), got batch_size {list(td.batch_size)}"
        )
    if td.batch_dims < 1:
        raise ValueError(f"{name} must have at least one batch dimension, got batch_size []")
    for key in TRANSITION_KEYS:
        if td.get(key, None) is None:
            raise ValueError(f"{name} is missing required key {_key_name(key)}")
    if td.batch_size.numel() == 0:
        raise ValueError(f"{name} is empty (batch_size {list(td.batch_size)})")
    out = td.select(*TRANSITION_KEYS)
    if out.batch_dims != 1:
        out = out.reshape(-1)
    return out


def _make_buffer(capacity: int, device, seed: int) -> TensorDictReplayBuffer:
    # RoundRobinWriter (not the TensorDict default writer): the TensorDict writer would also store an
    # int64 "index" entry per transition; we keep only the six TRANSITION_KEYS.
    generator = torch.Generator(device=device)
    generator.manual_seed(seed)
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(capacity, device=device),
        writer=RoundRobinWriter(),
        generator=generator,  # seeds the buffer's index sampling (storage._rand_given_ndim)
    )


def _storage_nbytes(rb: TensorDictReplayBuffer) -> int:
    storage = rb.storage
    if not storage.initialized:
        return 0
    return int(sum(t.nbytes for t in storage._storage.values(True, True)))


class LocalGlobalMemory:
    """Paper mechanism LGM: Algorithm 2 lines 9-13 (writes), Algorithm 3 lines 3-8 (Bernoulli sampling).

    Args:
        global_capacity: FIFO capacity of the global memory (all episodes of all agents).
        local_capacity: FIFO capacity of the local memory (qualified episodes only).
        p_local: probability ``p`` that a whole batch is drawn from local memory.
        min_local: local memory is sampled only once it holds at least this many transitions
            (and at least one).
        batch_size: default batch size of :meth:`sample`.
        use_local: ``False`` is ablation CSPC-LM (uniform replay from global only; nothing stored locally).
        share_global: ``False`` is ablation CSPC-GM (episodes of local agents are dropped entirely).
        seed: seeds the Bernoulli draw and both buffers' index sampling (``None``: non-deterministic).
        device: storage device.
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
    ):
        self.global_capacity = _check_int("global_capacity", global_capacity, minimum=1)
        self.local_capacity = _check_int("local_capacity", local_capacity, minimum=1)
        try:
            p = float(p_local)
        except (TypeError, ValueError):
            raise ValueError(f"p_local must be a float in [0, 1], got {p_local!r}") from None
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"p_local must be in [0, 1], got {p_local!r}")
        self.p_local = p
        self.min_local = _check_int("min_local", min_local, minimum=0)
        if self.min_local > self.local_capacity:
            raise ValueError(
                f"min_local ({self.min_local}) must be <= local_capacity ({self.local_capacity})"
            )
        self.batch_size = _check_int("batch_size", batch_size, minimum=1)
        self.use_local = bool(use_local)
        self.share_global = bool(share_global)
        self.device = torch.device(device)
        self.seed = seed

        if seed is None:
            seed = torch.Generator().seed()
        seeds = torch.randint(
            2**62, (3,), generator=torch.Generator().manual_seed(int(seed))
        ).tolist()
        self._rng = torch.Generator().manual_seed(seeds[0])  # Bernoulli draw o ~ B(p)
        self._global = _make_buffer(self.global_capacity, self.device, seeds[1])
        self._local = _make_buffer(self.local_capacity, self.device, seeds[2])

        self.n_batches = 0
        self.n_local_batches = 0
        self.last_from_local = False
        self._refresh_lengths()

    # ------------------------------------------------------------------ writes
    def _refresh_lengths(self) -> None:
        self._len_global = len(self._global.storage)
        self._len_local = len(self._local.storage)
        self._local_ready = self.use_local and self._len_local >= max(self.min_local, 1)

    @staticmethod
    def _write(rb: TensorDictReplayBuffer, data: TensorDictBase, capacity: int) -> None:
        if data.shape[0] > capacity:  # FIFO: only the newest `capacity` transitions survive
            data = data[-capacity:]
        rb.extend(data)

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

        Global: always, except with ``share_global=False`` where local-agent episodes are dropped.
        Local: when ``use_local`` and (``from_global_agent`` or ``accepted_transfer``) and
        ``episode_return > min_score`` (``min_score`` = R_m, the minimum of the agents' current scores).
        ``episode_return`` defaults to the sum of ``("next", "reward")``.
        """
        data = _select(episode, "episode", one_dim=True)
        if not self.share_global and not from_global_agent:
            return False
        if episode_return is None:
            episode_return = float(data.get(("next", "reward")).sum().item())
        to_local = (
            self.use_local
            and (bool(from_global_agent) or bool(accepted_transfer))
            and float(episode_return) > float(min_score)
        )
        self._write(self._global, data, self.global_capacity)
        if to_local:
            # fresh selection: extend() writes an "index" entry into the td it is given
            self._write(self._local, episode.select(*TRANSITION_KEYS), self.local_capacity)
        self._refresh_lengths()
        return to_local

    def add_transitions(self, td: TensorDictBase) -> None:
        """Plain write to global memory only (SAC warm-up / single-agent SAC). Any batch shape."""
        data = _select(td, "td", one_dim=False)
        self._write(self._global, data, self.global_capacity)
        self._refresh_lengths()

    # ---------------------------------------------------------------- sampling
    def sample(self, batch_size: int | None = None) -> TensorDictBase:
        """One batch for one SAC gradient step (Algorithm 3, lines 3-8): never mixed.

        Sets ``self.last_from_local``. Returns a flat TensorDict [B] with exactly ``TRANSITION_KEYS``.
        """
        if batch_size is None:
            batch_size = self.batch_size
        elif type(batch_size) is not int or batch_size <= 0:
            batch_size = _check_int("batch_size", batch_size, minimum=1)
        # torchrl 0.14 gap: ReplayBufferEnsemble splits a batch over num_buffer_sampled members
        # (default = all), returns [k, B/k] samples carrying ("index", "buffer_ids"), has no
        # min_local readiness rule (a fixed p raises on an empty member) and costs ~3x a plain
        # sample. So the Bernoulli choice is made here, over the two TorchRL buffers.
        from_local = self._local_ready and (
            torch.rand((), generator=self._rng).item() < self.p_local
        )
        if from_local:
            rb, n, name = self._local, self._len_local, "local"
        else:
            rb, n, name = self._global, self._len_global, "global"
        td = self._draw(rb, n, name, batch_size)
        self.n_batches += 1
        if from_local:
            self.n_local_batches += 1
        self.last_from_local = from_local
        return td

    def sample_global(self, batch_size: int | None = None) -> TensorDictBase:
        """A uniform batch from global memory alone (local off-policy agents, e.g. C3SAC / 3SAC); not counted."""
        batch_size = self.batch_size if batch_size is None else _check_int("batch_size", batch_size, minimum=1)
        return self._draw(self._global, self._len_global, "global", batch_size)

    @staticmethod
    def _draw(rb, n: int, name: str, batch_size: int) -> TensorDictBase:
        if batch_size > n:
            raise ValueError(
                f"batch_size ({batch_size}) is larger than the {n} transitions stored in {name} memory"
            )
        td = rb.sample(batch_size)
        td.pop("index", None)  # sampler metadata added by TensorDictReplayBuffer.sample
        return td

    @property
    def local_fraction(self) -> float:
        """Realized fraction of batches drawn from local memory (for logging)."""
        return self.n_local_batches / self.n_batches if self.n_batches else 0.0

    @property
    def local_ready(self) -> bool:
        return self._local_ready

    # ------------------------------------------------------------------- sizes
    def __len__(self) -> int:
        return self._len_global

    @property
    def len_global(self) -> int:
        return self._len_global

    @property
    def len_local(self) -> int:
        return self._len_local

    @property
    def global_buffer(self) -> TensorDictReplayBuffer:
        return self._global

    @property
    def local_buffer(self) -> TensorDictReplayBuffer:
        return self._local

    def storage_nbytes(self) -> dict[str, int]:
        """Bytes held by the allocated storage tensors (0 for a not-yet-allocated memory)."""
        return {"global": _storage_nbytes(self._global), "local": _storage_nbytes(self._local)}

    def bytes_per_transition(self) -> float:
        """Global storage bytes / global capacity (the storage is allocated at full capacity)."""
        nbytes = _storage_nbytes(self._global)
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
            "batch_size": self.batch_size,
            "use_local": self.use_local,
            "share_global": self.share_global,
        }

    def state_dict(self) -> dict[str, Any]:
        """Storage contents, write cursors, all RNG states and counters.

        Like ``nn.Module.state_dict``, storage tensors are shared with the live memory (not copied).
        """
        return {
            "version": _STATE_VERSION,
            "config": self._config(),
            "global": self._global.state_dict(),
            "local": self._local.state_dict(),
            "rng": self._rng.get_state(),
            "n_batches": self.n_batches,
            "n_local_batches": self.n_local_batches,
            "last_from_local": self.last_from_local,
        }

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        if state_dict.get("version") != _STATE_VERSION:
            raise ValueError(f"state_dict version {state_dict.get('version')!r} is not supported")
        cfg = state_dict["config"]
        for key in ("global_capacity", "local_capacity"):
            if cfg[key] != getattr(self, key):
                raise ValueError(
                    f"state_dict {key} ({cfg[key]}) does not match this memory ({getattr(self, key)})"
                )
        for key in ("p_local", "min_local", "batch_size", "use_local", "share_global"):
            setattr(self, key, cfg[key])
        self._global.load_state_dict(state_dict["global"])
        self._local.load_state_dict(state_dict["local"])
        self._rng.set_state(state_dict["rng"])
        self.n_batches = int(state_dict["n_batches"])
        self.n_local_batches = int(state_dict["n_local_batches"])
        self.last_from_local = bool(state_dict["last_from_local"])
        self._refresh_lengths()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(global={self._len_global}/{self.global_capacity}, "
            f"local={self._len_local}/{self.local_capacity}, p_local={self.p_local}, "
            f"min_local={self.min_local}, batch_size={self.batch_size}, use_local={self.use_local}, "
            f"share_global={self.share_global}, local_fraction={self.local_fraction:.3f})"
        )


def bytes_per_transition(obs_dim: int, act_dim: int) -> float:
    """Measured storage bytes per transition for the six TRANSITION_KEYS (float32 obs/act/reward, bool flags).

    Allocates a tiny memory, writes one dummy transition and divides storage nbytes by capacity.
    """
    from tensordict import TensorDict

    obs_dim = _check_int("obs_dim", obs_dim, minimum=1)
    act_dim = _check_int("act_dim", act_dim, minimum=1)
    capacity = 8
    mem = LocalGlobalMemory(global_capacity=capacity, local_capacity=1, min_local=0, batch_size=1, seed=0)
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

