"""CSPC-ref's keys for what the authors' code does where CSPC does otherwise (docs/reference-code.md): each key
has a test that fails on its other value."""

from pathlib import Path

import pytest
import torch
from helpers import with_adam_moments
from tensordict import TensorDict

from chdrl.config import load_recipe
from chdrl.coop.transfer import PolicyTransferHook

ROOT = Path(__file__).resolve().parents[1]
CSPC = ROOT / "recipes/cspc_hopper.yaml"


@pytest.mark.parametrize("reset", [True, False])
def test_a_transfer_into_ppo_keeps_its_adam_moments_only_under_the_reference(small_cspc_pool, reset):
    """coop.reset_optimizers: false (the reference: its PPO transfer copies values into the same parameters, the
    optimizers made once) keeps PPO's moments, step counts included; true (CSPC) starts them afresh."""
    p, recipe = small_cspc_pool
    ppo = p.agents["ppo"]
    with_adam_moments(ppo)
    before = {k: v["exp_avg"].clone() for k, v in ppo.pi_optimizer.state.items()}
    hook = PolicyTransferHook(p, [{"src": "sac", "dst": "ppo"}], 100.0, reset_optimizers=reset)
    (event,) = hook.step({"sac": 500.0, "ppo": 100.0, "cem": 400.0})
    assert (event.src, event.dst) == ("sac", "ppo")
    torch.testing.assert_close(
        torch.nn.utils.parameters_to_vector(ppo.mean_policy.parameters()),
        torch.nn.utils.parameters_to_vector(p.agents["sac"].mean_policy.parameters()),
    )
    if reset:
        assert not ppo.pi_optimizer.state and not ppo.vf_optimizer.state
    else:
        assert (
            ppo.vf_optimizer.state
            and {k: v["exp_avg"] for k, v in ppo.pi_optimizer.state.items()}.keys() == before.keys()
        )
        for k, v in ppo.pi_optimizer.state.items():
            assert torch.equal(v["exp_avg"], before[k])


@pytest.mark.parametrize("bias", ["zero", "default"])
def test_zero_bias_init_starts_every_mlp_layer_at_zero_and_leaves_the_heads_and_streams_alone(bias):
    """network.bias_init: zero (the reference's MLP) zeroes the bias of every MLP layer of every agent (actor trunks,
    SAC's V, Q1, Q2 and its target V, PPO's V) and keeps the mean and log-std heads' defaults; the weights, and
    so every random draw after them, are those of bias_init: default."""
    from torchrl.modules import MLP

    from chdrl.runtime.setup import build_agents

    def built(kind):
        recipe = load_recipe(CSPC, ["network.hidden=[32,24]", "agents.sac.compile=false", f"network.bias_init={kind}"])
        torch.manual_seed(0)
        agents = build_agents(recipe)
        after = torch.rand(3)
        return agents, after

    agents, after = built(bias)
    default, after_default = built("default")
    try:
        assert torch.equal(after, after_default)
        sac, ppo = agents["sac"], agents["ppo"]
        layers = [
            m
            for a in agents.values()
            for net in a.__dict__.values()
            if isinstance(net, torch.nn.Module)
            for mlp in net.modules()
            if isinstance(mlp, MLP)
            for m in mlp.modules()
            if isinstance(m, torch.nn.Linear)
        ]
        assert len(layers) >= 3 * 2 + 4 * 3  # trunks of three actors; V, Q1, Q2, target V; PPO's V
        zero = [bool(torch.all(layer.bias == 0)) for layer in layers]
        assert all(zero) if bias == "zero" else not any(zero)
        for a, d in ((sac, default["sac"]), (ppo, default["ppo"])):
            assert torch.equal(a.mean_policy.mean.bias, d.mean_policy.mean.bias)  # the head keeps its default
            assert torch.count_nonzero(a.mean_policy.mean.bias) > 0
            for (n, p), (_, q) in zip(a.mean_policy.named_parameters(), d.mean_policy.named_parameters()):
                if n.endswith("weight"):
                    assert torch.equal(p, q)
    finally:
        for a in (*agents.values(), *default.values()):
            a.close()


