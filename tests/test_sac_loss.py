"""The lean SAC loss computes what TorchRL's SACLoss computes: same losses, same gradients, same targets."""

import pytest
import torch
from helpers import tiny_recipe
from tensordict import TensorDict

from chdrl.agents.sac import SACAgent
from chdrl.agents.sac_loss import EnsembleMLP, LeanSACLoss
from chdrl.config import validate_recipe
from chdrl.nets import action_value
from chdrl.runtime.setup import agent_context


def _agent(variant: str, hidden=(64, 64), **extra) -> SACAgent:
    """A Hopper-v5 SAC agent built from seed 0 (the lean impl unless ``impl`` says otherwise)."""
    recipe = validate_recipe(tiny_recipe({"type": "sac", "variant": variant, **extra}, env="Hopper-v5", hidden=hidden))
    torch.manual_seed(0)
    return SACAgent("sac", recipe.agents["sac"], agent_context(recipe))


def _torchrl_agent(variant: str, hidden=(64, 64), **extra) -> SACAgent:
    """TorchRL's SACLoss; its V variant trains each Q on half the batch, so ``q_batch: halves``."""
    return _agent(variant, hidden, impl="torchrl", q_batch="halves", **extra)


def _mlps(agent: SACAgent, stacked_params) -> list:
    """Two plain Q MLPs holding TorchRL's stacked [2, ...] Q parameters."""
    qnets = [action_value(agent.obs_dim, agent.act_dim, agent.hidden, "relu").module for _ in range(2)]
    for i, q in enumerate(qnets):
        stacked_params[i]["module"].data.clone().to_module(q)
    return qnets


def _as_torchrl(ensemble: EnsembleMLP, mlp, attr: str = "data") -> dict[str, torch.Tensor]:
    """The ensemble's weights (or grads) in TorchRL's stacked layout: {"0.weight": [2, out, in], ...}."""
    linear = [j for j, layer in enumerate(mlp) if isinstance(layer, torch.nn.Linear)]
    out = {}
    for i, j in enumerate(linear):
        out[f"{j}.weight"] = getattr(ensemble.weights[i], attr).transpose(1, 2)
        out[f"{j}.bias"] = getattr(ensemble.biases[i], attr).squeeze(1)
    return out


def _lean_twin(agent: SACAgent) -> LeanSACLoss:
    """A LeanSACLoss on the TorchRL loss's own actor and V, with Q nets (and targets) holding its Q params."""
    ref, cfg = agent.loss, agent.config
    qnets = _mlps(agent, ref.qvalue_network_params)
    value = agent.value.module if agent.value is not None else None
    lean = LeanSACLoss(
        agent.actor.module[0].module,
        qnets,
        value,
        action_low=agent.action_spec.space.low,
        action_high=agent.action_spec.space.high,
        gamma=cfg.gamma,
        alpha_init=cfg.alpha,
        fixed_alpha=not cfg.auto_alpha,
        polyak=cfg.polyak,
        q_batch="halves",
    )
    if value is not None:
        ref.target_value_network_params["module"].data.clone().to_module(lean.target_value_net)
    else:
        lean.target_qvalue.load_state_dict(EnsembleMLP(_mlps(agent, ref.target_qvalue_network_params)).state_dict())
    return lean


def _batch(agent: SACAgent, n: int = 64) -> TensorDict:
    g = torch.Generator().manual_seed(1)
    term = torch.rand(n, 1, generator=g) < 0.2
    return TensorDict(
        {
            "observation": torch.randn(n, agent.obs_dim, generator=g),
            "action": torch.rand(n, agent.act_dim, generator=g) * 2 - 1,
            "next": {
                "observation": torch.randn(n, agent.obs_dim, generator=g),
                "reward": torch.randn(n, 1, generator=g),
                "terminated": term,
                "done": term,
            },
        },
        [n],
    )


