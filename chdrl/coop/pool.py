"""The pool of agents of a run: who is global, their current scores, the summed step count, the iteration.

It owns that state: the schedule counts steps and iterations into it (:meth:`Pool.count_steps`,
:meth:`Pool.end_iteration`), the scoring records scores (:meth:`Pool.record_score`), and everything else reads
it. Shared by the loop (:mod:`chdrl.coop`) and the policy transfer (:mod:`chdrl.coop.transfer`), so it lives
above both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # (no agent stack to import a pool's type)
    from chdrl.agents import Agent


@dataclass
class Pool:
    """The agents of a run and the state they share.

    Args:
        agents: the agents, by name.
        global_name: the global agent's name (None: a transfer hook's pool without one).
        order: the agents' order of turns in an iteration.
        scores: each agent's latest score.
        summed_steps: env steps of all agents, warm-up included, evaluation excluded.
        iteration: the iterations finished.
    """

    agents: dict[str, Agent]
    global_name: str
    order: list[str]
    scores: dict[str, float] = field(default_factory=dict)
    summed_steps: int = 0  # env steps of all agents, warm-up included, evaluation excluded
    iteration: int = 0

    @property
    def global_agent(self) -> Agent:
        return self.agents[self.global_name]

    @property
    def min_score(self) -> float:
        """R_m = min(S_s, S_p, S_c) of Algorithm 2 (before any score exists: -inf)."""
        return min(self.scores.values()) if self.scores else -math.inf

    def count_steps(self, steps: int) -> None:
        """Env steps an agent made (the schedule, as each chunk comes in)."""
        self.summed_steps += steps

    def end_iteration(self) -> None:
        """Every agent of the order explored its turn (the schedule)."""
        self.iteration += 1

    def record_score(self, name: str, score: float) -> None:
        """``name``'s latest score (the scoring, line 10 of Algorithm 1)."""
        self.scores[name] = score

    def is_global(self, name: str) -> bool:
        return name == self.global_name

    def close(self) -> None:
        for agent in self.agents.values():
            agent.close()
