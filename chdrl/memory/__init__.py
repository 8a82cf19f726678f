"""Replay memories for CHDRL (Local-Global Memory Relay)."""

from chdrl.memory.local_global import TRANSITION_KEYS, LocalGlobalMemory, bytes_per_transition

__all__ = ["TRANSITION_KEYS", "LocalGlobalMemory", "bytes_per_transition"]
