"""The one interface every agent of a pool implements (Acme-style: an actor that explores and a learner).

The cooperative loop treats agents alike through this interface:

* ``explore(n)`` yields :class:`Experience` chunks (env steps made, finished episodes) until at least
  ``n`` env steps are made. On-policy and population agents apply their own update rule inside
  (paper: distinctive update, Algorithm 3 lines 14-17), when a rollout or a generation completes.
* ``train(n, memory)`` makes ``n`` gradient steps from a replay memory (off-policy agents only;
  Algorithm 3 lines 1-10).
* ``evaluate(k, seed, sampled)`` is the mean return of ``k`` episodes on a separate env (not counted, but
  tallied: ``evaluation_steps``), deterministic unless ``sampled``; with a ``seed`` the evaluation env is
  reseeded first, so every agent scored with that seed meets the same ``k`` start states.
* ``get_mean_policy`` / ``set_mean_policy`` move mu_phi (paper: "what to transfer").

:class:`Agent` declares every method the loops call, with a default where a kind of agent has nothing
to do; an agent class declares its :class:`AgentKind`, which is all the loops and the recipe checks read
(a new agent in its own file, registered with its config class, needs no edit anywhere else).
:class:`EnvAgent` is the base of the agents that hold their own envs (the worker's ``RemoteAgent``
implements :class:`Agent` by messages instead).
"""

from __future__ import annotations

import contextlib
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, ClassVar

import torch
from pydantic import PositiveInt
from tensordict import TensorDict, TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from chdrl.core.envs import env_dims, make_env
from chdrl.core.episodes import EpisodeStitcher
from chdrl.core.errors import ChdrlError
from chdrl.core.evaluation import play_episodes
from chdrl.core.safety import turn_cut_requested
from chdrl.core.section import Section
from chdrl.core.seeding import OWN_EVAL_OFFSET, SAMPLED_EVAL_OFFSET
from chdrl.nets import MeanPolicy, deterministic_actor


@dataclass
class Experience:
    steps: int
    episodes: list[TensorDictBase] = field(default_factory=list)  # finished episodes
    info: dict[str, float] = field(default_factory=dict)  # losses etc. from an own update, if any
    partial: TensorDictBase | None = None  # the unfinished episode cut at the end of a turn (truncated)
    # True on the chunk that ends the explore call (an agent that ends on its own unit, e.g. a whole CEM
    # generation, says so); None: the call ends on the chunk that completes the asked steps
    last: bool | None = None


@dataclass
class AgentContext:
    """What an agent needs from the recipe besides its own section."""

    env_id: str
    seed: int
    hidden: list[int]
    activation: str = "relu"
    device: str = "cpu"
    max_episode_steps: int | None = None
    flush_denormal: bool = True  # the run's setting (a population's parallel episodes apply it too)
    whole_generations: bool = False  # a population agent's turn ends on a whole generation (coop.turns: reference)
    bias_init: str = "default"  # network.bias_init: "zero" starts every MLP layer's bias at zero (the reference)
    whole_episodes: bool = False  # a collector agent's turn ends on an episode's end (coop.own_turn: episodes)


class AgentConfig(Section):
    """The base of an agent's recipe section (``agents.<name>``); each agent module defines its own beside it."""

    type: str  # the registered agent type (sac, ppo, cem, td3, a2c, cmaes, ...)
    hidden: list[PositiveInt] | None = None  # None: network.hidden (agents that swap policies must agree)


class AgentKind(str, Enum):
    """How an agent learns, which decides its place in the loop (paper Section 4)."""

    OFF_POLICY = "off_policy"  # replays the memory (Algorithm 3 lines 1-10); may be the global agent
    ON_POLICY = "on_policy"  # learns from its own rollouts (Algorithm 3 lines 14-15)
    POPULATION = "population"  # evolves a population of mean policies (Algorithm 3 lines 16-17)


