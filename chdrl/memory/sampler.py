"""The LGM sampler: paper Algorithm 3 lines 3-8 (o ~ Bernoulli(p); o=1 -> whole batch from local, else global)."""

from __future__ import annotations

from typing import Any

import torch
from torchrl.data.replay_buffers.samplers import Sampler

from chdrl.core.compat import uniform_indices

__all__ = ["BernoulliSampler", "check_batch_fits"]


def check_batch_fits(batch_size: int, stored: int, name: str) -> None:
    if batch_size > stored:
        raise ValueError(f"batch_size ({batch_size}) is larger than the {stored} transitions stored in {name} memory")


class BernoulliSampler(Sampler):
    """Paper Algorithm 3 lines 3-8: per batch, the WHOLE batch from local with probability ``p_local``, else global.

    Works on a :class:`~chdrl.memory.storage.LocalGlobalStorage`. Local is drawn from only once it holds
    ``max(min_local, 1)`` transitions (and ``use_local``); before that every batch is global and no Bernoulli
    number is drawn. ``o`` comes from the buffer's generator (``self._rng``), the indices from the chosen
    member storage's own generator (``chdrl.core.compat.uniform_indices``, uniform with replacement). The index is a
    ``(from_local, indices)`` pair; ``info["from_local"]`` says which memory the batch came from.
    """

    def __init__(self, p_local: float, min_local: int, use_local: bool = True):
        self.p_local, self.min_local, self.use_local = p_local, min_local, use_local

    def local_ready(self, storage) -> bool:
        return self.use_local and len(storage.local_storage) >= max(self.min_local, 1)

    def sample(self, storage, batch_size: int) -> tuple[tuple[bool, torch.Tensor], dict[str, Any]]:
        from_local = self.local_ready(storage) and torch.rand((), generator=self._rng).item() < self.p_local
        member = storage.local_storage if from_local else storage.global_storage
        check_batch_fits(batch_size, len(member), "local" if from_local else "global")
        return (from_local, uniform_indices(member, batch_size)), {"from_local": from_local}

    # Stateless, like TorchRL's RandomSampler: its settings are the memory's config, its generator the buffer's.
    def _empty(self) -> None:
        pass

    def dumps(self, path) -> None:
        pass

    def loads(self, path) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        pass

    def __repr__(self) -> str:
        return f"{type(self).__name__}(p_local={self.p_local}, min_local={self.min_local}, use_local={self.use_local})"
