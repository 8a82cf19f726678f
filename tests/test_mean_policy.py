"""mu_phi is structurally identical in every agent, and every agent acts as squash(mu_phi(s))."""

import torch
from helpers import tiny_recipe
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from chdrl.agents import build_agent
from chdrl.config import validate_recipe
from chdrl.runtime.setup import agent_context


def _agents(env="Hopper-v5"):
    raw = tiny_recipe({"type": "sac"}, env=env, hidden=(64, 48))
    raw["agents"] = {"sac": {"type": "sac"}, "ppo": {"type": "ppo"}, "cem": {"type": "cem"}}
    raw["coop"] = {"transfers": [{"src": "sac", "dst": "ppo"}, {"src": "sac", "dst": "cem", "member": 0}]}
    recipe = validate_recipe(raw)
    return {n: build_agent(n, c, agent_context(recipe, i)) for i, (n, c) in enumerate(recipe.agents.items())}


def test_sac_and_ppo_share_mu_phi_structure():
    agents = _agents()
    sac_mu = {k: v.shape for k, v in agents["sac"].mean_policy.named_parameters()}
    ppo_mu = {k: v.shape for k, v in agents["ppo"].mean_policy.named_parameters()}
    cem_mu = {k: v.shape for k, v in agents["cem"].mean_policy.named_parameters()}
    assert sac_mu == ppo_mu == cem_mu
    assert sac_mu["trunk.0.weight"] == (64, 11) and sac_mu["mean.weight"] == (3, 48)
    # and the actors really contain it (mu_phi is a submodule of each actor, not a copy)
    for name in ("sac", "ppo"):
        actor_params = dict(agents[name].actor.named_parameters())
        for key in sac_mu:
            assert any(k.endswith(f"mu_phi.{key}") for k in actor_params), (name, key)


def test_deterministic_actions_are_squashed_mu_phi():
    agents = _agents()
    obs = torch.randn(32, 11)
    for name in ("sac", "ppo"):
        a = agents[name]
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            act = a.actor(TensorDict({"observation": obs}, [32]))["action"]
        torch.testing.assert_close(act, torch.tanh(a.mean_policy(obs)))  # Hopper's bounds are [-1, 1]
    cem = agents["cem"]
    member = cem.member_policy(3)
    with torch.no_grad():
        from torch.nn.utils import vector_to_parameters

        vector_to_parameters(cem.population[3], cem._worker.parameters())
        act = cem.policy(TensorDict({"observation": obs}, [32]))["action"]
        torch.testing.assert_close(act, torch.tanh(member(obs)))


def test_squash_respects_non_unit_bounds():
    agents = _agents(env="Pendulum-v1")  # actions in [-2, 2]
    a = agents["sac"]
    obs = torch.randn(16, 3)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        act = a.actor(TensorDict({"observation": obs}, [16]))["action"]
    torch.testing.assert_close(act, 2 * torch.tanh(a.mean_policy(obs)))


def test_mean_policy_round_trip_between_agents():
    agents = _agents()
    params = agents["sac"].get_mean_policy()
    agents["ppo"].set_mean_policy(params)
    obs = torch.randn(8, 11)
    with torch.no_grad():
        torch.testing.assert_close(agents["ppo"].mean_policy(obs), agents["sac"].mean_policy(obs))
    # PPO's optimizer still holds PPO's own parameter objects (copied in place, not swapped)
    opt_ids = {id(p) for g in agents["ppo"].pi_optimizer.param_groups for p in g["params"]}
    assert all(id(p) in opt_ids for p in agents["ppo"].mean_policy.parameters())
