"""The cooperative loop on a cheap env: step accounting, update counts, transfers on and off, ablations."""

import json
from pathlib import Path

import pytest

from chdrl.config import load_recipe
from chdrl.errors import RecipeError
from chdrl.loop import train
from chdrl.runlog import RunLog

ROOT = Path(__file__).resolve().parents[1]
ABLATIONS = sorted((ROOT / "recipes" / "ablations").glob("*.yaml"))


def _tiny(recipe_path, extra=(), steps=3000, warmup=1000, T=600):
    """Pendulum episodes are 200 steps: PPO rollouts of 200 and CEM episodes divide T exactly."""
    base = load_recipe(recipe_path)
    over = ["env=Pendulum-v1", f"total_steps={steps}", f"coop.warmup_steps={warmup}", f"coop.iteration_steps={T}",
            "network.hidden=[16,16]", "eval.episodes=1", "memory.global_capacity=20000", "memory.min_local=200",
            "coop.worker=false"]  # one process here; tests/test_worker.py covers the worker
    for name, cfg in base.agents.items():
        if cfg.type == "sac":
            over += [f"agents.{name}.random_steps=200", f"agents.{name}.update_after=200",
                     f"agents.{name}.batch_size=32"]
        elif cfg.type == "ppo":
            over += [f"agents.{name}.rollout_steps=200", f"agents.{name}.epochs=2", f"agents.{name}.value_epochs=2"]
    return load_recipe(recipe_path, over + list(extra))


def _run(tmp_path, recipe):
    log = RunLog(recipe, root=tmp_path)
    summary = train(recipe, log, progress=False)
    log.close()
    events = [json.loads(l) for l in (log.dir / "events.jsonl").read_text().splitlines()]
    return summary, events, log.dir


@pytest.fixture(scope="module")
def transfers_on(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("on"), _tiny(ROOT / "recipes/cspc_hopper.yaml", ["coop.gap=-.inf"]))


def test_summed_steps_meet_budget_exactly(transfers_on):
    summary, _, _ = transfers_on
    assert summary["summed_steps"] == 3000
    # warm-up: SAC alone 1000; iteration 1: CEM 600, PPO 600, SAC 600; iteration 2 cut at the budget: CEM 200
    assert summary["agent_steps"] == {"sac": 1600, "ppo": 600, "cem": 800}


def test_global_updates_equal_env_steps_after_warmup(transfers_on):
    summary, _, _ = transfers_on
    # one SAC gradient step per env step of any agent, from update_after (200) on
    assert summary["global_updates"] == 3000 - 200


def test_transfers_happen_and_are_logged(transfers_on):
    summary, events, run = transfers_on
    assert summary["transfers"] == len(events) == 3  # one iteration ended, all three arrows taken (f = -inf)
    assert {(e["src"], e["dst"], e["member"]) for e in events} == {("sac", "ppo", None), ("sac", "cem", 0),
                                                                  ("ppo", "cem", 1)}
    assert all(e["summed_step"] == 2800 for e in events)
    rows = (run / "scalars" / "coop" / "transfers.csv").read_text().split()
    assert rows[-1] == "2800,3.0"


def test_every_scalar_row_carries_the_summed_step(transfers_on):
    _, _, run = transfers_on
    steps = {int(l.split(",")[0]) for f in (run / "scalars").rglob("*.csv") for l in f.read_text().split()}
    assert steps and max(steps) <= 3000 and min(steps) >= 0
    sac_eval = [int(l.split(",")[0]) for l in (run / "scalars/sac/eval_score.csv").read_text().split()]
    assert sac_eval == [0, 600, 1000, 2800, 3000]  # initial, warm-up chunks, iteration end, budget end


def test_no_transfer_without_cooperative_exploration(tmp_path):
    recipe = _tiny(ROOT / "recipes/ablations/cspc_ce.yaml", ["coop.gap=-.inf"])
    summary, events, _ = _run(tmp_path, recipe)
    assert summary["transfers"] == 0 and events == []
    # no local agent accepted a transfer, so only SAC's own episodes could enter local memory
    assert summary["local_episodes"]["ppo"] == 0 and summary["local_episodes"]["cem"] == 0


@pytest.mark.parametrize("path", ABLATIONS, ids=lambda p: p.stem)
def test_ablation_recipes_run(tmp_path, path):
    recipe = _tiny(path, steps=800, warmup=200, T=200)
    summary, events, _ = _run(tmp_path, recipe)
    assert summary["summed_steps"] == 800
    assert set(summary["final_scores"]) == set(recipe.agents)
    if recipe.method == "3SAC":
        # each SAC updates for its own steps only: the global one has 200 + 200 own steps past update_after
        assert summary["global_updates"] == summary["agent_steps"]["sac"] - 200


@pytest.mark.parametrize("override, key", [
    (["coop.global_agent=td3"], "coop.global_agent"),
    (["coop.iteration_steps=0"], "coop.iteration_steps"),
    (["total_steps=-5"], "total_steps"),
    (["agents.ppo.hidden=[8]"], "coop.transfers.0"),
    (["coop.order=[cem,ppo]"], "coop.order"),
])
def test_bad_hierarchy_is_one_line(override, key):
    with pytest.raises(RecipeError) as info:
        load_recipe(ROOT / "recipes/cspc_hopper.yaml", override)
    assert key in str(info.value) and "\n" not in str(info.value)