@pytest.mark.parametrize("first", ["random", "mean"])
def test_cems_first_score_is_of_the_references_random_vector_or_of_its_mean(first):
    """agents.cem.first_policy: random (the reference scores CEM first on its initial elite, sqrt(sigma_init) U[0, 1)
    values) or mean (the initial mean); the population is drawn the same either way, and after the first
    generation is told CEM reports its best member."""
    from chdrl.runtime.setup import build_agents

    def cem_of(kind):
        recipe = load_recipe(
            CSPC,
            [
                "network.hidden=[32,24]",
                "agents.cem.pop_size=4",
                "agents.cem.parents=2",
                f"agents.cem.first_policy={kind}",
            ],
        )
        torch.manual_seed(0)
        return build_agents(recipe)

    agents, means = cem_of(first), cem_of("mean")
    cem, ref = agents["cem"], means["cem"]
    try:
        vec = torch.nn.utils.parameters_to_vector(cem.mean_policy.parameters())
        assert torch.equal(cem.population, ref.population) and torch.equal(cem.mu, ref.mu)
        if first == "random":
            bound = cem.config.sigma_init**0.5
            assert bool(((vec >= 0) & (vec < bound)).all()) and not torch.equal(vec, cem.mu)
            assert cem.evaluate(1, seed=5) != ref.evaluate(1, seed=5)
        else:
            assert torch.equal(vec, cem.mu)
        cem.fitness = [float(i) for i in range(4)]
        cem._end_generation()
        assert torch.equal(torch.nn.utils.parameters_to_vector(cem.mean_policy.parameters()), cem.best)
    finally:
        for a in (*agents.values(), *means.values()):
            a.close()


def _ppo(extra):
    from chdrl.runtime.setup import build_agents

    recipe = load_recipe(
        CSPC, ["env=Pendulum-v1", "network.hidden=[16,16]", "agents.ppo.epochs=1", "agents.ppo.value_epochs=1", *extra]
    )
    torch.manual_seed(0)
    agents = build_agents(recipe)
    for name in ("sac", "cem"):
        agents.pop(name).close()
    return agents["ppo"]


@pytest.mark.parametrize("rollouts", ["reset", "continue"])
def test_ppo_resets_its_env_after_every_rollout_only_under_the_reference(rollouts):
    """agents.ppo.rollouts: reset (the reference's ppo.py) starts every 150-step rollout on a fresh episode and
    hands the cut piece on as an episode of its own (the relay gates it on its partial return); continue lets
    Pendulum's 200-step episodes run across rollouts and hands back only the turn's last, unfinished one."""
    ppo = _ppo(["agents.ppo.rollout_steps=150", f"agents.ppo.rollouts={rollouts}"])
    try:
        chunks = list(ppo.explore(450))
    finally:
        ppo.close()
    lengths = [[e.shape[0] for e in c.episodes] for c in chunks]
    partials = [None if c.partial is None else c.partial.shape[0] for c in chunks]
    if rollouts == "reset":
        assert lengths == [[150], [150], [150]] and partials == [None, None, None]
        for chunk in chunks:
            (episode,) = chunk.episodes
            assert bool(episode["next", "done"][-1]) and not bool(
                episode["next", "terminated"][-1]
            )  # cut: V bootstraps
    else:
        assert lengths == [[], [200], [200]] and partials == [None, None, 50]


@pytest.mark.parametrize("time_limit", ["terminal", "truncate"])
def test_a_time_limit_end_is_terminal_for_ppo_only_under_the_reference(time_limit):
    """agents.ppo.time_limit: terminal (the reference stores gym's done) ends Pendulum's 200-step episodes as
    terminated, in the rollout PPO learns from and in the episode it hands to the memory; truncate leaves them
    truncated, so V(s') bootstraps there."""
    ppo = _ppo(["agents.ppo.rollout_steps=200", f"agents.ppo.time_limit={time_limit}"])
    try:
        (chunk,) = list(ppo.explore(200))
    finally:
        ppo.close()
    (episode,) = chunk.episodes
    assert episode.shape[0] == 200 and bool(episode["next", "truncated"][-1])
    assert bool(episode["next", "terminated"][-1]) == (time_limit == "terminal")
    assert int(episode["next", "terminated"].sum()) == (1 if time_limit == "terminal" else 0)


class _Global:
    from chdrl.agents import AgentKind

    kind = AgentKind.OFF_POLICY

    def updates_due(self, new_steps, summed_steps, memory_len):
        return new_steps


@pytest.mark.parametrize("own_turn", ["episodes", "steps"])
def test_the_global_agents_updates_come_as_a_block_after_each_own_episode_only_under_the_reference(own_turn):
    """coop.own_turn: episodes - SAC's updates for its own steps come as one block with the chunk that ends each
    episode (the reference's sac.py: update(steps) after _explore); steps - one per step, with each chunk."""
    from types import SimpleNamespace

    from chdrl.agents import Experience
    from chdrl.coop.hooks import GlobalReplayHook
    from chdrl.coop.schedule import Chunk

    pool = SimpleNamespace(global_agent=_Global(), summed_steps=0, is_global=lambda name: name == "sac")
    hook = GlobalReplayHook(pool, memory=[0] * 1000, block_own_episodes=own_turn == "episodes")
    owed = []
    episode = object()
    for ends, last in ((False, False), (False, False), (True, False), (False, False), (True, True)):
        exp = Experience(10, [episode] if ends else [])
        owed.append(hook.owed_for(Chunk("sac", "iteration", exp, last)))
    assert owed == ([0, 0, 30, 0, 20] if own_turn == "episodes" else [10] * 5)
    assert hook.state_dict()["held_own"] == 0


