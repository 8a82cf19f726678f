"""The base of on-policy actor-critic agents (PPO, A2C): whole rollouts, each followed by the agent's own update.

Paper: distinctive update, Algorithm 3 lines 14-15 (the on-policy agent learns from its own rollouts, inside
``explore``). The actor wraps mu_phi; the critic V(s) may be given (``value_params``) and received
(``set_value``); new weights come with fresh optimizer moments (``reset_optimizers``). A subclass builds
``actor``, ``critic``, ``pi_optimizer``, ``vf_optimizer`` and ``collector`` and implements ``update``.
"""

from __future__ import annotations

from collections.abc import Iterator

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors import Collector
from torchrl.objectives.value import GAE

from chdrl.agents.base import AgentContext, AgentKind, CollectorAgent, Experience
from chdrl.nets import PPOActorNet, on_policy_actor, state_value


class OnPolicyAgent(CollectorAgent):
    kind = AgentKind.ON_POLICY

    def __init__(self, name: str, config, ctx: AgentContext):
        super().__init__(name, config, ctx)
        self._mu_phi = self.new_mean_policy()
        self.actor = on_policy_actor(PPOActorNet(self._mu_phi, self.act_dim, config.log_std_init), self.action_spec)
        self.actor.to(self.device)
        self.critic = state_value(self.obs_dim, self.hidden, ctx.activation).to(self.device)
        self.advantage = GAE(gamma=config.gamma, lmbda=config.lam, value_network=self.critic, average_gae=False)
        self.pi_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.pi_lr)
        self.vf_optimizer = torch.optim.Adam(self.critic.parameters(), lr=config.vf_lr)
        self.collector = Collector(
            self.env,
            self.actor,
            frames_per_batch=config.rollout_steps,
            total_frames=-1,
            device=ctx.device,
            auto_register_policy_transforms=False,
        )
        self.updates = 0
        self._last_info: dict[str, float] = {}

    @property
    def mean_policy(self):
        return self._mu_phi

    @property
    def value_network(self):
        return self.critic

    @property
    def takes_value(self) -> bool:  # its critic is a V(s): a transfer may replace it with the source's
        return self.has_value

    @property
    def sampling_policy(self):
        return self.actor

    def explore(self, n_steps: int) -> Iterator[Experience]:
        """Whole rollouts until >= n_steps; each rollout is followed by an update."""
        for batch, episodes, partial, end in self._batches(n_steps):
            # a shallow copy: the update's keys (advantage, value_target) must not reach the batch the episode
            # assembler may still hold (a rollout inside one episode is kept whole, then joined with the next)
            info = self.update(batch.reshape(-1).copy())
            yield Experience(batch.numel(), episodes, info, partial, last=end)

    def update(self, rollout: TensorDictBase) -> dict[str, float]:
        raise NotImplementedError

    def losses(self) -> dict[str, float]:
        return dict(self._last_info)

    def value_params(self) -> TensorDict:
        return TensorDict.from_module(self.critic).detach().clone()

    def set_value(self, params: TensorDictBase) -> None:
        TensorDict.from_module(self.critic).data.copy_(params)

    def reset_optimizers(self) -> None:
        """Fresh Adam moments after receiving new weights (a reference-code flaw, fixed)."""
        self.pi_optimizer.state.clear()
        self.vf_optimizer.state.clear()

    def state_dict(self):
        return {
            **super().state_dict(),
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "pi_optimizer": self.pi_optimizer.state_dict(),
            "vf_optimizer": self.vf_optimizer.state_dict(),
            "updates": self.updates,
            "collector": self.collector.state_dict(),
            "last_losses": dict(self._last_info),
        }  # logged at the next scoring, also after a resume

    def load_state_dict(self, state):
        super().load_state_dict(state)
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.pi_optimizer.load_state_dict(state["pi_optimizer"])
        self.vf_optimizer.load_state_dict(state["vf_optimizer"])
        self.updates = state["updates"]
        self.collector.load_state_dict(state["collector"])
        self._last_info = dict(state.get("last_losses", {}))