class Agent(ABC):
    """The interface: everything the cooperative loop, the transfer hook and the worker call."""

    kind: ClassVar[AgentKind]
    name: str
    config: Any
    env_steps: int  # env steps this agent made (its share of the summed steps)
    accepted_transfer: bool  # set by the transfer hook; drives the memory's gating rule

    # -- acting and learning ------------------------------------------------------------------
    @abstractmethod
    def explore(self, n_steps: int) -> Iterator[Experience]:
        """Experience chunks until at least ``n_steps`` env steps are made (own updates inside: DU)."""

    def updates_due(self, new_steps: int, summed_steps: int, memory_len: int) -> int:
        """Gradient steps owed for ``new_steps`` env steps ending at ``summed_steps``: off-policy agents only."""
        return 0

    def learn(self, batch: TensorDictBase) -> None:
        """One gradient step on a memory batch: off-policy agents only."""
        raise TypeError(f"agent '{self.name}' ({self.kind.value}) does not learn from memory batches")

    def train(self, n_updates: int, memory, summed_steps: int | None = None) -> dict[str, float]:
        """Gradient steps from a replay memory; only off-policy agents learn this way."""
        return {}

    def start_evaluate(self, episodes: int, seed: int | None = None, sampled: bool = False) -> None:  # noqa: B027
        """Begin an evaluation that :meth:`evaluate` completes (agents elsewhere start it early; here: nothing)."""

    @abstractmethod
    def evaluate(self, episodes: int, seed: int | None = None, sampled: bool = False) -> float:
        """Mean return of ``episodes`` episodes on the evaluation env (not counted): deterministic, or with
        sampled actions (``eval.sampled_agents``), drawn from a random stream of the agent's own."""

    def evaluation_steps(self) -> int:
        """The env steps this agent's evaluations took so far (not counted in the summed steps)."""
        return 0

    def reinject_member(self, params: TensorDictBase, member: int) -> bool:
        """Write ``params`` into population ``member`` unless it holds them already (``coop.reinject``);
        True when it wrote. Population agents only."""
        raise TypeError(f"agent '{self.name}' ({self.kind.value}) has no population members to write into")

    def losses(self) -> dict[str, float]:
        """The last own update's losses, for logging."""
        return {}

    def value_estimates(self, obs: torch.Tensor) -> dict[str, float]:
        """Mean value estimates on a batch of states (diagnostics); agents without a critic: none."""
        return {}

    # -- transfer -----------------------------------------------------------------------------
    @abstractmethod
    def get_mean_policy(self) -> TensorDict:
        """A detached copy of mu_phi's parameters (paper: "what to transfer")."""

    @abstractmethod
    def set_mean_policy(self, params: TensorDictBase, member: int | None = None) -> None:
        """Re-initialise mu_phi (a population agent: member ``member``) from transferred parameters."""

    @property
    def has_value(self) -> bool:
        """Whether this agent has a V(s) to give (:meth:`value_params`) or receive (:meth:`set_value`)."""
        return False

    @property
    def takes_value(self) -> bool:
        """Whether a transfer into this agent moves the source's V(s) too (its own critic is a V(s) that the
        source's can replace: an on-policy agent's); False: it takes the policy only."""
        return False

    def value_params(self) -> TensorDict | None:
        return None

    def set_value(self, params: TensorDictBase) -> None:
        raise TypeError(f"agent '{self.name}' has no critic to receive a V(s)")

    def reset_optimizers(self) -> None:  # noqa: B027 (a default: agents without optimizers do nothing)
        """After receiving new weights: fresh optimizer moments (agents with optimizers)."""

    # -- checkpoints --------------------------------------------------------------------------
    @abstractmethod
    def state_dict(self) -> dict[str, Any]: ...

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None: ...

    def close(self) -> None:  # noqa: B027 (a default: agents that hold nothing to release)
        pass


