"""TD3: it learns InvertedPendulum, gives and takes mu_phi (and has no V to give), and resumes exactly from a
checkpoint.

This test's run (torch 2.13 CPU, AMD EPYC Zen 3), InvertedPendulum-v5 at 2500 steps, scored every 500: untrained
4-10 -> 66, 62, 51, 62, 44 for seeds 0-4 (best 99, 72, 61, 123, 51): every seed tried clears the threshold,
since another CPU kind's rounding makes another trajectory of a seed. On Pendulum-v1 at 3000 steps (lr 0.002)
TD3 reached -264, -1443, -267, -220, -400 for seeds 0-4, a swing-up found or not.
"""

import pytest
import torch
from helpers import resumed_twin, seeded_pool, tiny_recipe, with_adam_moments
from tensordict import TensorDict

from chdrl.agents import AgentContext
from chdrl.agents.td3 import TD3Agent, TD3Config
from chdrl.config import load_recipe, validate_recipe
from chdrl.config.schema import TransferEdge
from chdrl.coop import train
from chdrl.coop.transfer import PolicyTransferHook
from chdrl.core.runlog import RunLog
from chdrl.nets import squash

KEYS = ("observation", "action", ("next", "observation"), ("next", "reward"), ("next", "done"), ("next", "terminated"))


def _vec(module) -> torch.Tensor:
    return torch.nn.utils.parameters_to_vector(module.parameters()).detach().clone()


def _transitions(agent, n: int):
    """``n``-odd env steps of ``agent`` as one flat batch of the memory's keys."""
    parts = []
    for exp in agent.explore(n):
        parts += exp.episodes + ([exp.partial] if exp.partial is not None else [])
    return torch.cat([p.select(*KEYS) for p in parts])


def test_td3_learns_inverted_pendulum(tmp_path):
    raw = tiny_recipe(
        {"type": "td3", "random_steps": 500, "update_after": 250, "batch_size": 128, "polyak": 0.99},
        env="InvertedPendulum-v5",
        steps=2500,
        hidden=(64, 64),
        every=500,  # (each scoring ends a turn, and a turn starts fresh episodes: the seeds were tried so)
        episodes=5,
    )
    recipe = validate_recipe(raw)
    summary = train(recipe, RunLog(recipe, root=tmp_path), progress=False)
    print([(s, round(v, 1)) for s, v in summary["curve"]])  # pytest -s shows the curve
    assert summary["global_updates"] == 2500 - 250  # one per env step past update_after
    assert summary["curve"][0][1] < 20  # untrained
    assert summary["final_score"] > 30, summary["curve"]


@pytest.fixture
def tpc():
    """The TPC instance (TD3 global, PPO, CEM) on Hopper with small networks."""
    recipe = load_recipe(
        "recipes/chdrl_tpc_hopper.yaml",
        [
            "network.hidden=[32,24]",
            "agents.td3.random_steps=20",
            "agents.td3.batch_size=16",
            "agents.ppo.rollout_steps=64",
            "agents.ppo.epochs=2",
            "agents.ppo.value_epochs=2",
        ],
    )
    yield from seeded_pool(recipe, "td3", ["cem", "ppo", "td3"])


def test_td3_to_ppo_and_cem_moves_mu_phi_only(tpc):
    pool, recipe = tpc
    td3, ppo, cem = pool.agents["td3"], pool.agents["ppo"], pool.agents["cem"]
    with_adam_moments(ppo)
    critic_before = TensorDict.from_module(ppo.critic).detach().clone()
    ppo_scored = _vec(ppo.mean_policy)
    assert not td3.has_value and td3.value_params() is None
    events = PolicyTransferHook(pool, recipe.coop.transfers, recipe.coop.gap).step(
        {"td3": 500.0, "ppo": 300.0, "cem": 100.0}
    )
    assert [(e.src, e.dst, e.member, e.value_copied) for e in events] == [
        ("td3", "ppo", None, False),
        ("td3", "cem", 0, False),
        ("ppo", "cem", 1, False),
    ]
    obs = torch.randn(64, 11)
    with torch.no_grad():
        torch.testing.assert_close(ppo.mean_policy(obs), td3.mean_policy(obs), rtol=0, atol=0)
    assert (TensorDict.from_module(ppo.critic) == critic_before).all()  # no V came from TD3
    assert not ppo.pi_optimizer.state and not ppo.vf_optimizer.state
    torch.testing.assert_close(cem.population[0], _vec(td3.mean_policy), rtol=0, atol=0)
    torch.testing.assert_close(cem.population[1], ppo_scored, rtol=0, atol=0)
    assert ppo.accepted_transfer and cem.accepted_transfer


def test_mu_phi_into_td3_re_initialises_its_actor_target_and_optimizers(tpc):
    pool, _ = tpc
    td3, ppo = pool.agents["td3"], pool.agents["ppo"]
    batch = _transitions(td3, 40)
    for i in range(2):  # a critic step, then a critic + actor step: both optimizers have moments
        td3.learn(batch[16 * i : 16 * (i + 1)])
    assert td3.actor_optimizer.state and td3.critic_optimizer.state
    PolicyTransferHook(pool, [TransferEdge(src="ppo", dst="td3")], gap="always").step({"ppo": 0.0, "td3": 0.0})
    obs = torch.randn(64, 11)
    with torch.no_grad():
        torch.testing.assert_close(td3.mean_policy(obs), ppo.mean_policy(obs), rtol=0, atol=0)
        acted = td3.actor(TensorDict({"observation": obs}, [64]))["action"]  # TD3's deterministic action
        space = td3.action_spec.space
        torch.testing.assert_close(acted, squash(ppo.mean_policy(obs), space.low, space.high), rtol=0, atol=0)
    loss = td3.loss
    assert (loss.target_actor_network_params.data == loss.actor_network_params.data).all()
    assert not td3.actor_optimizer.state and not td3.critic_optimizer.state
    assert not td3.accepted_transfer  # only the global agent's transfers open the local memory


def test_td3_resumes_exactly():
    """state_dict -> a fresh agent (other initial weights) -> the same next actions and the same next update."""
    ctx = AgentContext(env_id="Pendulum-v1", seed=0, hidden=[16, 16])
    config = TD3Config(random_steps=50, batch_size=16)
    batches = []

    def advance(agent):
        batches.append(_transitions(agent, 150))  # 50 random steps, then the noisy actor
        for i in range(3):  # the 4th update is a delayed actor step
            agent.learn(batches[0][16 * i : 16 * (i + 1)])

    def next_steps(agent):
        actions = _transitions(agent, 60)["action"]
        agent.learn(batches[0][:16])
        return actions, agent.loss.state_dict()

    a, b, (acts_a, loss_a), (acts_b, loss_b) = resumed_twin(lambda: TD3Agent("td3", config, ctx), advance, next_steps)
    torch.testing.assert_close(acts_a, acts_b, rtol=0, atol=0)
    assert loss_a.keys() == loss_b.keys()
    for key in loss_a:
        torch.testing.assert_close(loss_a[key], loss_b[key], rtol=0, atol=0, msg=key)
    assert a.updates == b.updates == 4 and "loss_actor" in b.losses()
    for agent in (a, b):
        agent.close()
