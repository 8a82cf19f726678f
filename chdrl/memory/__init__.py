"""Replay memories for CHDRL (Local-Global Memory Relay, one TorchRL replay buffer)."""

from chdrl.core.episodes import EpisodeStitcher, split_episodes
from chdrl.memory.local_global import (
    TO_LOCAL,
    TRANSITION_KEYS,
    LocalGlobalMemory,
    MemoryArgs,
    TransitionBuffer,
    bytes_per_transition,
)
from chdrl.memory.sampler import BernoulliSampler
from chdrl.memory.storage import LocalGlobalStorage, MemmapFilesStorage
from chdrl.memory.writer import LocalGlobalWriter

__all__ = [
    "TO_LOCAL",
    "TRANSITION_KEYS",
    "BernoulliSampler",
    "EpisodeStitcher",
    "LocalGlobalMemory",
    "LocalGlobalStorage",
    "LocalGlobalWriter",
    "MemmapFilesStorage",
    "MemoryArgs",
    "TransitionBuffer",
    "bytes_per_transition",
    "split_episodes",
]
