"""Cooperative exploration (CE): hierarchical policy transfer as a TorchRL trainer hook.

Algorithm 1 lines 11-19: after the scores of an iteration, for every arrow ``src -> dst`` of the
recipe's hierarchy with ``S_src - S_dst > f``, the mean policy mu_phi of ``src`` re-initialises
``dst`` (a population ``dst``: one member, not its mean; an on-policy ``dst`` also takes ``src``'s
V(s) as its critic when ``src`` has one, and fresh optimizer moments). A receiver from the global
agent is marked as having accepted a transfer, which opens the local memory to its episodes.

Two flaws of the reference code are fixed here: a transfer happens only on the iteration whose
scores call for it (its "transferred" flags were never reset, pushing a stale SAC policy into CEM
every iteration), and PPO's optimizer moments are reset after it receives new weights. All decisions
of an iteration are taken on the same scores and the policies as they were scored (sources are
snapshotted before any transfer is applied), so PPO -> CEM moves PPO's own scored policy.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from tensordict import TensorDictBase

from chdrl.agents import AgentKind
from chdrl.config.schema import TransferEdge
from chdrl.pool import Pool
from chdrl.trainer_hook import ITERATION_SCORES, TrainerHook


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


class PolicyTransferHook(TrainerHook):
    """Runs after the scores of each batch (``post_steps_log``): acts on the batch's :data:`ITERATION_SCORES`."""

    stage = "post_steps_log"

    def __init__(self, pool: Pool, edges: list[TransferEdge], gap: float, on_event=None, on_decision=None):
        self.pool, self.edges, self.gap = pool, list(edges), float(gap)
        self.on_event = on_event
        self.on_decision = on_decision  # (src, dst, S_src - S_dst, fired, summed step) for every arrow
        self.events: list[TransferEvent] = []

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
            event = TransferEvent(self.pool.summed_steps, self.pool.iteration, edge.src, edge.dst, edge.member,
                                  scores[edge.src], scores[edge.dst], scores[edge.src] - scores[edge.dst], copy_value)
            new.append(event)
            self.events.append(event)
            if self.on_event is not None:
                self.on_event(event)
        return new

    def __call__(self, batch: TensorDictBase) -> None:
        scores = batch.get_non_tensor(ITERATION_SCORES, None)
        if scores is not None:
            self.step(scores)

    def state_dict(self):
        return {"events": [asdict(e) for e in self.events]}

    def load_state_dict(self, state_dict):
        self.events = [TransferEvent(**e) for e in state_dict["events"]]