@pytest.mark.parametrize("own_turn", ["episodes", "steps"])
def test_the_global_agents_turn_runs_whole_episodes_only_under_the_reference(tmp_path, own_turn):
    """coop.own_turn: episodes - SAC's warm-up turns of 300 steps run on to the end of Pendulum's 200-step
    episodes (400, 400, then 200 to T_g = 1000), every episode finished; steps - they last 300, 300, 300, 100
    and hand on their cut pieces. With update_after 0 (the reference updates from the first episode on) every
    step of SAC's owes its update under episodes."""
    from helpers import tiny_coop_recipe

    from chdrl.coop.run import Run
    from chdrl.core.runlog import RunLog

    recipe = tiny_coop_recipe(
        CSPC,
        [
            f"coop.own_turn={own_turn}",
            "coop.warmup_turn_steps=300",
            "agents.sac.update_after=0",
            "agents.sac.updates_per_step=0.25",
        ],
        steps=1000,
        warmup=1000,
    )
    log = RunLog(recipe, root=tmp_path)
    run = Run(recipe, log, progress=False)
    try:
        summary = run.train()
    finally:
        log.close()
    turns = [int(float(r.split(",")[1])) for r in (log.dir / "scalars/sac/turn_steps.csv").read_text().split()]
    if own_turn == "episodes":
        assert turns == [400, 400, 200] and summary["episodes"]["sac"] == 5
    else:
        assert turns == [300, 300, 300, 100] and summary["episodes"]["sac"] == 3  # (each turn starts afresh)
    # a quarter of SAC's 1000 steps under episodes (the first episode's block comes once it is in the memory);
    # per step, the steps before the memory holds a batch (the first episode's) owe none
    assert summary["global_updates"] == (250 if own_turn == "episodes" else 200)


def test_from_first_iteration_drops_step_0_and_the_warmups_scorings():
    from chdrl.core.curves import from_first_iteration

    curve = [(0, 900.0), (600, 50.0), (1000, 700.0), (1600, 300.0), (2200, 400.0)]
    assert from_first_iteration(curve, 1000) == [(1600, 300.0), (2200, 400.0)]
    assert from_first_iteration(curve, 950) == [(1600, 300.0), (2200, 400.0)]  # T_g met a unit late: 1000 ends it
    assert from_first_iteration(curve, 0) == curve[1:]  # a single agent: after its step-0 scoring
    assert from_first_iteration(curve[:3], 1000) == curve[:3]  # no iteration scored yet: the curve as it is


@pytest.mark.parametrize("max_from", ["first_iteration", "start"])
def test_the_reported_max_starts_at_the_first_iteration_only_under_the_reference(tmp_path, max_from):
    """eval.max_from: first_iteration - Table 1's max (and summary.json's best_score) is the reference's
    MaxTestScore, of the scorings after the warm-up; start - of every scoring, step 0 and the warm-up's too."""
    import json

    import yaml

    from chdrl.lab.report import make_report

    run = tmp_path / "runs" / "ref"
    (run / "scalars" / "sac").mkdir(parents=True)
    (run / "recipe.yaml").write_text(
        yaml.safe_dump(
            {
                "name": "ref",
                "method": "CSPC-ref",
                "env": "Hopper-v5",
                "seed": 0,
                "total_steps": 2200,
                "eval": {"max_from": max_from},
                "coop": {"warmup_steps": 1000, "global_agent": "sac"},
            }
        )
    )
    curve = [(0, 900.0), (600, 50.0), (1000, 700.0), (1600, 300.0), (2200, 400.0)]
    (run / "scalars/sac/eval_score.csv").write_text("".join(f"{s},{v}\n" for s, v in curve))
    (run / "summary.json").write_text(
        json.dumps(
            {
                "method": "CSPC-ref",
                "env": "Hopper-v5",
                "seed": 0,
                "summed_steps": 2200,
                "final_score": 400.0,
                "best_score": 900.0,
                "elite_agent": "sac",
                "curves": {"sac": curve},
            }
        )
    )
    written = make_report([tmp_path / "runs"], tmp_path / "report", figures=False)
    (row,) = [r for r in written["table1.csv"].read_text().splitlines()[1:]]
    assert float(row.split(",")[4]) == (400.0 if max_from == "first_iteration" else 900.0)


