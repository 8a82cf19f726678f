"""Two more CHDRL instances: TPC (TD3 global, PPO, CEM) and SAC-A2C-CMAES, on CSPC's hierarchy, through the loop."""

import json
from pathlib import Path

import pytest
from helpers import tiny_recipe

from chdrl.config import load_recipe, validate_recipe
from chdrl.coop import train
from chdrl.core.errors import RecipeError
from chdrl.core.runlog import RunLog

ROOT = Path(__file__).resolve().parents[1]
TPC, SAC_A2C_CMAES = ROOT / "recipes/chdrl_tpc_hopper.yaml", ROOT / "recipes/chdrl_sac_a2c_cmaes_hopper.yaml"


def test_every_agent_type_is_registered_with_its_config():
    """Each agent module holds its config; one register_agent call adds both, and validation finds them."""
    names = [type(c).__name__ for c in load_recipe(SAC_A2C_CMAES).agents.values()]
    assert names == ["SACConfig", "A2CConfig", "CMAESConfig"]
    with pytest.raises(RecipeError) as info:
        validate_recipe(tiny_recipe({"type": "dqn"}))
    assert "\n" not in str(info.value) and "sac, ppo, cem" in str(info.value)
    assert {"td3", "a2c", "cmaes"} <= set(str(info.value).split("choose one of: ")[1].split(", "))
    from chdrl.agents import register_agent

    with pytest.raises(TypeError, match="config_cls must subclass"):
        register_agent("nope", object, dict)


def _arrows(recipe) -> list[tuple]:
    return [(e.src, e.dst, e.member, e.value) for e in recipe.coop.transfers]


def test_instances_keep_cspcs_hierarchy_and_settings():
    cspc = load_recipe(ROOT / "recipes/cspc_hopper.yaml")
    for path, method, names in (
        (TPC, "TPC", {"sac": "td3", "ppo": "ppo", "cem": "cem"}),
        (SAC_A2C_CMAES, "SAC-A2C-CMAES", {"sac": "sac", "ppo": "a2c", "cem": "cmaes"}),
    ):
        recipe = load_recipe(path)
        assert recipe.method == method
        assert recipe.coop.global_agent == names[cspc.coop.global_agent]
        assert recipe.coop.order == [names[n] for n in cspc.coop.order]
        assert _arrows(recipe) == [(names[s], names[d], m, v) for s, d, m, v in _arrows(cspc)]
        assert [recipe.agents[names[n]].type for n in cspc.agents] == list(names.values())
        same = ("total_steps", "network", "eval", "memory", "checkpoint")
        assert {k: getattr(recipe.model, k) for k in same} == {k: getattr(cspc.model, k) for k in same}
        assert recipe.coop.model_dump(exclude={"global_agent", "order", "transfers"}) == cspc.coop.model_dump(
            exclude={"global_agent", "order", "transfers"}
        )


def _tiny(path, worker: bool, extra=()):
    """Pendulum (200-step episodes): T_g 400, T 400; A2C rollouts of 100, PPO's of 200 and CEM / CMA-ES episodes
    divide T exactly."""
    over = [
        "env=Pendulum-v1",
        "total_steps=1600",
        "coop.warmup_steps=400",
        "coop.iteration_steps=400",
        "coop.gap=always",
        "network.hidden=[16,16]",
        "eval.episodes=1",
        "eval.heldout_episodes=1",
        "memory.global_capacity=5000",
        "memory.min_local=200",
        "checkpoint.every=null",
        f"coop.worker={str(worker).lower()}",
    ]
    for name, cfg in load_recipe(path).agents.items():
        if cfg.type in ("sac", "td3"):
            over += [
                f"agents.{name}.random_steps=200",
                f"agents.{name}.update_after=200",
                f"agents.{name}.batch_size=32",
                f"agents.{name}.updates_per_step=0.25",  # (suite time) a quarter step per env step of any agent
            ]
        if cfg.type == "sac":
            over.append(f"agents.{name}.compile=false")  # eager: no compile time
        elif cfg.type == "ppo":
            over += [f"agents.{name}.rollout_steps=200", f"agents.{name}.epochs=2", f"agents.{name}.value_epochs=2"]
        elif cfg.type == "a2c":
            over.append(f"agents.{name}.rollout_steps=100")
        elif cfg.type == "cmaes":
            over.append(f"agents.{name}.pop_size=4")
    return load_recipe(path, over + list(extra))


def _run(tmp_path, recipe):
    log = RunLog(recipe, root=tmp_path)
    summary = train(recipe, log, progress=False)
    log.close()
    return summary, [
        e for e in map(json.loads, (log.dir / "events.jsonl").read_text().splitlines()) if e["kind"] != "code"
    ]


@pytest.mark.parametrize(
    "path,worker,local",
    [(TPC, False, ("ppo", "cem")), (SAC_A2C_CMAES, True, ("a2c", "cmaes"))],
    ids=["tpc_td3_global", "sac_a2c_cmaes_in_the_worker"],
)
def test_instance_runs_with_all_three_transfer_edges(tmp_path, path, worker, local):
    """f = -inf: every arrow fires at the warm-up's end and after iteration 1; the global agent (TD3 here) makes
    ``updates_per_step`` gradient steps (a quarter here) per env step of any agent from update_after on.
    SAC-A2C-CMAES runs A2C and CMA-ES in the agent worker (a second process: their classes and configs travel
    there by reference)."""
    recipe = _tiny(path, worker)
    glob = recipe.coop.global_agent
    summary, events = _run(tmp_path, recipe)
    on, pop = local
    # warm-up 400 (global alone); iteration 1: population 400 (two episodes), on-policy 400, global 400
    assert summary["summed_steps"] == 1600
    assert summary["agent_steps"] == {glob: 800, on: 400, pop: 400}
    assert summary["global_updates"] == (1600 - 200) // 4
    arrows = {(glob, on, None), (glob, pop, 0), (on, pop, 1)}
    for step, iteration in ((400, 0), (1600, 1)):
        at = [e for e in events if e["summed_step"] == step]
        assert {(e["src"], e["dst"], e["member"]) for e in at} == arrows
        assert all(e["iteration"] == iteration for e in at)
        # V(s) moves only from an agent that has one (SAC, not TD3) into the on-policy agent
        assert {e["dst"]: e["value_copied"] for e in at} == {on: glob == "sac", pop: False}
    assert summary["transfers"] == 6
    assert set(summary["final_scores"]) == {glob, on, pop}
