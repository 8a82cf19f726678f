"""Cooperative exploration (CE): hierarchical policy transfer as a TorchRL trainer hook.

Algorithm 1 lines 11-19: after the scores of an iteration, for every arrow ``src -> dst`` of the
recipe's hierarchy with ``S_src - S_dst > f``, the mean policy mu_phi of ``src`` re-initialises
``dst`` (a population ``dst``: one member, not its mean; an on-policy ``dst`` also takes ``src``'s
V(s) as its critic when ``src`` has one, and fresh optimizer moments). A receiver from the global
agent is marked as having accepted a transfer, which opens the local memory to its episodes.

Re-injection (``coop.reinject``, the reference's behaviour): the authors' code never resets its
"transferred" flags, so after a transfer into a population member every later turn of the population
agent starts by writing the source's newest transferred policy into that member again
(:meth:`PolicyTransferHook.before_turn`, which the loop calls before each turn); each such write is an
event of kind ``reinjection``. Off, a member is written once, at the transfer. PPO's optimizer moments
are reset after it receives new weights (a reference-code flaw, fixed). All decisions of an iteration
are taken on the same scores and the policies as they were scored (sources are snapshotted before any
transfer is applied), so PPO -> CEM moves PPO's own scored policy.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any, Protocol, runtime_checkable

from tensordict import TensorDict, TensorDictBase

from chdrl.coop.pool import Pool
from chdrl.coop.trainer_hook import ITERATION_SCORES, TrainerHook


@runtime_checkable
class Transferable(Protocol):
    """What the policy transfer needs of an agent: its mean policy mu_phi, out and in, and its optimizers reset.

    Optional: ``has_value`` / ``value_params()`` (a source's V(s)), ``takes_value`` and ``set_value(params)`` (a
    destination whose critic is a V(s) and so takes the source's), ``accepted_transfer`` (set on a receiver from the global agent:
    the memory rule reads it), ``reinject_member(params, member)`` (population destinations, ``reinject``).
    chdrl's agents (:class:`chdrl.agents.Agent`) are transferable; :class:`TorchRLPolicy` adapts a plain TorchRL
    actor and its optimizer.
    """

    def get_mean_policy(self) -> TensorDictBase: ...

    def set_mean_policy(self, params: TensorDictBase, member: int | None = None) -> None: ...

    def reset_optimizers(self) -> None: ...


class TorchRLPolicy:
    """A plain TorchRL (or torch) policy as a :class:`Transferable`: ``module``'s parameters are its mean policy,
    and a transfer into it resets ``optimizer``'s moments (the receiver's Adam state belongs to other weights).

    Args:
        module: the policy network (a ``torch.nn.Module`` or a TorchRL actor); all its parameters move.
        optimizer: its optimizer, whose state a transfer clears; None: none.
    """

    def __init__(self, module, optimizer=None):
        self.module, self.optimizer = module, optimizer
        self.accepted_transfer = False

    def get_mean_policy(self) -> TensorDictBase:
        return TensorDict.from_module(self.module).detach().clone()

    def set_mean_policy(self, params: TensorDictBase, member: int | None = None) -> None:
        TensorDict.from_module(self.module).data.copy_(params)

    def reset_optimizers(self) -> None:
        if self.optimizer is not None:
            self.optimizer.state.clear()


@dataclass(frozen=True)
class Edge:
    """One arrow of the hierarchy: ``src``'s mean policy may move to ``dst`` (to population ``member``), with its
    V(s) when ``value`` and both have one. A recipe's ``coop.transfers`` entries have the same fields."""

    src: str
    dst: str
    member: int | None = None
    value: bool = True


EDGE_FORMS = (
    "an Edge, a mapping with keys src, dst and optionally member and value, a tuple (src, dst), "
    "(src, dst, member) or (src, dst, member, value), or a recipe's coop.transfers entry"
)