def test_a_run_writes_both_maxima_and_reports_the_one_its_recipe_names(tmp_path):
    from helpers import run_recipe, tiny_coop_recipe

    from chdrl.core.curves import from_first_iteration

    recipe = tiny_coop_recipe(
        CSPC, ["eval.max_from=first_iteration", "agents.sac.updates_per_step=0.25"], steps=1200, warmup=400, T=200
    )  # scorings at 0, 200, 400 (the warm-up's), 1000 and 1200
    summary, _, _ = run_recipe(tmp_path, recipe)
    curve = [tuple(c) for c in summary["curve"]]
    assert summary["max_all_scorings"] == max(v for _, v in curve)
    assert summary["max_from_first_iteration"] == max(v for _, v in from_first_iteration(curve, 400))
    assert summary["best_score"] == summary["max_from_first_iteration"]
    assert [s for s, _ in from_first_iteration(curve, 400)] == [s for s, _ in curve if s > 400] == [1000, 1200]


@pytest.mark.parametrize("action_map", ["clip", "squash"])
def test_cem_acts_as_clip_of_tanh_on_humanoid_only_under_the_reference(action_map):
    """agents.cem.action_map: clip - the reference's CEM acts as clip(tanh(mu), -0.4, 0.4) on Humanoid's box,
    squash - as SAC and PPO do, 0.4 tanh(mu); on a [-1, 1] box the two are one map."""
    from chdrl.nets import MeanPolicy
    from chdrl.runtime.setup import build_agents

    recipe = load_recipe(
        ROOT / "recipes/cspc_humanoid.yaml",
        [
            "network.hidden=[16,16]",
            "agents.cem.pop_size=2",
            "agents.cem.parents=1",
            f"agents.cem.action_map={action_map}",
        ],
    )
    agents = build_agents(recipe)
    try:
        cem = agents["cem"]
        assert cem.action_map == action_map and float(cem.action_spec.space.high.max()) == pytest.approx(0.4)
        mu_phi = MeanPolicy(cem.obs_dim, cem.act_dim, [16, 16])
        with torch.no_grad():
            mu_phi.mean.weight.zero_()
            mu_phi.mean.bias.copy_(torch.linspace(-3, 3, cem.act_dim))
        cem.set_mean_policy(TensorDict.from_module(mu_phi).detach().clone(), member=0)  # member 0 acts as CEM plays it
        episode = cem._play(0)
        mu = torch.linspace(-3, 3, cem.act_dim)
        expected = torch.tanh(mu).clamp(-0.4, 0.4) if action_map == "clip" else 0.4 * torch.tanh(mu)
        torch.testing.assert_close(episode["action"][0], expected)
    finally:
        for a in agents.values():
            a.close()


@pytest.mark.parametrize(
    "task,base,obs_dim", [("chdrl/AntPaper-v5", "Ant-v5", 27), ("chdrl/HumanoidPaper-v5", "Humanoid-v5", None)]
)
def test_the_papers_ant_and_humanoid_have_no_contact_forces_and_no_contact_cost(task, base, obs_dim):
    """The paper's -v2 Ant and Humanoid had all-zero contact forces: chdrl/AntPaper-v5 observes 27 values (Ant-v5's
    default: 105), and neither charges a contact cost, where the -v5 defaults do."""
    import gymnasium as gym

    import chdrl.core.envs  # noqa: F401  (registers the paper's tasks)

    for recipe in (
        f"recipes/sac_{base.split('-')[0].lower()}_paperobs.yaml",
        f"recipes/cspc_reference_{base.split('-')[0].lower()}_paperobs.yaml",
    ):
        assert load_recipe(ROOT / recipe).env == task
    paper, default = gym.make(task), gym.make(base)
    try:
        assert paper.observation_space.shape[0] < default.observation_space.shape[0]
        if obs_dim is not None:
            assert paper.observation_space.shape == (obs_dim,) and default.observation_space.shape == (105,)
        costs = {}
        for name, env in (("paper", paper), ("default", default)):
            env.reset(seed=0)
            total = 0.0
            for _ in range(60):  # falls and touches the floor
                _, _, term, trunc, info = env.step(env.action_space.sample() * 0 + env.action_space.high)
                total += abs(info.get("reward_contact", info.get("contact_cost", 0.0)))
                if term or trunc:
                    break
            costs[name] = total
        assert costs["paper"] == 0.0 and costs["default"] > 0.0
    finally:
        paper.close()
        default.close()
