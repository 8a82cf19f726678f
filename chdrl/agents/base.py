"""The one interface every agent of a pool implements (Acme-style: an actor that explores and a learner).

The cooperative loop treats agents alike through this interface:

* ``explore(n)`` yields :class:`Experience` chunks (env steps made, finished episodes) until at least
  ``n`` env steps are made. On-policy and population agents apply their own update rule inside
  (paper: distinctive update, Algorithm 3 lines 14-17), when a rollout or a generation completes.
* ``train(n, memory)`` makes ``n`` gradient steps from a replay memory (off-policy agents only;
  Algorithm 3 lines 1-10).
* ``evaluate(k)`` is the mean return of ``k`` deterministic episodes on a separate env (not counted).
* ``get_mean_policy`` / ``set_mean_policy`` move mu_phi (paper: "what to transfer").
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Iterator

import torch
from tensordict import TensorDict, TensorDictBase

from chdrl.envs import env_dims, make_env
from chdrl.evaluation import evaluate_policy
from chdrl.nets import MeanPolicy, deterministic_actor


@dataclass
class Experience:
    steps: int
    episodes: list[TensorDictBase] = field(default_factory=list)
    info: dict[str, float] = field(default_factory=dict)  # losses etc. from an own update, if any


@dataclass
class AgentContext:
    """What an agent needs from the recipe besides its own section."""

    env_id: str
    seed: int
    hidden: list[int]
    activation: str = "relu"
    device: str = "cpu"
    max_episode_steps: int | None = None


class Agent(ABC):
    kind: ClassVar[str]  # "off_policy" | "on_policy" | "population"

    def __init__(self, name: str, config, ctx: AgentContext):
        self.name, self.config, self.ctx = name, config, ctx
        self.hidden = list(config.hidden or ctx.hidden)
        self.env = make_env(ctx.env_id, ctx.seed, max_episode_steps=ctx.max_episode_steps, device=ctx.device)
        # evaluation uses its own env instance and seed stream; its steps are not counted
        self.eval_env = make_env(ctx.env_id, ctx.seed + 10_000, max_episode_steps=ctx.max_episode_steps,
                                 device=ctx.device)
        self.obs_dim, self.act_dim = env_dims(self.env)
        self.action_spec = self.env.action_spec
        self.accepted_transfer = False  # set by the transfer hook; drives the memory's gating rule
        self.env_steps = 0

    def new_mean_policy(self) -> MeanPolicy:
        return MeanPolicy(self.obs_dim, self.act_dim, self.hidden, self.ctx.activation)

    # -- acting and learning ------------------------------------------------------------------
    @abstractmethod
    def explore(self, n_steps: int) -> Iterator[Experience]:
        ...

    def train(self, n_updates: int, memory) -> dict[str, float]:
        """Gradient steps from a replay memory; only off-policy agents learn this way."""
        return {}

    @property
    @abstractmethod
    def mean_policy(self) -> MeanPolicy:
        """The mu_phi that represents this agent (for CEM: the best member of the last generation)."""

    def evaluate(self, episodes: int) -> float:
        return evaluate_policy(self.eval_env, deterministic_actor(self.mean_policy, self.action_spec), episodes)

    # -- transfer -----------------------------------------------------------------------------
    def get_mean_policy(self) -> TensorDict:
        return TensorDict.from_module(self.mean_policy).detach().clone()

    def set_mean_policy(self, params: TensorDictBase, member: int | None = None) -> None:
        TensorDict.from_module(self.mean_policy).data.copy_(params)

    @property
    def value_network(self):
        """V(s) as a TensorDictModule, or None (twin-Q SAC, CEM)."""
        return None

    def set_value(self, params: TensorDictBase) -> None:
        raise TypeError(f"agent '{self.name}' has no critic to receive a V(s)")

    # -- checkpoints --------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {"env_steps": self.env_steps, "accepted_transfer": self.accepted_transfer}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.env_steps = state["env_steps"]
        self.accepted_transfer = state["accepted_transfer"]

    def close(self) -> None:
        for env in (self.env, self.eval_env):
            if not env.is_closed:
                env.close()


class CollectorAgent(Agent):
    """An agent whose experience comes from a TorchRL collector (any ``BaseCollector``: swappable)."""

    collector = None

    def __init__(self, name: str, config, ctx: AgentContext):
        super().__init__(name, config, ctx)
        self._iter = None
        self._assembler = EpisodeAssembler()

    def _batches(self, n_steps: int):
        """Collector batches until >= n_steps env steps, each with the episodes it finished."""
        if self._iter is None:
            self._iter = iter(self.collector)
        made = 0
        while made < n_steps:
            batch = next(self._iter)
            made += batch.numel()
            self.env_steps += batch.numel()
            yield batch, self._assembler.push(batch)

    def close(self) -> None:
        self.collector.shutdown()
        super().close()


def episode_return(episode: TensorDictBase) -> float:
    return float(episode["next", "reward"].sum())


class EpisodeAssembler:
    """The episode memory M_e of Algorithm 2: joins collector batches into finished episodes."""

    def __init__(self):
        self._pending: list[TensorDictBase] = []

    def push(self, batch: TensorDictBase) -> list[TensorDictBase]:
        batch = batch.reshape(-1)
        if "collector" in batch.keys():
            batch = batch.exclude("collector")
        ends = batch["next", "done"].reshape(-1).nonzero().flatten().tolist()
        episodes, start = [], 0
        for end in ends:
            self._pending.append(batch[start:end + 1])
            episodes.append(torch.cat(self._pending) if len(self._pending) > 1 else self._pending[0])
            self._pending, start = [], end + 1
        if start < batch.shape[0]:
            self._pending.append(batch[start:])
        return episodes

    def clear(self) -> None:
        self._pending = []
