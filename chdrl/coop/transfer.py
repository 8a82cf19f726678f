"""Cooperative exploration (CE): hierarchical policy transfer as a TorchRL trainer hook.

Algorithm 1 lines 11-19: after the scores of an iteration, for every arrow ``src -> dst`` of the
recipe's hierarchy with ``S_src - S_dst > f``, the mean policy mu_phi of ``src`` re-initialises
``dst`` (a population ``dst``: one member, not its mean; an on-policy ``dst`` also takes ``src``'s
V(s) as its critic when ``src`` has one, and fresh optimizer moments). A receiver from the global
agent is marked as having accepted a transfer, which opens the local memory to its episodes.

Re-injection (``coop.reinject``, the reference's behaviour): the authors' code never resets its
"transferred" flags, so after a transfer into a population member every later turn of the population
agent starts by writing the source's newest transferred policy into that member again
(:meth:`PolicyTransferHook.on_turn_start`, run by the schedule before each turn); each such write is an
event of kind ``reinjection``. Off, a member is written once, at the transfer. PPO's optimizer moments
are reset after it receives new weights (a reference-code flaw, fixed). All decisions of an iteration
are taken on the same scores and the policies as they were scored (sources are snapshotted before any
transfer is applied), so PPO -> CEM moves PPO's own scored policy.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from tensordict import TensorDict, TensorDictBase

from chdrl.agents import AgentKind
from chdrl.config.schema import TransferEdge
from chdrl.coop.pool import Pool
from chdrl.coop.trainer_hook import ITERATION_SCORES, TrainerHook


@dataclass
class TransferEvent:
    summed_step: int
    iteration: int
    src: str
    dst: str
    member: int | None
    src_score: float
    dst_score: float
    gap: float
    value_copied: bool
    kind: str = "transfer"


@dataclass
class ReinjectionEvent:
    """A population member written again, at the start of a turn, with the source's newest transferred policy."""

    summed_step: int
    iteration: int
    src: str
    dst: str
    member: int
    transferred_at: int  # the summed step of the transfer that stored this policy
    kind: str = "reinjection"


class PolicyTransferHook(TrainerHook):
    """Runs after the scores of each batch (``post_steps_log``): acts on the batch's :data:`ITERATION_SCORES`."""

    stage = "post_steps_log"

    def __init__(self, pool: Pool, edges: list[TransferEdge], gap: float, on_event=None, on_decision=None,
                 reinject: bool = False):
        self.pool, self.edges, self.gap = pool, list(edges), float(gap)
        self.on_event = on_event  # every TransferEvent and ReinjectionEvent
        self.on_decision = on_decision  # (src, dst, S_src - S_dst, fired, summed step) for every arrow
        self.events: list[TransferEvent] = []
        self.reinject = reinject
        self.reinjections: list[ReinjectionEvent] = []
        self.stored: dict[tuple[str, int], tuple[str, int, TensorDictBase]] = {}  # (dst, member) -> src, step, mu_phi

    def decide(self, scores: dict[str, float]) -> list[TransferEdge]:
        """Arrows whose performance gap exceeds f on these scores (paper: "when to transfer")."""
        return [e for e in self.edges if scores[e.src] - scores[e.dst] > self.gap]

    def step(self, scores: dict[str, float] | None = None) -> list[TransferEvent]:
        scores = dict(self.pool.scores if scores is None else scores)
        chosen = self.decide(scores)
        if self.on_decision is not None:
            for e in self.edges:
                self.on_decision(e.src, e.dst, scores[e.src] - scores[e.dst], e in chosen, self.pool.summed_steps)
        agents = self.pool.agents
        sources = {e.src for e in chosen}
        policies = {s: agents[s].get_mean_policy() for s in sources}
        values = {s: agents[s].value_params() for s in sources if agents[s].has_value}
        values = {s: v for s, v in values.items() if v is not None}
        new = []
        for edge in chosen:
            dst = agents[edge.dst]
            dst.set_mean_policy(policies[edge.src], member=edge.member)
            copy_value = edge.value and edge.src in values and dst.kind is AgentKind.ON_POLICY
            if copy_value:
                dst.set_value(values[edge.src])
            dst.reset_optimizers()
            if self.pool.is_global(edge.src):
                dst.accepted_transfer = True
            if edge.member is not None:
                self.stored[(edge.dst, edge.member)] = (edge.src, self.pool.summed_steps, policies[edge.src])
            event = TransferEvent(self.pool.summed_steps, self.pool.iteration, edge.src, edge.dst, edge.member,
                                  scores[edge.src], scores[edge.dst], scores[edge.src] - scores[edge.dst], copy_value)
            new.append(event)
            self.events.append(event)
            if self.on_event is not None:
                self.on_event(event)
        return new

    def on_turn_start(self, name: str) -> list[ReinjectionEvent]:
        """``coop.reinject``: before a turn of ``name``, write each member it received into the newest stored
        policy of that member's source again (where a new generation drew the member anew since)."""
        if not self.reinject:
            return []
        new = []
        for (dst, member), (src, at, params) in sorted(self.stored.items()):
            if dst == name and self.pool.agents[dst].reinject_member(params, member):
                event = ReinjectionEvent(self.pool.summed_steps, self.pool.iteration, src, dst, member, at)
                new.append(event)
                self.reinjections.append(event)
                if self.on_event is not None:
                    self.on_event(event)
        return new

    def __call__(self, batch: TensorDictBase) -> None:
        scores = batch.get_non_tensor(ITERATION_SCORES, None)
        if scores is not None:
            self.step(scores)

    def state_dict(self):
        return {"events": [asdict(e) for e in self.events], "reinjections": [asdict(e) for e in self.reinjections],
                "stored": [[dst, member, src, at, params.to_dict()]
                           for (dst, member), (src, at, params) in self.stored.items()]}

    def load_state_dict(self, state_dict):
        self.events = [TransferEvent(**e) for e in state_dict["events"]]
        self.reinjections = [ReinjectionEvent(**e) for e in state_dict.get("reinjections", [])]
        self.stored = {(dst, member): (src, at, TensorDict(params, batch_size=[]))
                       for dst, member, src, at, params in state_dict.get("stored", [])}
