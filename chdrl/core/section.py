"""The base of every config section (recipe, agent, memory): strict keys, typed values (pydantic).

A check across the keys of one section is a pydantic ``model_validator`` that raises :class:`KeyProblem`, so
that the recipe's error names the key at fault (``recipe key 'agents.sac.q_batch': ...``), not the section.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class KeyProblem(ValueError):
    """A cross-key check failed: ``key`` (of the section) is the one to name; the message says how to fix it."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key
