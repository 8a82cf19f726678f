"""Cooperative exploration schedule (Algorithm 1 lines 2-9): who explores next, for how many steps.

The loop (:mod:`chdrl.coop.loop`) asks :meth:`Schedule.next_turn` for the next turn: first the global agent
alone for T_g steps (line 2, in turns of at most T steps), then every iteration each agent in ``order`` for T
steps (lines 3-9). :meth:`Schedule.turn` runs it and yields each chunk of env steps the agent makes as a
:class:`Chunk`: who made it, its finished episodes, and where it stands in the schedule (last of a turn, of the
warm-up, of an iteration, of the budget). The position (``warmup_done``, ``k``, ``pool.iteration``) already
names the next turn while the loop works on a turn's last chunk, so a checkpoint taken there resumes exactly.

``turns: reference`` gives the turn lengths of the authors' code (its ``engines.py``): the iteration's
first agent (the population agent) aims at a target that starts at T, runs whole generations, and once
a turn made more than T the next target is ``min(turn_cap, steps made)``; the iteration's other turns
last as many steps as that first turn made. The warm-up's turns last ``warmup_turn_steps`` (default T).

The summed step budget is met exactly by agents that step one frame at a time (SAC); an agent that
explores in whole units (a PPO rollout, a CEM episode; with ``turns: reference``, a CEM generation)
completes its unit, so a run may end up to one unit past the budget. The budget ends the run only at the
end of a turn (``budget_done`` is set on a turn's last chunk): every agent, a worker's included, stands at
the end of its turn when the run's last scoring asks it for its score.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from chdrl.agents import Experience
from chdrl.coop.pool import Pool


@dataclass
class Chunk:
    agent: str  # the agent that made these env steps
    phase: str  # "warmup" | "iteration"
    experience: Experience  # its steps, finished episodes, partial episode, own-update info
    last_of_turn: bool  # the agent's turn of T (or the warm-up's) env steps ends with this chunk
    warmup_done: bool = False  # T_g is reached (set from the warm-up's last chunk on)
    iteration_done: bool = False  # every agent explored its T steps: the iteration is to be scored (line 10)
    budget_done: bool = False  # the run's summed step budget is reached, at the end of this turn


class Schedule:
    """Algorithm 1's turns: the warm-up's, then each agent of ``pool.order`` in turn, until the summed budget.

    Args:
        pool: the run's pool (its order, global agent, summed steps and iteration).
        warmup_steps: T_g, the global agent's warm-up alone.
        iteration_steps: T, each agent's turn of an iteration.
        total_steps: the run's summed step budget.
        turns: ``"fixed"`` (every turn T) or ``"reference"`` (the authors' turn lengths).
        turn_cap: ``turns: reference``'s cap on the first agent's target.
        warmup_turn_steps: the warm-up's turns (default T).
    """

    def __init__(
        self,
        pool: Pool,
        warmup_steps: int,
        iteration_steps: int,
        total_steps: int,
        turns: str = "fixed",
        turn_cap: int = 10_000,
        warmup_turn_steps: int | None = None,
    ):
        self.pool, self.warmup_steps, self.iteration_steps, self.total_steps = (
            pool,
            warmup_steps,
            iteration_steps,
            total_steps,
        )
        self.turns, self.turn_cap = turns, turn_cap
        self.warmup_turn_steps = warmup_turn_steps or iteration_steps
        self.warmup_done = warmup_steps == 0
        self.k = 0  # index in pool.order of the next agent to explore
        self.target = iteration_steps  # turns: reference - the first agent's aim for its next turn
        self.lead_made = iteration_steps  # turns: reference - the steps this iteration's first turn made

    def budget_met(self) -> bool:
        """The summed step budget is reached (checked between turns: a turn runs to its end)."""
        return self.pool.summed_steps >= self.total_steps

    def next_turn(self) -> tuple[str, int, str]:
        """``(agent, steps, phase)`` of the next turn, its steps cut to the budget left."""
        name, n_steps, phase = self._next_turn()
        return name, min(n_steps, self.total_steps - self.pool.summed_steps), phase

    def _next_turn(self) -> tuple[str, int, str]:
        if not self.warmup_done:  # line 2: TRAIN(G_s, T_g)
            return (
                self.pool.global_name,
                min(self.warmup_steps - self.pool.summed_steps, self.warmup_turn_steps),
                "warmup",
            )
        name = self.pool.order[self.k]  # line 4: TRAIN(a, M_l, M_g, T)
        if self.turns == "fixed":
            return name, self.iteration_steps, "iteration"
        return name, self.target if self.k == 0 else self.lead_made, "iteration"

    def _turn_made(self, phase: str, made: int) -> None:
        """turns: reference - the first turn of an iteration sets the others' length and the next target."""
        if self.turns == "reference" and phase == "iteration" and self.k == 0:
            self.lead_made = made
            if made > self.iteration_steps:
                self.target = min(self.turn_cap, made)

    def _advance(self, phase: str) -> bool:
        """Move the position past the turn just finished; True when it ended an iteration."""
        if phase == "warmup":
            self.warmup_done = self.pool.summed_steps >= self.warmup_steps
            return False
        self.k += 1
        if self.k == len(self.pool.order):
            self.k = 0
            self.pool.end_iteration()
            return True
        return False

    def turn(self, name: str, n_steps: int, phase: str) -> Iterator[Chunk]:
        """Agent ``name`` explores its turn of ``n_steps`` (Algorithm 2's TRAIN(a, T)); each chunk of env steps it
        makes, counted into the summed steps, with its place in the schedule."""
        pool = self.pool
        made = 0
        for exp in pool.agents[name].explore(n_steps):
            made += exp.steps
            pool.count_steps(exp.steps)
            last = exp.last if exp.last is not None else made >= n_steps
            if last:
                self._turn_made(phase, made)
            iteration_done = self._advance(phase) if last else False
            yield Chunk(
                name,
                phase,
                exp,
                last_of_turn=last,
                warmup_done=self.warmup_done,
                iteration_done=iteration_done,
                budget_done=last and pool.summed_steps >= self.total_steps,
            )

    def state_dict(self) -> dict:
        return {"warmup_done": self.warmup_done, "k": self.k, "target": self.target, "lead_made": self.lead_made}

    def load_state_dict(self, state: dict) -> None:
        self.warmup_done, self.k = state["warmup_done"], state["k"]
        self.target = state.get("target", self.iteration_steps)  # (fixed-turn checkpoints hold neither)
        self.lead_made = state.get("lead_made", self.iteration_steps)
