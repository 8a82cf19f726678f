"""Cooperative exploration schedule (Algorithm 1 lines 2-9) as a TorchRL-collector-shaped iterable.

The :class:`~torchrl.trainers.Trainer` iterates it like a collector. It yields each chunk of env steps
made by whichever agent explores now: first the global agent alone for T_g steps (line 2), then every
iteration each agent in ``order`` for T steps (lines 3-9). ``current`` tells the hooks who made the
chunk and which episodes it finished; ``iteration_done`` is set on the last chunk of an iteration.
The summed step budget is met exactly by agents that step one frame at a time (SAC); an agent that
explores in whole units (a PPO rollout, a CEM episode) completes its unit, so a run may end up to one
unit past the budget.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

from tensordict import TensorDict

from chdrl.agents import Experience
from chdrl.loop.pool import Pool


@dataclass
class Chunk:
    agent: str
    phase: str  # "warmup" | "iteration"
    experience: Experience
    last_of_turn: bool


class CooperativeCollector:
    init_random_frames = 0  # each agent handles its own random phase; the Trainer must not skip updates

    def __init__(self, pool: Pool, warmup_steps: int, iteration_steps: int, total_steps: int):
        self.pool, self.warmup_steps, self.iteration_steps, self.total_steps = pool, warmup_steps, iteration_steps, total_steps
        self.current: Chunk | None = None
        self.iteration_done = False
        self.warmup_done = warmup_steps == 0

    def _turn(self, name: str, n_steps: int, phase: str) -> Iterator[TensorDict]:
        n_steps = min(n_steps, self.total_steps - self.pool.summed_steps)
        if n_steps <= 0:
            return
        made = 0
        for exp in self.pool.agents[name].explore(n_steps):
            made += exp.steps
            self.pool.summed_steps += exp.steps
            self.current = Chunk(name, phase, exp, last_of_turn=made >= n_steps)
            # the Trainer counts frames by numel(); the transitions themselves travel in ``current``
            yield TensorDict(batch_size=[exp.steps])

    def __iter__(self) -> Iterator[TensorDict]:
        pool = self.pool
        while not self.warmup_done and pool.summed_steps < self.total_steps:  # line 2: TRAIN(G_s, T_g)
            left = self.warmup_steps - pool.summed_steps
            for td in self._turn(pool.global_name, min(left, self.iteration_steps), "warmup"):
                self.warmup_done = pool.summed_steps >= self.warmup_steps
                yield td
        while pool.summed_steps < self.total_steps:  # lines 3-9: each agent explores T steps
            for k, name in enumerate(pool.order):
                for td in self._turn(name, self.iteration_steps, "iteration"):
                    self.iteration_done = k == len(pool.order) - 1 and self.current.last_of_turn
                    yield td
                    self.iteration_done = False
            pool.iteration += 1

    def shutdown(self) -> None:  # the Trainer calls it at the end of train()
        pass
