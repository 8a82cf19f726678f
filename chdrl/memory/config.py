"""The ``memory`` section of a recipe: the local-global memory's settings."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, NonNegativeInt, PositiveInt

from chdrl.core.section import Section


class MemoryConfig(Section):
    """Local-global memory (paper: LGM). ``use_local: false`` is CSPC-LM, ``share_global: false`` CSPC-GM."""

    global_capacity: PositiveInt = 1_000_000  # M_g: the global memory, every episode of every agent (FIFO)
    local_capacity: PositiveInt = 20_000  # M_l: the local memory, the episodes the gating rule admits (FIFO)
    # p: the chance that a batch of the global agent comes from local memory
    p_local: float = Field(0.3, ge=0.0, le=1.0)
    min_local: NonNegativeInt = 10_000  # no batch from local memory before it holds this many transitions
    use_local: bool = True  # false: no local memory (the CSPC-LM ablation)
    share_global: bool = True  # false: the global memory holds the global agent's episodes only (CSPC-GM)
    # reference: nothing goes to local memory during the warm-up T_g (its write threshold is -inf then)
    local_during_warmup: bool = False
    # memmap: both memories in files (LazyMemmapStorage) under the run's memory folder; checkpoints then
    # reference the files instead of holding the transitions (chdrl/memory/local_global.py)
    storage: Literal["memory", "memmap"] = "memory"