def _edge(e) -> Edge:
    """An arrow in one of :data:`EDGE_FORMS`, checked: names are strings, no self edge, ``member`` None or an
    int >= 0, ``value`` a bool; anything else is one TypeError / ValueError line."""
    if isinstance(e, Edge):
        edge = e
    elif isinstance(e, Mapping):
        unknown = set(e) - {"src", "dst", "member", "value"}
        if unknown or not {"src", "dst"} <= set(e):
            raise ValueError(f"transfer edge {dict(e)!r}: expected {EDGE_FORMS}")
        edge = Edge(**e)
    elif isinstance(e, tuple):
        if not 2 <= len(e) <= 4:
            raise ValueError(f"transfer edge {e!r}: expected {EDGE_FORMS}")
        edge = Edge(*e)
    elif hasattr(e, "src") and hasattr(e, "dst"):  # e.g. a recipe's edge
        edge = Edge(e.src, e.dst, getattr(e, "member", None), getattr(e, "value", True))
    else:
        raise TypeError(f"transfer edge {e!r}: expected {EDGE_FORMS}")
    if not isinstance(edge.src, str) or not isinstance(edge.dst, str):
        raise TypeError(f"transfer edge {e!r}: src and dst are agent names (strings)")
    if edge.src == edge.dst:
        raise ValueError(f"transfer edge {edge.src} -> {edge.dst}: an agent cannot transfer to itself")
    if edge.member is not None and (
        isinstance(edge.member, bool) or not isinstance(edge.member, int) or edge.member < 0
    ):
        raise TypeError(
            f"transfer edge {edge.src} -> {edge.dst}: member is a population slot (an int >= 0) or None, "
            f"got {edge.member!r}"
        )
    if not isinstance(edge.value, bool):
        raise TypeError(f"transfer edge {edge.src} -> {edge.dst}: value is a bool, got {edge.value!r}")
    return edge


ALWAYS = "always"  # a gap under which every arrow fires at every decision, whatever the scores


def check_gap(gap) -> float:
    """f as the hook takes it: a finite number >= 0, or ``"always"`` (every arrow fires at every decision: smoke
    tests, and runs that must transfer); returned as a float (``"always"``: -inf)."""
    if gap == ALWAYS:
        return float("-inf")
    if isinstance(gap, bool) or not isinstance(gap, (int, float)):
        raise TypeError(f"gap: f is a number >= 0 (or 'always'), got {type(gap).__name__} {gap!r}")
    if not math.isfinite(gap) or gap < 0:
        raise ValueError(
            f"gap: f must be finite and >= 0 (an arrow fires when S_src - S_dst > f; 'always' fires "
            f"every arrow), got {gap!r}"
        )
    return float(gap)


def _check_fits(src: str, src_params: TensorDictBase, dst: str, dst_params: TensorDictBase) -> None:
    """The source's mean policy has the destination's structure: the same parameter names and shapes."""
    a = {k: tuple(v.shape) for k, v in src_params.items(include_nested=True, leaves_only=True)}
    b = {k: tuple(v.shape) for k, v in dst_params.items(include_nested=True, leaves_only=True)}
    if a != b:
        differ = sorted({k for k in set(a) | set(b) if a.get(k) != b.get(k)}, key=str)[:3]
        detail = ", ".join(f"{'.'.join(k) if isinstance(k, tuple) else k}: {a.get(k)} vs {b.get(k)}" for k in differ)
        raise ValueError(
            f"transfer edge {src} -> {dst}: {src}'s mean policy does not fit {dst}'s ({detail}); "
            f"give both the same network (network.hidden / agents.<name>.hidden)"
        )


