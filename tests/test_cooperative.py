"""The cooperative loop on a cheap env: step accounting, update counts, transfers on and off, ablations."""

import pytest
from helpers import FEWER_UPDATES, ROOT
from helpers import run_recipe as _run
from helpers import tiny_coop_recipe as _tiny

from chdrl.config import load_recipe
from chdrl.core.errors import RecipeError
from chdrl.core.runlog import RunLog

ABLATIONS = sorted((ROOT / "recipes" / "ablations").glob("*.yaml"))
# FEWER_UPDATES (helpers): `transfers_on` keeps one update per step and asserts the count
# The shared run's schedule (Pendulum episodes and PPO rollouts are 200 steps, T = 200): SAC's warm-up 0-400,
# iteration 1 400-1000 (CEM, PPO, SAC), iteration 2 cut at the budget after CEM's 200 steps
SHORT = {"steps": 1200, "warmup": 400, "T": 200}


@pytest.fixture(scope="module")
def transfers_on(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("on"), _tiny(ROOT / "recipes/cspc_hopper.yaml", ["coop.gap=always"], **SHORT))


def test_summed_steps_meet_budget_exactly(transfers_on):
    summary, _, _ = transfers_on
    assert summary["summed_steps"] == 1200
    # warm-up: SAC alone 400; iteration 1: CEM 200, PPO 200, SAC 200; iteration 2 cut at the budget: CEM 200
    assert summary["agent_steps"] == {"sac": 600, "ppo": 200, "cem": 400}


def test_global_updates_equal_env_steps_after_warmup(transfers_on):
    summary, _, _ = transfers_on
    # one SAC gradient step per env step of any agent, from update_after (200) on
    assert summary["global_updates"] == 1200 - 200


def test_transfers_happen_and_are_logged(transfers_on):
    summary, events, run = transfers_on
    # f = -inf: all three arrows at the warm-up's end (before the first iteration) and after iteration 1
    assert summary["transfers"] == len(events) == 6
    arrows = {("sac", "ppo", None), ("sac", "cem", 0), ("ppo", "cem", 1)}
    for step, iteration in ((400, 0), (1000, 1)):
        at = [e for e in events if e["summed_step"] == step]
        assert {(e["src"], e["dst"], e["member"]) for e in at} == arrows and all(
            e["iteration"] == iteration for e in at
        )
    rows = (run / "scalars" / "coop" / "transfers.csv").read_text().split()
    assert rows[-1] == "1000,6.0"


def test_all_agents_are_scored_and_transfers_decided_at_the_warmups_end(transfers_on, tmp_path):
    """coop.transfer_after_warmup (the reference): PPO and CEM are scored right after T_g = 400 and may start the
    first iteration from SAC's policy; with false, only SAC is scored there and nothing moves before iteration 1."""
    _, _, run = transfers_on
    for agent in ("ppo", "cem"):
        steps = [int(line.split(",")[0]) for line in (run / f"scalars/{agent}/eval_score.csv").read_text().split()]
        assert steps == [0, 400, 1000, 1200], agent
    summary, events, off = _run(
        tmp_path,
        _tiny(
            ROOT / "recipes/cspc_hopper.yaml",
            ["coop.gap=always", "coop.transfer_after_warmup=false", FEWER_UPDATES],
            **SHORT,
        ),
    )
    assert {e["summed_step"] for e in events} == {1000} and len(events) == 3
    steps = [int(line.split(",")[0]) for line in (off / "scalars/ppo/eval_score.csv").read_text().split()]
    assert steps == [0, 1000, 1200]


def test_local_memory_stays_empty_during_the_warmup(tmp_path):
    """memory.local_during_warmup: false (the reference): after T_g the local memory holds nothing, although
    SAC's warm-up episodes would qualify (true lets them in)."""
    lens = {}
    for flag in ("false", "true"):
        recipe = _tiny(
            ROOT / "recipes/cspc_hopper.yaml",
            [f"memory.local_during_warmup={flag}", FEWER_UPDATES],
            steps=400,
            warmup=400,
            T=200,
        )  # the warm-up alone: two SAC episodes
        _, _, run = _run(tmp_path / flag, recipe)
        rows = (run / "scalars/memory/len_local.csv").read_text().split()
        lens[flag] = float(rows[-1].split(",")[1])
    assert lens["false"] == 0
    assert lens["true"] > 0


