"""Saturated tanh actions are scored from their pre-tanh draw (chdrl/nets.py: the TorchRL gap, worked around).

TorchRL's collector scores each draw exactly, but a loss re-scores the stored action with
``TanhNormal.log_prob(action)``, which inverts the rounded action: once tanh saturates that is off by
hundreds of nats. Seen before the fix: PPO receiving TD3's policy (TPC instance) had a first-pass KL of ~86
and never took a policy step; A2C on Hopper grew mu_phi(s) to ~1.4e3 and froze at a score of 37.7.
"""

import pytest
import torch
from torchrl.modules import TanhNormal

from chdrl.agents import AgentContext
from chdrl.agents.a2c import A2CAgent, A2CConfig
from chdrl.agents.ppo import PPOAgent, PPOConfig
from chdrl.nets import PRE_TANH_KEY

CTX = AgentContext(env_id="Hopper-v5", seed=0, hidden=[64, 64])


def _rollout(cls, config, gain: float):
    """One rollout of an agent whose mu_phi output is scaled by ``gain`` (30: a third of actions saturate)."""
    torch.manual_seed(0)
    agent = cls("agent", config, CTX)
    with torch.no_grad():
        agent.mean_policy.mean.weight.mul_(gain)
    return agent, next(iter(agent.collector))


def _plain_score(td):
    return TanhNormal(td["loc"], td["scale"], low=-1.0, high=1.0, tanh_loc=False).log_prob(td["action"])


@pytest.mark.parametrize("gain", [1.0, 30.0])
def test_stored_actions_rescore_to_the_collectors_log_prob(gain):
    agent, td = _rollout(PPOAgent, PPOConfig(rollout_steps=300), gain)
    assert PRE_TANH_KEY in td.keys()
    with torch.no_grad():
        rescored = agent.actor.get_dist(td).log_prob(td["action"])
    torch.testing.assert_close(rescored, td["action_log_prob"], atol=1e-3, rtol=1e-5)
    plain = _plain_score(td)
    saturated = (td[PRE_TANH_KEY].abs() > 9).any(-1)
    if gain == 1.0:  # nothing saturates: TorchRL's own score, bit for bit
        assert not saturated.any() and torch.equal(rescored, plain)
    else:  # the case the fix is for: TorchRL's re-score is off by hundreds of nats there
        assert saturated.float().mean() > 0.2
        assert (td["action_log_prob"] - plain)[saturated].abs().median() > 50
        changed = rescored != plain  # only near the bound, where inverting tanh in float32 loses the draw
        assert changed.any() and (td[PRE_TANH_KEY].abs().amax(-1)[changed] > 4).all()


def test_ppo_steps_after_receiving_a_saturating_policy():
    agent, td = _rollout(PPOAgent, PPOConfig(rollout_steps=300), 30.0)
    info = agent.update(td.reshape(-1).copy())
    assert info["pi_passes"] >= 1, info  # before the fix: 0 passes (a first-pass KL of ~1e2 stops it)


def test_a2c_loss_scores_the_draws():
    """TorchRL's A2CLoss rebuilds the distribution from the observations alone; its log-probs of the stored
    actions are still the collector's exact ones, and their gradient with respect to the policy mean is the
    draw's Normal score (u - loc) / scale^2 (tanh's Jacobian depends on u alone). Inverting a saturated action
    instead gives (~8.5 - loc) / scale^2: tens of times too large, and of the wrong sign for draws beyond loc."""
    agent, td = _rollout(A2CAgent, A2CConfig(rollout_steps=300), 30.0)
    with agent.actor.scoring(td):
        log_prob, dist = agent.loss._log_probs(td)
    torch.testing.assert_close(log_prob.squeeze(-1), td["action_log_prob"], atol=1e-3, rtol=1e-5)
    loc = dist.base_dist.base_dist.loc if hasattr(dist.base_dist, "base_dist") else dist.base_dist.loc
    loc.retain_grad()
    log_prob.sum().backward()
    torch.testing.assert_close(loc.grad, (td[PRE_TANH_KEY] - loc.detach()) / td["scale"] ** 2, atol=1e-3, rtol=1e-3)
    without, _ = agent.loss._log_probs(td)  # outside `scoring`: TorchRL's own re-score, far off
    assert (without.squeeze(-1) - td["action_log_prob"]).abs().max() > 100