@dataclass
class TransferEvent:
    """One transfer, as ``events.jsonl`` holds it (``kind: transfer``).

    Attributes:
        summed_step: the summed env steps when it fired.
        iteration: the iteration whose scores decided it.
        src: the agent whose mean policy moved.
        dst: the agent that received it.
        member: the population slot written, or None.
        src_score: S_src, the source's score then.
        dst_score: S_dst, the receiver's score then.
        score_gap: the measured S_src - S_dst, which exceeded f (f is the hook's ``gap``, the recipe's coop.gap).
        value_copied: whether V(s) moved too.
        kind: ``"transfer"``.
    """

    summed_step: int
    iteration: int
    src: str
    dst: str
    member: int | None
    src_score: float
    dst_score: float
    score_gap: float  # the measured S_src - S_dst that exceeded f (f: the hook's ``gap``, the recipe's coop.gap)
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
    """Algorithm 1 lines 11-19 as a TorchRL trainer hook, at the ``post_steps_log`` stage of any ``Trainer``.

    ``agents``: a chdrl :class:`~chdrl.coop.pool.Pool`, or a mapping of names to :class:`Transferable` agents
    (chdrl agents, or :class:`TorchRLPolicy` around a TorchRL actor and its optimizer). ``edges``: arrows
    ``src -> dst`` (:class:`Edge`, ``(src, dst)`` tuples, mappings, or a recipe's ``coop.transfers``). ``gap``: f; an
    arrow fires when ``S_src - S_dst > f``. Scores: ``scores(batch)`` returns ``{name: score}`` when an
    iteration's scores are to be acted on, else ``None``; by default they are read from the batch's
    :data:`~chdrl.coop.trainer_hook.ITERATION_SCORES` entry (``"iteration_scores"``, a non-tensor ``dict``),
    which chdrl's scoring hook writes. ``global_agent`` names the agent whose receivers count as having
    accepted a transfer (the memory rule); ``summed_steps`` / ``iteration`` are callables for the events (a
    Pool has both). ``reset_optimizers`` (``coop.reset_optimizers``): a receiver starts fresh optimizer
    moments (default), or keeps its own (the reference code). :meth:`step` acts on given scores directly.

    ``on_event(event)`` is called with every :class:`TransferEvent` and :class:`ReinjectionEvent`;
    ``on_decision(src, dst, score_gap, fired, summed_step)`` with every arrow at every decision (fired or not),
    ``score_gap`` being the measured ``S_src - S_dst`` (a :class:`TransferEvent`'s ``score_gap``; ``f`` is the
    constructor's ``gap``). Input is checked up front, each problem one ``TypeError`` / ``ValueError`` line:
    ``gap`` finite and >= 0 (or ``"always"``), every edge of a documented form (:data:`EDGE_FORMS`) and no self
    edge, every agent :class:`Transferable`, each edge's mean policies of one structure, and at each decision a
    finite score for every agent an edge names.

    Args:
        agents: a chdrl ``Pool``, or a mapping of names to :class:`Transferable` agents.
        edges: the arrows, each in one of :data:`EDGE_FORMS`.
        gap: f, a finite number >= 0, or ``"always"``.
        on_event: called with every transfer and re-injection event.
        on_decision: called as ``(src, dst, score_gap, fired, summed_step)`` for every arrow at every decision.
        reinject: ``coop.reinject``, the reference's re-injection into population members.
        scores: ``batch -> {name: score}`` or None (when to act); None: the batch's ``iteration_scores`` entry.
        global_agent: the agent whose receivers count as having accepted a transfer (agents without a pool).
        summed_steps: a callable giving the summed steps, for the events (agents without a pool).
        iteration: a callable giving the iteration, for the events (agents without a pool).
        reset_optimizers: a receiver starts fresh optimizer moments (``coop.reset_optimizers``).
    """

    stage = "post_steps_log"

    def __init__(
        self,
        agents: Pool | Mapping[str, Transferable],
        edges: Iterable,
        gap: float,
        on_event=None,
        on_decision=None,
        reinject: bool = False,
        scores: Callable[[Any], dict | None] | None = None,
        global_agent: str | None = None,
        summed_steps: Callable[[], int] | None = None,
        iteration: Callable[[], int] | None = None,
        reset_optimizers: bool = True,
    ):
        if not isinstance(agents, (Pool, Mapping)):
            raise TypeError(
                f"agents: a chdrl Pool or a mapping of names to Transferable agents, got {type(agents).__name__}"
            )
        # agents given without a pool: a pool of them, whose scores the hook keeps (__call__); the events read the
        # summed steps and iteration from the callables given (else 0)
        self._own_pool = not isinstance(agents, Pool)
        pool = Pool(dict(agents), global_agent, list(agents)) if self._own_pool else agents
        self._summed_steps = (lambda: pool.summed_steps) if summed_steps is None else summed_steps
        self._iteration = (lambda: pool.iteration) if iteration is None else iteration
        if isinstance(edges, (str, bytes, Mapping)) or not isinstance(edges, Iterable):
            raise TypeError(f"edges: a list of arrows, each {EDGE_FORMS}; got {edges!r}")
        self.pool, self.edges, self.gap = pool, [_edge(e) for e in edges], check_gap(gap)
        for name, agent in pool.agents.items():
            if not isinstance(agent, Transferable):
                raise TypeError(
                    f"agent {name!r}: {type(agent).__name__} is not Transferable (it needs "
                    f"get_mean_policy, set_mean_policy and reset_optimizers; wrap a TorchRL actor "
                    f"in chdrl.TorchRLPolicy)"
                )
        for edge in self.edges:
            for name in (edge.src, edge.dst):
                if name not in pool.agents:
                    raise ValueError(
                        f"transfer edge {edge.src} -> {edge.dst}: no agent named {name!r} "
                        f"(agents: {', '.join(pool.agents)})"
                    )
        if scores is not None and not callable(scores):
            raise TypeError(f"scores: a callable batch -> {{name: score}} or None, got {type(scores).__name__}")
        policies = {n: pool.agents[n].get_mean_policy() for n in {x for e in self.edges for x in (e.src, e.dst)}}
        for edge in self.edges:  # architectures agree now, not at the first transfer
            _check_fits(edge.src, policies[edge.src], edge.dst, policies[edge.dst])
        self.scores = scores
        self.on_event = on_event  # every TransferEvent and ReinjectionEvent
        self.on_decision = on_decision  # (src, dst, S_src - S_dst, fired, summed step) for every arrow
        self.events: list[TransferEvent] = []
        self.reinject = reinject
        self.reset_optimizers = reset_optimizers  # coop.reset_optimizers: fresh moments for a receiver
        self.reinjections: list[ReinjectionEvent] = []
        self.stored: dict[tuple[str, int], tuple[str, int, TensorDictBase]] = {}  # (dst, member) -> src, step, mu_phi

    def decide(self, scores: dict[str, float]) -> list[Edge]:
        """Arrows whose performance gap exceeds f on these scores (paper: "when to transfer")."""
        return [e for e in self.edges if scores[e.src] - scores[e.dst] > self.gap]

    def _checked(self, scores) -> dict[str, float]:
        """``scores`` as a dict of finite floats for every agent an arrow names; else one line saying what is
        wrong."""
        if not isinstance(scores, Mapping):
            raise TypeError(f"scores: a mapping of agent names to scores, got {type(scores).__name__} {scores!r}")
        out = {}
        for name in sorted({x for e in self.edges for x in (e.src, e.dst)}):
            if name not in scores:
                raise ValueError(
                    f"scores: no score for agent {name!r}, which a transfer edge names (got scores "
                    f"for {', '.join(map(repr, scores)) or 'no agent'})"
                )
            value = scores[name]
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                and not (hasattr(value, "item") and getattr(value, "numel", lambda: 1)() == 1)
            ):
                raise TypeError(f"scores: agent {name!r}'s score is {type(value).__name__} {value!r}, not a number")
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"scores: agent {name!r}'s score is {value}: a transfer decision needs finite scores")
            out[name] = value
        return {**{k: v for k, v in dict(scores).items()}, **out}

    def step(self, scores: dict[str, float] | None = None) -> list[TransferEvent]:
        scores = self._checked(self.pool.scores if scores is None else scores)
        chosen = self.decide(scores)
        step, iteration = int(self._summed_steps()), int(self._iteration())
        if self.on_decision is not None:
            for e in self.edges:
                self.on_decision(e.src, e.dst, scores[e.src] - scores[e.dst], e in chosen, step)
        agents = self.pool.agents
        sources = {e.src for e in chosen}
        policies = {s: agents[s].get_mean_policy() for s in sources}
        values = {s: agents[s].value_params() for s in sources if getattr(agents[s], "has_value", False)}
        values = {s: v for s, v in values.items() if v is not None}
        new = []
        for edge in chosen:
            dst = agents[edge.dst]
            dst.set_mean_policy(policies[edge.src], member=edge.member)
            # V(s) goes along to an agent whose critic is a V(s) (an on-policy agent's; others get the policy only)
            copy_value = edge.value and edge.src in values and getattr(dst, "takes_value", False)
            if copy_value:
                dst.set_value(values[edge.src])
            if self.reset_optimizers:
                dst.reset_optimizers()
            if self.pool.is_global(edge.src):
                dst.accepted_transfer = True
            if edge.member is not None:
                self.stored[(edge.dst, edge.member)] = (edge.src, step, policies[edge.src])
            event = TransferEvent(
                step,
                iteration,
                edge.src,
                edge.dst,
                edge.member,
                scores[edge.src],
                scores[edge.dst],
                scores[edge.src] - scores[edge.dst],
                copy_value,
            )
            new.append(event)
            self.events.append(event)
            if self.on_event is not None:
                self.on_event(event)
        return new

    def before_turn(self, name: str) -> list[ReinjectionEvent]:
        """``coop.reinject``: before a turn of ``name``, write each member it received into the newest stored
        policy of that member's source again (where a new generation drew the member anew since)."""
        if not self.reinject:
            return []
        new = []
        for (dst, member), (src, at, params) in sorted(self.stored.items()):
            if dst == name and self.pool.agents[dst].reinject_member(params, member):
                event = ReinjectionEvent(int(self._summed_steps()), int(self._iteration()), src, dst, member, at)
                new.append(event)
                self.reinjections.append(event)
                if self.on_event is not None:
                    self.on_event(event)
        return new

    def __call__(self, batch: TensorDictBase) -> None:
        scores = self.scores(batch) if self.scores is not None else batch.get_non_tensor(ITERATION_SCORES, None)
        if scores is not None:
            if self._own_pool:
                self.pool.scores = dict(scores)
            self.step(scores)

    def state_dict(self):
        return {
            "events": [asdict(e) for e in self.events],
            "reinjections": [asdict(e) for e in self.reinjections],
            "stored": [
                [dst, member, src, at, params.to_dict()] for (dst, member), (src, at, params) in self.stored.items()
            ],
        }

    def load_state_dict(self, state_dict):
        # (a checkpoint written before score_gap's rename holds it as gap)
        self.events = [
            TransferEvent(**{("score_gap" if k == "gap" else k): v for k, v in e.items()}) for e in state_dict["events"]
        ]
        self.reinjections = [ReinjectionEvent(**e) for e in state_dict.get("reinjections", [])]
        self.stored = {
            (dst, member): (src, at, TensorDict(params, batch_size=[]))
            for dst, member, src, at, params in state_dict.get("stored", [])
        }
