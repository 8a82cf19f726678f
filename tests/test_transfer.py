"""Cooperative exploration: what moves, when, and only when the scores call for it."""

import pytest
import torch
from tensordict import TensorDict

from chdrl.config import load_recipe
from chdrl.coop.pool import Pool
from chdrl.coop.trainer_hook import ITERATION_SCORES
from chdrl.coop.transfer import PolicyTransferHook
from chdrl.runtime.setup import build_agents

RECIPE = "recipes/cspc_hopper.yaml"


@pytest.fixture
def pool():
    recipe = load_recipe(
        RECIPE,
        ["network.hidden=[32,24]", "agents.ppo.rollout_steps=64", "agents.ppo.epochs=2", "agents.ppo.value_epochs=2"],
    )
    torch.manual_seed(0)
    agents = build_agents(recipe)
    yield Pool(agents, "sac", ["cem", "ppo", "sac"]), recipe
    for a in agents.values():
        a.close()


def _hook(pool_recipe, gap=None):
    pool, recipe = pool_recipe
    return PolicyTransferHook(pool, recipe.coop.transfers, recipe.coop.gap if gap is None else gap)


def _vec(module):
    return torch.nn.utils.parameters_to_vector(module.parameters()).detach().clone()


def test_sac_to_ppo_moves_mu_phi_and_value_and_resets_ppo_optimizer(pool):
    p, _ = pool
    sac, ppo = p.agents["sac"], p.agents["ppo"]
    for _ in ppo.explore(64):  # one rollout + update: PPO's Adam now has moments
        pass
    assert ppo.pi_optimizer.state and ppo.vf_optimizer.state
    log_std_before = ppo.actor.module[0].module.log_std.detach().clone()
    events = _hook(pool).step({"sac": 500.0, "ppo": 300.0, "cem": 100.0})
    assert [(e.src, e.dst, e.member) for e in events] == [("sac", "ppo", None), ("sac", "cem", 0), ("ppo", "cem", 1)]
    obs = torch.randn(64, 11)
    with torch.no_grad():
        torch.testing.assert_close(ppo.mean_policy(obs), sac.mean_policy(obs), rtol=0, atol=0)
        td = TensorDict({"observation": obs}, [64])
        torch.testing.assert_close(
            ppo.critic(td.clone())["state_value"], sac.value(td.clone())["state_value"], rtol=0, atol=0
        )
    assert not ppo.pi_optimizer.state and not ppo.vf_optimizer.state
    torch.testing.assert_close(ppo.actor.module[0].module.log_std, log_std_before)  # log-std stays with PPO
    assert ppo.accepted_transfer and p.agents["cem"].accepted_transfer
    assert events[0].value_copied and not events[1].value_copied


def test_cem_members_0_and_1_take_sac_and_ppo_policies(pool):
    p, _ = pool
    sac, ppo, cem = p.agents["sac"], p.agents["ppo"], p.agents["cem"]
    ppo_scored = _vec(ppo.mean_policy)  # PPO's policy as it was scored, before SAC's reaches it
    cem_mean = cem.mu.clone()
    others = cem.population[2:].clone()
    _hook(pool).step({"sac": 500.0, "ppo": 300.0, "cem": 100.0})
    torch.testing.assert_close(cem.population[0], _vec(sac.mean_policy), rtol=0, atol=0)
    torch.testing.assert_close(cem.population[1], ppo_scored, rtol=0, atol=0)
    torch.testing.assert_close(cem.population[2:], others)  # other members and the mean untouched
    torch.testing.assert_close(cem.mu, cem_mean)
    assert cem.fitness[0] is None and cem.fitness[1] is None  # re-evaluated before the next CEM update


