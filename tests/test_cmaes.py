"""CMA-ES (pycma): it learns InvertedPendulum, is seeded apart from numpy's global RNG, a transferred member is what
``tell`` receives, its best member moves out, and a checkpoint resumes the very same generations.

Random policy, seed 0: InvertedPendulum-v5 eval return 6; this test's run (torch 2.13 CPU): 6 -> 176 at 15012 steps
(seeds 1, 2: 198, 310 with 3 evaluation episodes). The budget is a cap: the scoring at 15012, past the 15000
steps, counts in no figure, so the best is of the scorings at 0, about 5000 and about 10000: seeds 1-3 read 80,
192, 121 on an AMD EPYC Zen 3, and the threshold is one every seed tried clears.
"""

import dataclasses

import numpy as np
import pytest
import torch
from helpers import checkpoint_roundtrip as _roundtrip
from helpers import tiny_recipe
from tensordict import TensorDict

from chdrl.agents import AgentContext
from chdrl.agents.cmaes import CMAESAgent, CMAESConfig
from chdrl.config import load_recipe, validate_recipe
from chdrl.config.schema import TransferEdge
from chdrl.coop import train
from chdrl.coop.pool import Pool
from chdrl.coop.transfer import PolicyTransferHook
from chdrl.core.runlog import RunLog
from chdrl.runtime.setup import build_agents

CTX = AgentContext(env_id="Pendulum-v1", seed=0, hidden=[8])  # 200-step episodes: one per member


def _agent(seed: int = 0, torch_seed: int = 0, **config) -> CMAESAgent:
    torch.manual_seed(torch_seed)
    return CMAESAgent("cmaes", CMAESConfig(pop_size=4, sigma_init=0.1, **config), dataclasses.replace(CTX, seed=seed))


def _play(agent, steps: int) -> list:
    return list(agent.explore(steps))


def test_cmaes_learns_inverted_pendulum(tmp_path):
    raw = tiny_recipe(
        {"type": "cmaes", "sigma_init": 0.1},
        env="InvertedPendulum-v5",
        steps=15000,
        hidden=(16,),
        every=5000,
        episodes=5,
    )
    recipe = validate_recipe(raw)
    summary = train(recipe, RunLog(recipe, root=tmp_path), progress=False)
    print([(s, round(v, 1)) for s, v in summary["curve"]])  # pytest -s shows the curve
    assert summary["summed_steps"] >= 15000  # whole episodes: it may overshoot by < one episode
    assert summary["curve"][0][1] < 20  # untrained
    assert summary["best_score"] > 60, summary["curve"]  # (every seed tried: seed 1's best is 80)


def test_seeded_by_its_own_stream_apart_from_numpy_global():
    np.random.seed(5)
    before = np.random.get_state()[1].copy()
    a = _agent()
    assert (
        np.random.get_state()[1] == before
    ).all()  # building it (pycma seeds np.random) left the global RNG as it was
    np.random.seed(123)  # another user of np.random in between
    b = _agent()
    for x, y in zip(a.population, b.population):
        np.testing.assert_array_equal(x, y)
    np.random.rand(7)
    _play(a, 800)  # a whole generation each: tell, and a new ask
    _play(b, 800)
    assert a.generations == b.generations == 1
    for x, y in zip(a.population, b.population):
        np.testing.assert_array_equal(x, y)
    other = _agent(seed=1)
    assert not np.array_equal(other.population[0], a.population[0])
    for agent in (a, b, other):
        agent.close()


def test_a_transferred_member_is_evaluated_and_told_in_its_slot():
    agent = _agent()
    _play(agent, 400)  # members 0 and 1 evaluated
    source = agent.new_mean_policy()
    params = TensorDict.from_module(source).detach().clone()
    agent.set_mean_policy(params, member=1)
    assert agent.fitness[1] is None  # re-evaluated before the generation is told
    torch.testing.assert_close(
        torch.nn.utils.parameters_to_vector(agent.member_policy(1).parameters()),
        torch.nn.utils.parameters_to_vector(source.parameters()),
        rtol=0,
        atol=0,
    )
    told, tell = [], agent.es.tell
    agent.es.tell = lambda solutions, values, **kw: (
        told.append((np.array(solutions), list(values))),
        tell(solutions, values, **kw),
    )[1]
    exps = _play(agent, 600)  # member 1 again, then 2 and 3: the generation is complete
    assert agent.generations == 1 and len(told) == 1
    solutions, values = told[0]
    injected = torch.nn.utils.parameters_to_vector(source.parameters()).detach().double().numpy()
    np.testing.assert_array_equal(solutions[1], injected)  # pycma's tell got the transferred vector in slot 1
    assert values[1] == -float(exps[0].episodes[0]["next", "reward"].sum())  # told its own (negated) return
    best = solutions[int(np.argmin(values))]  # the reported policy: the best member of the generation told
    np.testing.assert_array_equal(
        torch.nn.utils.parameters_to_vector(agent.mean_policy.parameters()).detach().double().numpy(),
        best.astype(np.float32).astype(np.float64),
    )


