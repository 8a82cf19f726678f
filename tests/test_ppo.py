"""PPO's critic target: the discounted reward-to-go (the reference's SpinningUp buffer), or GAE's lambda-return."""

import torch
from helpers import tiny_recipe

from chdrl.agents.ppo import PPOAgent
from chdrl.config import validate_recipe
from chdrl.runtime.setup import agent_context


def _agent(**extra) -> PPOAgent:
    raw = tiny_recipe(
        {"type": "ppo", "rollout_steps": 300, "epochs": 1, "value_epochs": 1, **extra},
        eval={"episodes": 1, "every": 300, "max_episode_steps": 120},
    )  # 120-step episodes
    recipe = validate_recipe(raw)
    torch.manual_seed(0)
    return PPOAgent("ppo", recipe.agents["ppo"], agent_context(recipe))


def _rollout(agent: PPOAgent):
    agent.collector.reset()
    return next(iter(agent.collector)).reshape(-1)


def _reward_to_go_by_hand(agent: PPOAgent, rollout) -> torch.Tensor:
    """SpinningUp's finish_path: G_t = r_t + gamma G_{t+1} inside an episode; at an episode end, 0 after a
    termination and V(s_{t+1}) after a truncation (time limit) or the rollout's cut."""
    gamma = agent.config.gamma
    with torch.no_grad():
        v_next = agent.critic(rollout["next"].clone())["state_value"].squeeze(-1)
    r = rollout["next", "reward"].squeeze(-1)
    done = rollout["next", "done"].squeeze(-1)
    term = rollout["next", "terminated"].squeeze(-1)
    out = torch.zeros_like(r)
    g = None
    for t in reversed(range(r.shape[0])):
        if t == r.shape[0] - 1 or done[t]:
            bootstrap = torch.zeros(()) if term[t] else v_next[t]
        else:
            bootstrap = g
        g = r[t] + gamma * bootstrap
        out[t] = g
    return out


def test_critic_target_is_the_discounted_reward_to_go():
    agent = _agent()
    rollout = _rollout(agent)
    assert rollout["next", "truncated"].any(), "the test needs an episode cut by the time limit inside the rollout"
    with torch.no_grad():
        agent.advantage(rollout)
        lam_return = rollout["value_target"].clone()
        rollout.set("value_target", agent.reward_to_go(rollout.copy())["value_target"])
    got = rollout["value_target"].squeeze(-1)
    torch.testing.assert_close(got, _reward_to_go_by_hand(agent, rollout), rtol=1e-4, atol=1e-3)
    assert not torch.allclose(got, lam_return.squeeze(-1), atol=1e-2)  # not GAE's lambda-return (lam 0.97)


def test_update_regresses_the_critic_on_the_configured_target():
    """The loss module sees the reward-to-go by default and GAE's lambda-return with value_target: lambda_return."""
    seen = {}
    for target in ("reward_to_go", "lambda_return"):
        agent = _agent(value_target=target)
        rollout = _rollout(agent)
        original = agent.loss.forward

        def spy(td, _orig=original, _t=target):
            seen.setdefault(_t, td["value_target"].clone())
            return _orig(td)

        agent.loss.forward = spy
        want = _reward_to_go_by_hand(agent, rollout) if target == "reward_to_go" else None  # critic before the update
        agent.update(rollout.clone())
        if want is not None:
            torch.testing.assert_close(seen[target].squeeze(-1), want, rtol=1e-4, atol=1e-3)
    assert not torch.allclose(seen["reward_to_go"], seen["lambda_return"], atol=1e-2)