class EnvAgent(Agent):
    """An agent that holds its own training and evaluation envs."""

    def __init__(self, name: str, config, ctx: AgentContext):
        self.name, self.config, self.ctx = name, config, ctx
        self.device = torch.device(ctx.device)  # networks and env tensors; MuJoCo itself runs on the CPU
        self.hidden = list(config.hidden or ctx.hidden)
        self.env = make_env(ctx.env_id, ctx.seed, max_episode_steps=ctx.max_episode_steps, device=ctx.device)
        # evaluation uses its own env instance and seed stream; its steps are not counted
        self.eval_env = make_env(
            ctx.env_id, ctx.seed + OWN_EVAL_OFFSET, max_episode_steps=ctx.max_episode_steps, device=ctx.device
        )
        self.obs_dim, self.act_dim = env_dims(self.env)
        self.action_spec = self.env.action_spec
        self.accepted_transfer = False
        self.env_steps = 0
        self.eval_steps = 0
        self.action_map = getattr(config, "action_map", "squash")  # how mu_phi(s) acts deterministically
        self._eval_rng: torch.Tensor | None = None  # the sampled evaluations' own torch stream (None: not started)

    def new_mean_policy(self) -> MeanPolicy:
        return MeanPolicy(self.obs_dim, self.act_dim, self.hidden, self.ctx.activation).to(self.device)

    @property
    @abstractmethod
    def mean_policy(self) -> MeanPolicy:
        """The mu_phi that represents this agent (for CEM: the best member of the last generation)."""

    @property
    def sampling_policy(self):
        """The policy that sampled scoring plays (the agent's stochastic policy); None: the agent has none."""
        return None

    @contextlib.contextmanager
    def _own_draws(self):
        """Sampled evaluation draws from the agent's own torch stream (seeded from the agent's seed), so scoring
        leaves the training streams as they were: a run's training is the same whether or not it samples there."""
        outer = torch.get_rng_state()
        own = self._eval_rng
        if own is None:
            own = torch.Generator().manual_seed(self.ctx.seed + SAMPLED_EVAL_OFFSET).get_state()
        torch.set_rng_state(own)
        try:
            yield
        finally:
            self._eval_rng = torch.get_rng_state()
            torch.set_rng_state(outer)

    def evaluate(self, episodes: int, seed: int | None = None, sampled: bool = False) -> float:
        if seed is not None:
            self.eval_env.set_seed(seed)
        if not sampled:
            score, steps = play_episodes(
                self.eval_env, deterministic_actor(self.mean_policy, self.action_spec, self.action_map), episodes
            )
        else:
            policy = self.sampling_policy
            if policy is None:
                raise ChdrlError(
                    f"eval.sampled_agents: agent '{self.name}' has no stochastic policy to sample "
                    f"from; remove it from eval.sampled_agents"
                )
            if self.device.type != "cpu":
                raise ChdrlError(
                    f"eval.sampled_agents: sampled scoring runs on device: cpu only (agent "
                    f"'{self.name}' is on {self.device}); remove it from eval.sampled_agents"
                )
            with self._own_draws(), set_exploration_type(ExplorationType.RANDOM):
                score, steps = play_episodes(self.eval_env, policy, episodes)
        self.eval_steps += steps
        return score

    def evaluation_steps(self) -> int:
        return self.eval_steps

    def get_mean_policy(self) -> TensorDict:
        return TensorDict.from_module(self.mean_policy).detach().clone()

    def set_mean_policy(self, params: TensorDictBase, member: int | None = None) -> None:
        TensorDict.from_module(self.mean_policy).data.copy_(params)

    @property
    def value_network(self):
        """V(s) as a TensorDictModule, or None (twin-Q SAC, CEM)."""
        return None

    @property
    def has_value(self) -> bool:
        return self.value_network is not None

    def state_dict(self) -> dict[str, Any]:
        return {
            "env_steps": self.env_steps,
            "accepted_transfer": self.accepted_transfer,
            "env_rng": env_rng_state(self.env),
            "eval_env_rng": env_rng_state(self.eval_env),
            "eval_steps": self.eval_steps,
            "eval_rng": self._eval_rng,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.env_steps = state["env_steps"]
        self.accepted_transfer = state["accepted_transfer"]
        set_env_rng_state(self.env, state["env_rng"])
        set_env_rng_state(self.eval_env, state["eval_env_rng"])
        self.eval_steps = state.get("eval_steps", 0)  # (checkpoints written before the tally: from here on)
        self._eval_rng = state.get("eval_rng")

    def close(self) -> None:
        for env in (self.env, self.eval_env):
            if not env.is_closed:
                env.close()


class CollectorAgent(EnvAgent):
    """An agent whose experience comes from a TorchRL collector (any ``BaseCollector``: swappable).

    Each ``explore(n)`` call is Algorithm 2's TRAIN(a, T): it starts fresh episodes (R = 0, M_e = [])
    and hands back the unfinished one at its end as a truncated ``partial`` episode, so no transition
    is lost and a run can be checkpointed and resumed exactly between two turns.
    """

    collector = None

    def __init__(self, name: str, config, ctx: AgentContext):
        super().__init__(name, config, ctx)
        self._iter = None
        self._episodes = EpisodeStitcher()  # M_e of Algorithm 2: the episode in progress

    def _batches(self, n_steps: int):
        """Collector batches until >= n_steps env steps (or a stop cuts the turn), each with the episodes it
        finished, the unfinished one at the turn's end, and whether the turn ends with it."""
        if self._iter is None:
            self._iter = iter(self.collector)
        self.collector.reset()
        self._episodes.clear()
        made = 0
        while made < n_steps or (self.ctx.whole_episodes and self._episodes.running):
            batch = self._mark_time_limit(next(self._iter))
            made += batch.numel()
            self.env_steps += batch.numel()
            episodes = self._episodes.push(batch)
            # whole_episodes: the turn goes on past n_steps to the end of the episode in progress
            reached = made >= n_steps and not (self.ctx.whole_episodes and self._episodes.running)
            end = reached or turn_cut_requested()  # a stop cuts the turn here (chdrl.core.safety)
            if self.reset_each_batch:  # every batch starts fresh episodes; its cut piece is an episode of its own
                cut = self._episodes.flush_truncated()
                if cut is not None:
                    episodes.append(cut)
                if not end:  # (the next turn's start resets)
                    self.collector.reset()
                yield batch, episodes, None, end
            else:
                yield batch, episodes, (self._episodes.flush_truncated() if end else None), end
            if end:
                return

    reset_each_batch = False  # True: the env is reset after every collector batch (PPO's rollouts: reset)
    time_limit_terminal = False  # True: a time-limit end is stored as terminal (PPO's time_limit: terminal)

    def _mark_time_limit(self, batch: TensorDictBase) -> TensorDictBase:
        """``time_limit_terminal``: an episode the time limit truncated ends as terminated, in the agent's own
        update and in what reaches the memory (the reference's PPO stores gym's done)."""
        if self.time_limit_terminal and ("next", "truncated") in batch.keys(True):
            batch.set(("next", "terminated"), batch.get(("next", "terminated")) | batch.get(("next", "truncated")))
        return batch

    def close(self) -> None:
        self.collector.shutdown()
        super().close()


def episode_return(episode: TensorDictBase) -> float:
    return float(episode["next", "reward"].sum())


def _gym_env(env):
    """The gymnasium env inside a chdrl (TorchRL) env."""
    return getattr(env, "base_env", env)._env.unwrapped


def env_rng_state(env) -> dict:
    return _gym_env(env).np_random.bit_generator.state


def set_env_rng_state(env, state: dict) -> None:
    _gym_env(env).np_random.bit_generator.state = state