def _losses_and_grads(loss_module, batch, params: dict[str, torch.Tensor]):
    for p in params.values():
        p.grad = None
    torch.manual_seed(7)
    out = loss_module(batch.clone())
    total = sum(out[k] for k in out.keys() if k.startswith("loss_"))
    total.backward()
    return (
        {k: out[k].detach().clone() for k in out.keys()},
        {name: p.grad.clone() for name, p in params.items() if p.grad is not None},
    )


@pytest.mark.parametrize("variant", ["value", "twin_q"])
@pytest.mark.parametrize("auto_alpha, hidden", [(False, (64, 64)), (True, (64, 64)), (False, (400, 300))])
def test_lean_loss_matches_torchrl_sacloss(variant, auto_alpha, hidden):
    agent = _torchrl_agent(variant, hidden, auto_alpha=auto_alpha)
    lean, ref, batch = _lean_twin(agent), agent.loss, _batch(agent)
    # the parameters both losses train: actor, V (shared modules), log_alpha, and Q (stacked in TorchRL)
    shared = {f"actor.{n}": p for n, p in agent.actor.named_parameters()}
    if agent.value is not None:
        shared.update({f"value.{n}": p for n, p in agent.value.named_parameters()})
    ref_params = {**shared, **{f"q.{k}": v for k, v in ref.qvalue_network_params["module"].flatten_keys(".").items()}}
    if auto_alpha:
        ref_params["log_alpha"] = ref.log_alpha
    lean_params = {**shared, **{f"q.{n}": p for n, p in lean.qvalue.named_parameters()}}
    if auto_alpha:
        lean_params["log_alpha"] = lean.log_alpha

    ref_out, ref_grads = _losses_and_grads(ref, batch, ref_params)
    lean_out, lean_grads = _losses_and_grads(lean, batch, lean_params)
    keys = ["loss_actor", "loss_qvalue", "loss_alpha", "alpha", "entropy"] + (
        ["loss_value"] if variant == "value" else []
    )
    for k in keys:
        torch.testing.assert_close(lean_out[k], ref_out[k], rtol=1e-5, atol=1e-5, msg=k)
    lean_q_grads = _as_torchrl(lean.qvalue, _mlps(agent, ref.qvalue_network_params)[0], "grad")
    for name, g in ref_grads.items():
        got = lean_q_grads[name[2:]] if name.startswith("q.") else lean_grads[name]
        torch.testing.assert_close(got, g, rtol=1e-4, atol=1e-6, msg=name)
    assert any(g.abs().sum() > 0 for g in lean_grads.values())
    assert ("log_alpha" in lean_grads) == auto_alpha


@pytest.mark.parametrize("variant", ["value", "twin_q"])
def test_lean_target_update_matches_soft_update(variant):
    from torchrl.objectives import SoftUpdate

    agent = _torchrl_agent(variant)
    lean, ref = _lean_twin(agent), agent.loss
    soft_update = SoftUpdate(ref, eps=agent.config.polyak)  # (its constructor copies online into target)
    with torch.no_grad():  # move the online nets away from their targets
        online = {id(p): p for p in list(ref.parameters()) + list(lean.parameters()) if p.requires_grad}
        for p in online.values():
            p.add_(0.1)
    soft_update.step()
    lean.update_targets()
    if variant == "value":
        got = TensorDict.from_module(lean.target_value_net)
        torch.testing.assert_close(got.to_dict(), ref.target_value_network_params["module"].data.to_dict())
    else:
        want = ref.target_qvalue_network_params["module"].data.flatten_keys(".").to_dict()
        got = _as_torchrl(lean.target_qvalue, _mlps(agent, ref.qvalue_network_params)[0])
        torch.testing.assert_close(got, want)
    target = next(iter(lean.target_value_net.parameters() if variant == "value" else lean.target_qvalue.parameters()))
    assert not target.requires_grad


