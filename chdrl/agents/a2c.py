"""A2C, a local on-policy agent over TorchRL's ``A2CLoss``, ``GAE`` and ``Collector``.

Advantage actor-critic (Mnih et al., 2016, synchronous form): after each rollout of ``rollout_steps``
env steps, GAE advantages and lambda-returns from the critic, then ONE gradient step of the policy
gradient loss ``-log pi(a|s) A`` plus ``critic_coeff`` times the critic's squared error on the whole
rollout (no reuse of a rollout, unlike PPO). The actor is PPO's: mu_phi plus a state-independent
log-std, tanh-squashed Gaussian, so A2C gives and takes mu_phi (and V(s), as PPO) with the other agents.
Its update runs inside ``explore`` each time a rollout completes (paper: distinctive update, DU).
"""

from __future__ import annotations

from typing import Iterator, Literal

import torch
from pydantic import Field, PositiveFloat, PositiveInt
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors import Collector
from torchrl.objectives import A2CLoss
from torchrl.objectives.value import GAE

from chdrl.agents.base import AgentContext, AgentKind, CollectorAgent, Experience
from chdrl.config.schema import AgentConfig, register_agent_config
from chdrl.nets import PPOActorNet, state_value, tanh_gaussian_actor
from chdrl.safety import check_finite, check_parameters


class A2CConfig(AgentConfig):
    """Defaults: TorchRL's A2C on MuJoCo (``sota-implementations/a2c/config_mujoco.yaml``)."""

    type: Literal["a2c"] = "a2c"
    rollout_steps: PositiveInt = 64  # env steps per update (frames_per_batch)
    gamma: float = Field(0.99, gt=0.0, le=1.0)
    lam: float = Field(0.95, ge=0.0, le=1.0)  # GAE lambda
    pi_lr: PositiveFloat = 3e-4
    vf_lr: PositiveFloat = 3e-4
    critic_coeff: PositiveFloat = 0.25
    entropy_coeff: float = Field(0.0, ge=0.0)
    log_std_init: float = 0.0  # TorchRL's AddStateIndependentNormalScale starts at std 1
    max_grad_norm: PositiveFloat | None = None


class A2CAgent(CollectorAgent):
    kind = AgentKind.ON_POLICY

    def __init__(self, name: str, config: A2CConfig, ctx: AgentContext):
        super().__init__(name, config, ctx)
        self._mu_phi = self.new_mean_policy()
        self.actor = tanh_gaussian_actor(PPOActorNet(self._mu_phi, self.act_dim, config.log_std_init),
                                         self.action_spec)
        self.actor.to(self.device)
        self.critic = state_value(self.obs_dim, self.hidden, ctx.activation).to(self.device)
        self.advantage = GAE(gamma=config.gamma, lmbda=config.lam, value_network=self.critic, average_gae=False)
        self.loss = A2CLoss(self.actor, self.critic, entropy_bonus=config.entropy_coeff > 0,
                            entropy_coeff=config.entropy_coeff, critic_coeff=config.critic_coeff,
                            loss_critic_type="l2")
        self.pi_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.pi_lr)
        self.vf_optimizer = torch.optim.Adam(self.critic.parameters(), lr=config.vf_lr)
        self.collector = Collector(self.env, self.actor, frames_per_batch=config.rollout_steps, total_frames=-1,
                                   device=ctx.device, auto_register_policy_transforms=False)
        self.updates = 0
        self._last_info: dict[str, float] = {}

    @property
    def mean_policy(self):
        return self._mu_phi

    @property
    def value_network(self):
        return self.critic

    def explore(self, n_steps: int) -> Iterator[Experience]:
        """Whole rollouts until >= n_steps; each rollout is followed by an A2C update."""
        for batch, episodes, partial in self._batches(n_steps):
            # a shallow copy: GAE's keys must not reach the batch the episode assembler may still hold (a
            # rollout shorter than an episode is kept whole, and joined with the next one's keys)
            info = self.update(batch.reshape(-1).copy())
            yield Experience(batch.numel(), episodes, info, partial)

    def update(self, rollout: TensorDictBase) -> dict[str, float]:
        with torch.no_grad():
            self.advantage(rollout)  # "advantage" and the lambda-return "value_target"
        out = self.loss(rollout)
        loss = out["loss_objective"] + out["loss_critic"]
        if "loss_entropy" in out.keys():
            loss = loss + out["loss_entropy"]
        check_finite(loss, self.name, "loss (objective + critic)")
        self.pi_optimizer.zero_grad(set_to_none=True)
        self.vf_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.config.max_grad_norm is not None:
            torch.nn.utils.clip_grad_norm_(self.loss.parameters(), self.config.max_grad_norm)
        self.pi_optimizer.step()
        self.vf_optimizer.step()
        check_parameters(self.loss, self.name)
        self.updates += 1
        self._last_info = {"loss_objective": float(out["loss_objective"].detach()),
                           "loss_critic": float(out["loss_critic"].detach())}
        return self._last_info

    def losses(self) -> dict[str, float]:
        return dict(self._last_info)

    def value_params(self) -> TensorDict:
        return TensorDict.from_module(self.critic).detach().clone()

    def set_value(self, params: TensorDictBase) -> None:
        TensorDict.from_module(self.critic).data.copy_(params)

    def reset_optimizers(self) -> None:
        """Fresh Adam moments after receiving new weights."""
        self.pi_optimizer.state.clear()
        self.vf_optimizer.state.clear()

    def state_dict(self):
        return {**super().state_dict(), "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
                "pi_optimizer": self.pi_optimizer.state_dict(), "vf_optimizer": self.vf_optimizer.state_dict(),
                "updates": self.updates, "collector": self.collector.state_dict()}

    def load_state_dict(self, state):
        super().load_state_dict(state)
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.pi_optimizer.load_state_dict(state["pi_optimizer"])
        self.vf_optimizer.load_state_dict(state["vf_optimizer"])
        self.updates = state["updates"]
        self.collector.load_state_dict(state["collector"])


register_agent_config("a2c", A2CConfig)