def test_best_member_moves_out_to_a2c_without_a_value():
    recipe = load_recipe(
        "recipes/chdrl_sac_a2c_cmaes_hopper.yaml",
        ["network.hidden=[8]", "agents.a2c.rollout_steps=32", "agents.cmaes.pop_size=4"],
    )
    torch.manual_seed(0)
    agents = build_agents(recipe)
    cmaes, a2c = agents["cmaes"], agents["a2c"]
    for _ in a2c.explore(32):  # one rollout + update: A2C's Adam now has moments
        pass
    assert a2c.pi_optimizer.state and a2c.vf_optimizer.state
    critic_before = TensorDict.from_module(a2c.critic).detach().clone()
    while cmaes.generations == 0:  # a generation: the reported policy is its best member
        _play(cmaes, 1)
    pool = Pool(agents, "sac", ["cmaes", "a2c", "sac"])
    events = PolicyTransferHook(pool, [TransferEdge(src="cmaes", dst="a2c")], gap=0.0).step(
        {"cmaes": 1.0, "a2c": 0.0, "sac": 0.0}
    )
    assert [(e.src, e.dst, e.value_copied) for e in events] == [("cmaes", "a2c", False)]
    obs = torch.randn(16, 11)
    with torch.no_grad():
        torch.testing.assert_close(a2c.mean_policy(obs), cmaes.mean_policy(obs), rtol=0, atol=0)
    assert (TensorDict.from_module(a2c.critic) == critic_before).all()  # CMA-ES has no V(s)
    assert not a2c.pi_optimizer.state and not a2c.vf_optimizer.state
    assert not a2c.accepted_transfer  # CMA-ES is not the global agent
    for agent in agents.values():
        agent.close()


@pytest.mark.parametrize("diagonal", [True, False], ids=["sep_cma", "full_cma"])
def test_cmaes_resumes_exactly(diagonal):
    """state_dict -> a fresh agent (other seed, other global numpy state) -> the same episodes and generations."""
    a = _agent(diagonal=diagonal)
    _play(a, 1200)  # generation 1 told, members 0 and 1 of generation 2 evaluated
    state = _roundtrip(a.state_dict())
    b = _agent(seed=1, torch_seed=1, diagonal=diagonal)
    np.random.seed(77)
    b.load_state_dict(state)
    np.random.seed(78)
    exps_a, exps_b = _play(a, 1000), _play(b, 1000)  # the rest of generation 2, then 3 members of generation 3
    assert a.generations == b.generations == 2
    for x, y in zip(exps_a, exps_b):
        torch.testing.assert_close(x.episodes[0]["action"], y.episodes[0]["action"], rtol=0, atol=0)
        assert x.info == y.info
    for x, y in zip(a.population, b.population):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a.es.mean, b.es.mean)
    assert a.es.sigma == b.es.sigma and a.fitness == b.fitness
    obs = torch.randn(16, 3)
    with torch.no_grad():
        torch.testing.assert_close(a.mean_policy(obs), b.mean_policy(obs), rtol=0, atol=0)
    for agent in (a, b):
        agent.close()


def test_default_first_generation_has_cems_spread():
    """CEM's ``sigma_init`` is a variance (CEM-RL's sepCEM), pycma's ``sigma0`` a std: the defaults give both
    population agents the same first-generation spread around mu_phi, a std of sqrt(1e-3) per parameter (a
    CMA-ES at sigma0 = 1e-3 would start 32x narrower and stay near mu_phi at the paper's budgets)."""
    from chdrl.agents.cem import CEMAgent, CEMConfig

    ctx = dataclasses.replace(CTX, hidden=[64, 64])
    torch.manual_seed(0)
    cmaes = CMAESAgent("cmaes", CMAESConfig(), ctx)
    torch.manual_seed(0)
    cem = CEMAgent("cem", CEMConfig(), ctx)
    spread = {
        "cmaes": np.std(np.stack(cmaes.population) - cmaes.es.mean),
        "cem": float((cem.population - cem.mu).std()),
    }
    for std in spread.values():
        assert std == pytest.approx(1e-3**0.5, rel=0.05), spread