def test_bfloat16_update_stays_close_to_float32():
    """The bfloat16-autocast step changes the same parameters by nearly the same amount."""
    deltas = {}
    for precision in ("float32", "bfloat16"):
        agent = _agent("twin_q", precision=precision)
        before = [p.detach().clone() for p in agent.loss.parameters()]
        torch.manual_seed(7)
        agent.learn(_batch(agent, 256))
        deltas[precision] = torch.cat([(p.detach() - b).flatten() for p, b in zip(agent.loss.parameters(), before)])
        assert all(p.dtype == torch.float32 for p in agent.loss.parameters())  # master weights stay float32
    cos = torch.nn.functional.cosine_similarity(deltas["float32"], deltas["bfloat16"], dim=0)
    assert cos > 0.95, float(cos)


def test_sampling_actor_draws_what_the_probabilistic_actor_draws():
    """SAC's collector policy (no log-prob, no ProbabilisticActor) makes the very same random actions."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from chdrl.nets import sampling_actor

    agent = _torchrl_agent("twin_q")
    obs = TensorDict({"observation": torch.randn(7, agent.obs_dim) * 3}, [7])
    lean = sampling_actor(agent.actor.module[0].module, agent.action_spec)
    with set_exploration_type(ExplorationType.RANDOM):
        torch.manual_seed(3)
        want = agent.actor(obs.clone())["action"]
        torch.manual_seed(3)
        got = lean(obs.clone())["action"]
    torch.testing.assert_close(got, want, rtol=0, atol=0)
    assert not got.requires_grad and (got.abs() <= 1).all()


@pytest.mark.parametrize("variant", ["value", "twin_q"])
def test_lean_agent_starts_from_the_torchrl_agents_weights(variant):
    """Same seed, either impl: the same actor, V and Q ensemble weights (so the runs compute the same)."""
    ref = _torchrl_agent(variant)
    lean = _agent(variant)
    after_lean = torch.get_rng_state()
    torch.testing.assert_close(
        TensorDict.from_module(lean.actor).to_dict(), TensorDict.from_module(ref.actor).to_dict()
    )
    if variant == "value":
        torch.testing.assert_close(
            TensorDict.from_module(lean.value).to_dict(), TensorDict.from_module(ref.value).to_dict()
        )
    want = ref.loss.qvalue_network_params["module"].data.flatten_keys(".").to_dict()
    torch.testing.assert_close(
        _as_torchrl(lean.loss.qvalue, _mlps(ref, ref.loss.qvalue_network_params)[0]), want, rtol=0, atol=0
    )
    _torchrl_agent(variant)
    assert torch.equal(after_lean, torch.get_rng_state())  # and the random stream goes on from the same point


ROUNDING = 1e-6  # how far float rounding may carry the two impls' weights apart in 40 updates


def _actor_weights(agent: SACAgent) -> torch.Tensor:
    return torch.cat([v.detach().flatten() for v in TensorDict.from_module(agent.actor).flatten_keys().values()])


@pytest.mark.parametrize("variant", ["value", "twin_q"])
def test_lean_agent_trains_like_the_torchrl_agent(variant):
    """Same seed, same batches, same RNG: after 40 updates the two impls hold the same weights, to rounding.

    Not bitwise: for the Q ensemble's first layer (a shared input) ``SACLoss``'s ``vmap`` runs one matmul
    over the stacked members and the lean loss a batched one, which sum in different orders on some CPUs
    (AMD EPYC: ~4e-8 apart after 40 updates; on the Intel CPUs of earlier CI runs, bit for bit). What the test must tell
    apart is any difference in what is computed: one update whose random draws differ (the smallest one)
    moves the weights ~5e-4 apart, hundreds of times ``ROUNDING``.
    """
    ref = _torchrl_agent(variant)
    lean = _agent(variant, q_batch="halves")
    control = _agent(variant, q_batch="halves")  # the lean impl with other draws in the last update
    g = torch.Generator().manual_seed(5)
    for step in range(40):
        batch = _batch(ref, 64)
        batch["observation"] += torch.randn(batch["observation"].shape, generator=g)
        for agent in (ref, lean, control):
            torch.manual_seed(step + (1000 if agent is control and step == 39 else 0))
            agent.learn(batch.clone())
    torch.testing.assert_close(_actor_weights(lean), _actor_weights(ref), rtol=0, atol=ROUNDING)
    assert float((_actor_weights(control) - _actor_weights(ref)).abs().max()) > 100 * ROUNDING
    assert lean.losses().keys() == ref.losses().keys()
    for k, want in ref.losses().items():
        assert lean.losses()[k] == pytest.approx(want, rel=1e-5), k


def test_value_variant_q_loss_regresses_each_q_on_the_whole_batch():
    """``q_batch: full`` (the reference): every row's error reaches both Q nets; ``halves`` (TorchRL's
    SACLoss): Q_i sees only the i-th half, so poisoning the first half's targets leaves Q2's gradient alone."""
    grads = {}
    for q_batch in ("full", "halves"):
        for poison in (False, True):
            agent = _agent("value", q_batch=q_batch)
            batch = _batch(agent, 64)
            if poison:
                batch["next", "reward"][:32] += 100.0
            torch.manual_seed(7)
            agent.loss(batch)["loss_qvalue"].backward()
            grads[q_batch, poison] = [w.grad.clone() for w in agent.loss.qvalue.weights]
    for i in range(2):  # full: the first half's targets move both Q nets' gradients
        assert not torch.allclose(grads["full", False][0][i], grads["full", True][0][i])
    assert not torch.allclose(grads["halves", False][0][0], grads["halves", True][0][0])
    torch.testing.assert_close(grads["halves", False][0][1], grads["halves", True][0][1])  # Q2: second half only


def test_full_batch_q_loss_is_the_sum_of_each_q_nets_mean_error():
    agent = _agent("value")
    batch = _batch(agent, 64)
    torch.manual_seed(7)
    loss = agent.loss(batch)["loss_qvalue"]
    with torch.no_grad():
        nxt = batch["next"]
        target = nxt["reward"].squeeze(-1) + agent.config.gamma * (~nxt["terminated"]).squeeze(
            -1
        ).float() * agent.loss.target_value_net(nxt["observation"]).squeeze(-1)
        pred = agent.loss.qvalue(batch["observation"], batch["action"]).squeeze(-1)
        want = sum(((pred[i] - target) ** 2).mean() for i in range(2))
    torch.testing.assert_close(loss.detach(), want, rtol=1e-5, atol=1e-5)


def test_log_std_is_tanh_rescaled_into_its_bounds_with_a_gradient_everywhere():
    from chdrl.nets import MeanPolicy, SACActorNet

    torch.manual_seed(0)
    mu = MeanPolicy(3, 2, [16])
    obs = torch.randn(5, 3)
    for bound in ("tanh", "clamp"):
        net = SACActorNet(mu, 2, -20.0, 2.0, bound=bound)
        with torch.no_grad():  # the raw head at 3 for every state: above the clamp's upper bound 2
            net.log_std.weight.zero_()
            net.log_std.bias.fill_(3.0)
        loc, scale = net(obs)
        log_std = scale.log()
        assert (log_std >= -20 - 1e-4).all() and (log_std <= 2 + 1e-4).all()
        log_std.sum().backward()
        has_grad = net.log_std.bias.grad.abs().sum() > 0
        assert bool(has_grad) == (bound == "tanh"), bound  # clamp: saturated rows give no gradient
    x = torch.tensor([0.0])  # and the map itself: x = 0 lands mid-way
    net = SACActorNet(mu, 2, -20.0, 2.0, bound="tanh")
    assert float(-20 + 0.5 * 22 * (torch.tanh(x) + 1)) == -9.0


@pytest.mark.parametrize("native", [True, False])
def test_emulated_bfloat16_is_a_one_line_warning(native, monkeypatch, capsys):
    import chdrl.agents.sac as sac

    monkeypatch.setattr(sac, "native_bfloat16", lambda: native)
    _agent("twin_q", precision="bfloat16")
    _agent("twin_q")  # float32: never a warning
    err = capsys.readouterr().err
    assert ("precision=bfloat16 on a CPU without native bfloat16" in err) != native and err.count("\n") <= 1