def test_no_transfer_when_gap_not_above_f(pool):
    p, _ = pool
    before = _vec(p.agents["ppo"].mean_policy)
    events = _hook(pool).step({"sac": 200.0, "ppo": 100.0, "cem": 150.0})  # gaps 100, 50, -50 with f = 100
    assert events == []
    torch.testing.assert_close(_vec(p.agents["ppo"].mean_policy), before, rtol=0, atol=0)
    assert not p.agents["ppo"].accepted_transfer


def test_ppo_to_cem_alone_does_not_open_local_memory(pool):
    p, _ = pool
    events = _hook(pool).step({"sac": 0.0, "ppo": 300.0, "cem": 100.0})
    assert [(e.src, e.dst) for e in events] == [("ppo", "cem")]
    assert not p.agents["cem"].accepted_transfer  # A_c is set only by the global agent's transfer


def _batch(scores=None):
    """A batch as the Trainer hands it to the post_steps_log hooks; ``scores``: the iteration's, to act on."""
    batch = TensorDict(batch_size=[1])
    if scores is not None:
        batch.set_non_tensor(ITERATION_SCORES, dict(scores))
    return batch


def test_transfer_acts_only_on_a_batch_that_carries_an_iterations_scores(pool):
    p, _ = pool
    hook = PolicyTransferHook(p, pool[1].coop.transfers, 100.0)
    p.scores = {"sac": 500.0, "ppo": 100.0, "cem": 450.0}
    hook(_batch())  # no iteration scored in this batch: nothing, whatever the pool's scores
    assert hook.events == []
    hook(_batch(p.scores))
    assert [(e.src, e.dst) for e in hook.events] == [("sac", "ppo")]
    hook(_batch())  # the next batch of the same iteration: no repeat
    p.scores = {"sac": 520.0, "ppo": 480.0, "cem": 470.0}  # next iteration: no gap > f
    marker = torch.full_like(p.agents["cem"].population[0], 0.123)
    p.agents["cem"].population[0] = marker
    hook(_batch(p.scores))
    assert len(hook.events) == 1
    torch.testing.assert_close(p.agents["cem"].population[0], marker)  # no stale SAC push into CEM


def test_gap_always_transfers_everything(pool):
    events = _hook(pool, gap="always").step({"sac": 0.0, "ppo": 0.0, "cem": 0.0})
    assert len(events) == 3


def test_the_hook_needs_no_pool_and_no_agent_stack(tmp_path):
    """A TorchRL user's two policies (TorchRLPolicy: a module and its optimizer), a scores callable, the gap f:
    the transfer fires past the gap and not below it. (That importing the hook loads no chdrl agent is an
    import-linter contract in pyproject.toml, checked by tests/test_layers.py.)"""
    import torch

    from chdrl.coop.transfer import PolicyTransferHook, TorchRLPolicy

    torch.manual_seed(0)
    nets = {name: torch.nn.Linear(3, 2) for name in ("lead", "follow")}
    opts = {name: torch.optim.Adam(net.parameters()) for name, net in nets.items()}
    for opt, net in zip(opts.values(), nets.values()):
        net(torch.ones(1, 3)).sum().backward()
        opt.step()
    agents = {name: TorchRLPolicy(nets[name], opts[name]) for name in nets}
    scores = {"lead": 50.0, "follow": 0.0}
    events = []
    hook = PolicyTransferHook(
        agents,
        [("lead", "follow")],
        gap=100.0,
        scores=lambda batch: scores,
        global_agent="lead",
        on_event=events.append,
    )
    hook(None)  # a gap of 50 < f = 100: nothing moves
    assert events == [] and not torch.equal(nets["lead"].weight, nets["follow"].weight)
    scores["lead"] = 150.0
    hook(None)
    assert [(e.src, e.dst, e.score_gap) for e in events] == [("lead", "follow", 150.0)]
    assert torch.equal(nets["lead"].weight, nets["follow"].weight) and torch.equal(
        nets["lead"].bias, nets["follow"].bias
    )
    assert not opts["follow"].state and opts["lead"].state  # the receiver's Adam moments were reset
    assert agents["follow"].accepted_transfer  # from the global agent: the memory rule's flag
    with pytest.raises(ValueError, match="no agent named 'nobody'"):
        PolicyTransferHook(agents, [("lead", "nobody")], gap=1.0)


