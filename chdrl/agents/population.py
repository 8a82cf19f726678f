"""The base of population agents (CEM, CMA-ES) over mu_phi's flat parameters.

Paper: distinctive update, Algorithm 3 lines 16-17: each member plays one deterministic episode (its
fitness; its steps counted), and when the whole generation is scored the search distribution is updated
and a new generation drawn, inside ``explore``. A transfer replaces one member (``set_mean_policy(params,
member)``), which is then (re-)evaluated before the update. A subclass keeps ``fitness`` (None: not yet
evaluated), a ``_worker`` module and its ``policy``, and implements ``_member_vector`` and ``_end_generation``.
"""

from __future__ import annotations

import math
from typing import Iterator

import torch

from chdrl.agents.base import AgentKind, EnvAgent, Experience, episode_return
from chdrl.evaluation import MAX_ROLLOUT
from chdrl.nets import load_vector
from chdrl.safety import NonFiniteError


class PopulationAgent(EnvAgent):
    kind = AgentKind.POPULATION
    fitness: list[float | None]
    eval_workers = 1  # > 1: member episodes in parallel on Ray workers (chdrl/agents/parallel_episodes.py)
    _parallel = None

    def _member_vector(self, i: int) -> torch.Tensor:
        """Member ``i``'s flat parameters (float32, mu_phi's order)."""
        raise NotImplementedError

    def _end_generation(self) -> dict[str, float]:
        """Update the distribution from the scored generation, draw the next one; returns what to log."""
        raise NotImplementedError

    def _next_member(self) -> int | None:
        return next((i for i, f in enumerate(self.fitness) if f is None), None)

    def _play(self, i: int):
        """Member ``i``'s deterministic episode on the training env (its steps are counted)."""
        if self.eval_workers > 1:
            if self._parallel is None:
                from chdrl.agents.parallel_episodes import ParallelEpisodes

                self._parallel = ParallelEpisodes(self, self.eval_workers)
            return self._parallel.episode(i)
        load_vector(self._member_vector(i), self._worker)
        return self.env.rollout(MAX_ROLLOUT, self.policy, break_when_any_done=True, auto_reset=True)

    @torch.no_grad()
    def explore(self, n_steps: int) -> Iterator[Experience]:
        """One deterministic episode per member until >= n_steps (whole episodes)."""
        made = 0
        while made < n_steps:
            i = self._next_member()
            episode = self._play(i)
            self.fitness[i] = episode_return(episode)
            if not math.isfinite(self.fitness[i]):
                raise NonFiniteError(self.name, f"return of population member {i}")
            steps = episode.shape[0]
            made += steps
            self.env_steps += steps
            info = self._end_generation() if self._next_member() is None else {}
            yield Experience(steps, [episode], info)
