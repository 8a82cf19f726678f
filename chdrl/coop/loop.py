"""Algorithm 1 of the paper (the CHDRL loop), top to bottom: :meth:`CooperativeLoop.run`.

Cooperative Heterogeneous Deep Reinforcement Learning (Zheng et al., NeurIPS 2020, arXiv:2011.00791). The
global agent explores the warm-up T_g alone; then, every iteration, each agent of the pool explores its turn
of T steps. Every chunk of env steps an agent makes goes through the paper's three mechanisms in this order:

* the local-global memory (LGM): its finished episodes go to global memory, and to local memory when the
  gating rule holds (Algorithm 2 lines 9-13);
* the distinctive update (DU): local off-policy agents learn by their own rule (Algorithm 3), and the global
  agent makes the gradient steps owed for the chunk, each on one Bernoulli-chosen memory batch (Algorithm 1
  line 6, Algorithm 3 lines 3-9);
* cooperative exploration (CE): when an iteration ends every agent is scored (line 10) and the hierarchical
  policy transfer acts on those scores past the gap f (lines 11-19); before each turn it re-injects what a
  population member received (``coop.reinject``).

A checkpoint closes a turn. Each part is an object with its own state (:mod:`chdrl.coop.hooks`,
:mod:`chdrl.coop.transfer`, :mod:`chdrl.coop.schedule`), built from a recipe by :class:`chdrl.coop.run.Run`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from chdrl.coop.hooks import CheckpointHook, DistinctiveUpdateHook, GlobalReplayHook, MemoryRelayHook, ScoreHook
from chdrl.coop.schedule import Chunk, Schedule
from chdrl.coop.transfer import PolicyTransferHook


@dataclass
class CooperativeLoop:
    """The parts of Algorithm 1, called in the algorithm's order by :meth:`run`.

    Args:
        schedule: who explores next and for how long (lines 2-9).
        relay: the memory rule (LGM, Algorithm 2 lines 9-13).
        distinctive: local off-policy agents' own updates (DU).
        replay: the global agent's owed updates on memory batches (line 6; DU, LGM).
        scores: the scoring when an iteration ends (line 10).
        transfer: the hierarchical policy transfer (CE, lines 11-19), or None (no transfer).
        checkpoints: a checkpoint at the end of a turn.
        extra: callables of one's own, each called with every chunk after the parts above (``Run.add_hook``).
    """

    schedule: Schedule
    relay: MemoryRelayHook
    distinctive: DistinctiveUpdateHook
    replay: GlobalReplayHook
    scores: ScoreHook
    transfer: PolicyTransferHook | None
    checkpoints: CheckpointHook
    extra: list[Callable[[Chunk], None]] = field(default_factory=list)

    def run(self) -> None:
        """Explore, learn, score and transfer until the summed step budget, turn by turn."""
        while not self.schedule.budget_met():  # the budget is checked between turns: a turn runs to its end
            # line 2: the global agent alone for T_g (the warm-up); lines 3-4: each agent of the order, T steps
            name, steps, phase = self.schedule.next_turn()
            if self.transfer is not None:
                self.transfer.before_turn(name)  # CE, coop.reinject: a member's received policy written again
            for chunk in self.schedule.turn(name, steps, phase):  # line 4: TRAIN(a, M_l, M_g, T), chunk by chunk
                self.step(chunk)

    def step(self, chunk: Chunk) -> None:
        """One chunk of an agent's turn through the mechanisms, in the algorithm's order."""
        self.relay(chunk)  # LGM, Algorithm 2 lines 9-13: episodes to M_g, and to M_l when the gating rule holds
        self.distinctive(chunk)  # DU, Algorithm 3: local off-policy agents (C3SAC, 3SAC) take their own updates
        self.replay(chunk)  # line 6: the global agent's updates owed for the chunk, one memory batch each
        scores = self.scores(chunk)  # line 10: every agent scored when an iteration ends (S_s, S_p, S_c)
        if scores is not None and self.transfer is not None:
            self.transfer.step(scores)  # CE, lines 11-19: the hierarchical policy transfer, past the gap f
        self.checkpoints(chunk)  # at the end of a turn, once everything of the chunk is logged and transferred
        for hook in self.extra:
            hook(chunk)