def _two(shapes=((3, 2), (3, 2))):
    from chdrl.coop.transfer import TorchRLPolicy

    torch.manual_seed(0)
    return {name: TorchRLPolicy(torch.nn.Linear(*shape)) for name, shape in zip(("a", "b"), shapes)}


@pytest.mark.parametrize(
    "gap,error,words",
    [
        (-50.0, ValueError, ">= 0"),
        (float("nan"), ValueError, "finite"),
        (float("inf"), ValueError, "finite"),
        ("50", TypeError, "number"),
        (True, TypeError, "number"),
    ],
)
def test_a_gap_that_is_negative_nan_or_not_a_number_is_refused_at_construction(gap, error, words):
    """f < 0 with equal scores fired a -> b and b -> a, swapping the policies; NaN never fired, silently."""
    with pytest.raises(error, match=words) as info:
        PolicyTransferHook(_two(), [("a", "b")], gap=gap)
    assert "\n" not in str(info.value) and "gap" in str(info.value)


@pytest.mark.parametrize(
    "edge,error,words",
    [
        (("a", "a"), ValueError, "itself"),
        (("a", "b", -1), TypeError, "member"),
        (("a", "b", "0"), TypeError, "member"),
        (("a",), ValueError, "expected"),
        ({"src": "a", "dest": "b"}, ValueError, "expected"),
        ("a->b", TypeError, "expected"),
        (("a", 1), TypeError, "names"),
    ],
)
def test_an_edge_of_no_documented_form_or_a_self_edge_is_refused(edge, error, words):
    with pytest.raises(error, match=words) as info:
        PolicyTransferHook(_two(), [edge], gap=1.0)
    assert "\n" not in str(info.value)


def test_a_three_tuple_names_the_member_as_documented():
    hook = PolicyTransferHook(_two(), [("a", "b", 0)], gap=1.0)
    assert (hook.edges[0].member, hook.edges[0].value) == (0, True)


def test_a_plain_module_is_refused_at_construction_not_at_the_first_transfer():
    with pytest.raises(TypeError, match="not Transferable.*TorchRLPolicy"):
        PolicyTransferHook({"a": torch.nn.Linear(3, 2), "b": torch.nn.Linear(3, 2)}, [("a", "b")], gap=1.0)


def test_mismatched_architectures_are_refused_at_construction():
    with pytest.raises(ValueError, match="does not fit.*weight.*network.hidden"):
        PolicyTransferHook(_two(((3, 2), (4, 2))), [("a", "b")], gap=1.0)


@pytest.mark.parametrize(
    "scores,error,words",
    [
        ({"a": 5.0}, ValueError, "no score for agent 'b'"),
        ([("a", 5.0), ("b", 1.0)], TypeError, "a mapping"),
        ({"a": float("nan"), "b": 0.0}, ValueError, "finite"),
        ({"a": "high", "b": 0.0}, TypeError, "not a number"),
    ],
)
def test_scores_are_checked_for_every_agent_an_edge_names(scores, error, words):
    hook = PolicyTransferHook(_two(), [("a", "b")], gap=1.0, scores=lambda batch: scores)
    with pytest.raises(error, match=words) as info:
        hook(None)
    assert "\n" not in str(info.value)
    hook = PolicyTransferHook(_two(), [("a", "b")], gap=1.0)
    with pytest.raises(error, match=words):
        hook.step(scores)


def test_gap_always_fires_every_arrow_whatever_the_scores():
    events = PolicyTransferHook(_two(), [("a", "b")], gap="always").step({"a": -5.0, "b": 10.0})
    assert [(e.src, e.dst) for e in events] == [("a", "b")]