def test_every_agent_is_scored_on_the_same_start_states(tmp_path):
    """eval.same_start_states (the reference: one evaluation env seed, seed + 100, for every agent and scoring):
    the first observation of each agent's evaluation episodes is the same, scoring after scoring."""
    from chdrl.coop.run import Run

    starts = {}
    for flag in ("true", "false"):
        recipe = _tiny(
            ROOT / "recipes/cspc_hopper.yaml",
            [f"eval.same_start_states={flag}", FEWER_UPDATES],
            steps=600,
            warmup=400,
            T=200,
        )  # every agent scored at 0, at the warm-up's end and at the budget's end (SAC also at 200)
        run = Run(recipe, RunLog(recipe, root=tmp_path / flag), progress=False)
        seen = {}
        for name, agent in run.pool.agents.items():
            original = agent.eval_env.rollout

            def spy(*args, _orig=original, _name=name, _seen=seen, **kwargs):
                out = _orig(*args, **kwargs)
                _seen.setdefault(_name, []).append(out["observation"][0].clone())
                return out

            agent.eval_env.rollout = spy
        run.train()
        starts[flag] = seen
    same = starts["true"]
    first = same["sac"][0]
    for name, obs in same.items():  # every agent, every scoring: the same first start state
        assert all(o.equal(first) for o in obs), name
    diff = starts["false"]
    assert not diff["ppo"][0].equal(diff["sac"][0])  # one stream per agent: different start states


def test_every_scalar_row_carries_the_summed_step(transfers_on):
    _, _, run = transfers_on
    steps = {int(line.split(",")[0]) for f in (run / "scalars").rglob("*.csv") for line in f.read_text().split()}
    assert steps and max(steps) <= 1200 and min(steps) >= 0
    sac_eval = [int(line.split(",")[0]) for line in (run / "scalars/sac/eval_score.csv").read_text().split()]
    assert sac_eval == [0, 200, 400, 1000, 1200]  # initial, warm-up chunks, iteration end, budget end


def test_cspc_ce_is_cspc_less_its_transfers(tmp_path):
    """CSPC-CE makes no transfer even where every gap is taken, and computes exactly what CSPC computes when CSPC's
    gap is never reached: so CSPC-CE reads as CSPC less its transfers, and on a seed where CSPC fired no transfer
    the two runs are the same run (the transfer hook that never fires draws no random number)."""
    curves = {}
    for name, path, gap in [
        ("cspc_ce", "recipes/ablations/cspc_ce.yaml", "always"),
        ("cspc", "recipes/cspc_own_walker2d.yaml", "1e12"),
    ]:  # cspc_ce.yaml extends it
        recipe = _tiny(ROOT / path, [f"coop.gap={gap}", FEWER_UPDATES], steps=1000, warmup=400, T=200)
        summary, events, run = _run(tmp_path / name, recipe)
        assert summary["transfers"] == 0 and events == []
        # no local agent accepted a transfer, so only SAC's own episodes could enter local memory
        assert summary["local_episodes"]["ppo"] == 0 and summary["local_episodes"]["cem"] == 0
        curves[name] = {a: (run / f"scalars/{a}/eval_score.csv").read_text() for a in ("sac", "ppo", "cem")}
    assert curves["cspc"] == curves["cspc_ce"]


@pytest.mark.parametrize("path", ABLATIONS, ids=lambda p: p.stem)
def test_ablation_recipes_run(tmp_path, path):
    sacs = [name for name, cfg in _tiny(path).agents.items() if cfg.type == "sac"]
    # a quarter of the gradient steps for every SAC (each recipe's run is under test, not SAC's updates)
    recipe = _tiny(path, [f"agents.{name}.updates_per_step=0.25" for name in sacs], steps=800, warmup=200, T=200)
    summary, events, _ = _run(tmp_path, recipe)
    assert summary["summed_steps"] == 800
    assert set(summary["final_scores"]) == set(recipe.agents)
    if recipe.method == "3SAC":
        # each SAC updates for its own steps only: the global one has 200 + 200 own steps past update_after, a
        # quarter of an update each (for every env step of any agent it would have 4 x 150)
        assert summary["agent_steps"]["sac"] == 400 and summary["global_updates"] == (400 - 200) // 4


@pytest.mark.parametrize(
    "override, key",
    [
        (["coop.global_agent=td3"], "coop.global_agent"),
        (["coop.iteration_steps=0"], "coop.iteration_steps"),
        (["total_steps=-5"], "total_steps"),
        (["agents.ppo.hidden=[8]"], "coop.transfers.0"),
        (["coop.order=[cem,ppo]"], "coop.order"),
    ],
)
def test_bad_hierarchy_is_one_line(override, key):
    with pytest.raises(RecipeError) as info:
        load_recipe(ROOT / "recipes/cspc_hopper.yaml", override)
    assert key in str(info.value) and "\n" not in str(info.value)
