"""A2C: it learns InvertedPendulum, takes mu_phi and V(s) from SAC, gives mu_phi to CMA-ES, and resumes exactly.

Random policy, seed 0: InvertedPendulum-v5 eval return 7. This test's run (torch 2.13 CPU, scored every 2000 steps,
so its turns are 2000 steps): 7 -> 255 at 2000 on an AMD EPYC Zen 4 (AVX-512 kernels) and on a Zen 3 (AVX2), then
167 and 113 at 4000, the test's budget (8000 steps: 63 and 100). Scored every 4000 it read 297 at 4000 on another CPU
kind and 93 on the Zen 4: A2C is noisy and float sums differ by CPU kind, so the test asserts the best of its
scorings, as the PPO and CEM learning tests assert a best score. Its settings are tuned for this budget (rollouts of
16, log-std -1), not TorchRL's (recipes/a2c_hopper.yaml). On the Zen 3, seeds 0-3 read a best of 255, 188, 151, 64:
the threshold is one every seed tried clears.
"""

import pytest
import torch
from helpers import resumed_twin, seeded_pool, tiny_recipe, with_adam_moments
from tensordict import TensorDict

from chdrl.agents import AgentContext
from chdrl.agents.a2c import A2CAgent, A2CConfig
from chdrl.config import load_recipe, validate_recipe
from chdrl.coop import train
from chdrl.coop.transfer import PolicyTransferHook
from chdrl.core.runlog import RunLog


def test_a2c_learns_inverted_pendulum(tmp_path):
    raw = tiny_recipe(
        {"type": "a2c", "rollout_steps": 16, "pi_lr": 0.001, "vf_lr": 0.003, "log_std_init": -1.0},
        env="InvertedPendulum-v5",
        steps=4000,
        hidden=(64, 64),
        every=2000,
        episodes=5,
    )
    recipe = validate_recipe(raw)
    summary = train(recipe, RunLog(recipe, root=tmp_path), progress=False)
    print([(s, round(v, 1)) for s, v in summary["curve"]])  # pytest -s shows the curve
    assert summary["summed_steps"] == 4000  # 250 rollouts of 16 steps
    assert summary["curve"][0][1] < 20  # untrained
    assert summary["best_score"] > 50, summary["curve"]  # (every seed tried: seed 3's best is 64)


@pytest.fixture
def sac_a2c_cmaes():
    """The SAC-A2C-CMAES instance on Hopper with small networks."""
    recipe = load_recipe(
        "recipes/chdrl_sac_a2c_cmaes_hopper.yaml",
        ["network.hidden=[32,24]", "agents.a2c.rollout_steps=64", "agents.cmaes.pop_size=4"],
    )
    yield from seeded_pool(recipe, "sac", ["cmaes", "a2c", "sac"])


def _vec(module) -> torch.Tensor:
    return torch.nn.utils.parameters_to_vector(module.parameters()).detach().clone()


def test_sac_to_a2c_moves_mu_phi_and_value_and_resets_a2c_optimizers(sac_a2c_cmaes):
    pool, recipe = sac_a2c_cmaes
    sac, a2c, cmaes = pool.agents["sac"], pool.agents["a2c"], pool.agents["cmaes"]
    with_adam_moments(a2c)
    log_std_before = a2c.actor.module[0].module.log_std.detach().clone()
    a2c_scored = _vec(a2c.mean_policy)
    events = PolicyTransferHook(pool, recipe.coop.transfers, recipe.coop.gap).step(
        {"sac": 500.0, "a2c": 300.0, "cmaes": 100.0}
    )
    assert [(e.src, e.dst, e.member, e.value_copied) for e in events] == [
        ("sac", "a2c", None, True),
        ("sac", "cmaes", 0, False),
        ("a2c", "cmaes", 1, False),
    ]
    obs = torch.randn(64, 11)
    td = TensorDict({"observation": obs}, [64])
    with torch.no_grad():
        torch.testing.assert_close(a2c.mean_policy(obs), sac.mean_policy(obs), rtol=0, atol=0)
        torch.testing.assert_close(
            a2c.critic(td.clone())["state_value"], sac.value(td.clone())["state_value"], rtol=0, atol=0
        )
    assert not a2c.pi_optimizer.state and not a2c.vf_optimizer.state
    torch.testing.assert_close(a2c.actor.module[0].module.log_std, log_std_before)  # log-std stays with A2C
    # A2C's own scored policy reached CMA-ES's member 1 (sources are snapshotted before any transfer)
    torch.testing.assert_close(torch.from_numpy(cmaes.population[1]).float(), a2c_scored, rtol=0, atol=0)
    assert a2c.accepted_transfer and cmaes.accepted_transfer


def test_a2c_resumes_exactly():
    """state_dict -> a fresh agent (other initial weights) -> the same next actions and the same next update."""
    ctx = AgentContext(env_id="Pendulum-v1", seed=0, hidden=[16, 16])
    config = A2CConfig(rollout_steps=32)

    def next_rollout(agent):
        exps = list(agent.explore(32))  # one rollout and its update
        return exps[0].partial["action"], exps[0].info, agent.state_dict()

    a, b, (acts_a, info_a, after_a), (acts_b, info_b, after_b) = resumed_twin(
        lambda: A2CAgent("a2c", config, ctx),
        lambda agent: list(agent.explore(64)),  # two rollouts, two updates
        next_rollout,
    )
    torch.testing.assert_close(acts_a, acts_b, rtol=0, atol=0)
    assert info_a == info_b and a.updates == b.updates == 3
    for part in ("actor", "critic"):
        for key in after_a[part]:
            torch.testing.assert_close(after_a[part][key], after_b[part][key], rtol=0, atol=0, msg=f"{part}.{key}")
    assert after_a["pi_optimizer"]["state"].keys() == after_b["pi_optimizer"]["state"].keys()
    for a_state, b_state in zip(after_a["pi_optimizer"]["state"].values(), after_b["pi_optimizer"]["state"].values()):
        torch.testing.assert_close(a_state["exp_avg_sq"], b_state["exp_avg_sq"], rtol=0, atol=0)
    for agent in (a, b):
        agent.close()
