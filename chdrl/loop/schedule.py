"""Cooperative exploration schedule (Algorithm 1 lines 2-9) as a TorchRL-collector-shaped iterable.

The :class:`~torchrl.trainers.Trainer` iterates it like a collector. It yields each chunk of env steps
made by whichever agent explores now: first the global agent alone for T_g steps (line 2, in turns of
at most T steps), then every iteration each agent in ``order`` for T steps (lines 3-9). ``current``
tells the hooks who made the chunk and which episodes it finished; ``iteration_done`` is set on the
last chunk of an iteration. The position (``warmup_done``, ``k``, ``pool.iteration``) already names
the next turn while the hooks of a turn's last chunk run, so a checkpoint taken there resumes exactly.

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
        self.k = 0  # index in pool.order of the next agent to explore

    def _next_turn(self) -> tuple[str, int, str]:
        if not self.warmup_done:  # line 2: TRAIN(G_s, T_g)
            return self.pool.global_name, min(self.warmup_steps - self.pool.summed_steps, self.iteration_steps), "warmup"
        return self.pool.order[self.k], self.iteration_steps, "iteration"  # line 4: TRAIN(a, M_l, M_g, T)

    def _advance(self, phase: str) -> bool:
        """Move the position past the turn just finished; True when it ended an iteration."""
        if phase == "warmup":
            self.warmup_done = self.pool.summed_steps >= self.warmup_steps
            return False
        self.k += 1
        if self.k == len(self.pool.order):
            self.k = 0
            self.pool.iteration += 1
            return True
        return False

    def __iter__(self) -> Iterator[TensorDict]:
        pool = self.pool
        while pool.summed_steps < self.total_steps:
            name, n_steps, phase = self._next_turn()
            n_steps = min(n_steps, self.total_steps - pool.summed_steps)
            made = 0
            for exp in pool.agents[name].explore(n_steps):
                made += exp.steps
                pool.summed_steps += exp.steps
                last = made >= n_steps
                self.current = Chunk(name, phase, exp, last_of_turn=last)
                self.iteration_done = self._advance(phase) if last else False
                # the Trainer counts frames by numel(); the transitions themselves travel in ``current``
                yield TensorDict(batch_size=[exp.steps])
            self.iteration_done = False

    def state_dict(self) -> dict:
        return {"warmup_done": self.warmup_done, "k": self.k}

    def load_state_dict(self, state: dict) -> None:
        self.warmup_done, self.k = state["warmup_done"], state["k"]

    def shutdown(self) -> None:  # the Trainer calls it at the end of train()
        pass
