"""The reference cooperation keys (the authors' code's behaviour) and the measures that do not flatter a pool.

Each key has a test that fails on its other value: ``coop.reinject``, ``eval.sampled_agents``, ``coop.turns``,
``coop.update_timing``; then the held-out scores, final-k and evaluation steps every run writes.
"""

import json
import math
from pathlib import Path
from types import SimpleNamespace

import pytest
import torch
from helpers import checkpoint_roundtrip, run_recipe, tiny_coop_recipe

from chdrl.agents import Experience
from chdrl.config import load_recipe
from chdrl.coop.heldout import heldout_score
from chdrl.coop.hooks import GlobalReplayHook
from chdrl.coop.schedule import Chunk, Schedule
from chdrl.coop.transfer import PolicyTransferHook
from chdrl.core.errors import RecipeError

ROOT = Path(__file__).resolve().parents[1]
CSPC = ROOT / "recipes/cspc_hopper.yaml"
FEWER_UPDATES = "agents.sac.updates_per_step=0.25"


def _vec(module):
    return torch.nn.utils.parameters_to_vector(module.parameters()).detach().clone()


def _new_generation(cem):
    cem.fitness = [0.0] * len(cem.fitness)
    cem._end_generation()


@pytest.mark.parametrize("reinject", [True, False])
def test_reinjection_writes_the_stored_policy_into_every_later_generation(small_cspc_pool, reinject):
    """coop.reinject: true (the reference): after SAC -> CEM, each later CEM turn starts with SAC's policy as it was
    transferred (not SAC's current one) in member 0 of the turn's generation; false: the new generation's own draw."""
    p, recipe = small_cspc_pool
    sac, cem = p.agents["sac"], p.agents["cem"]
    hook = PolicyTransferHook(p, recipe.coop.transfers, recipe.coop.gap, reinject=reinject)
    hook.step({"sac": 500.0, "ppo": 450.0, "cem": 100.0})  # sac -> cem only (ppo -> cem: 350 > 100 too)
    transferred = _vec(sac.mean_policy)
    assert hook.before_turn("cem") == []  # the member holds it already: nothing written again
    with torch.no_grad():
        for param in sac.mean_policy.parameters():  # SAC learns on
            param.add_(0.1)
    _new_generation(cem)
    drawn = cem.population[0].clone()
    assert not torch.equal(drawn, transferred)
    events = hook.before_turn("cem")
    if reinject:
        assert [(e.src, e.dst, e.member) for e in events] == [("sac", "cem", 0), ("ppo", "cem", 1)]
        torch.testing.assert_close(cem.population[0], transferred, rtol=0, atol=0)
        assert cem.fitness[0] is None and cem.fitness[1] is None  # played again this generation
        assert hook.before_turn("ppo") == []  # only the receiver's turns
    else:
        assert events == [] and torch.equal(cem.population[0], drawn)
    state = checkpoint_roundtrip(hook.state_dict())  # the stored policies resume with the run
    again = PolicyTransferHook(p, recipe.coop.transfers, recipe.coop.gap, reinject=reinject)
    again.load_state_dict(state)
    assert len(again.reinjections) == len(hook.reinjections)
    torch.testing.assert_close(cem._vector_of(again.stored[("cem", 0)][2]), transferred, rtol=0, atol=0)


def test_reinjections_are_events_and_scalars(tmp_path):
    from chdrl.coop.run import Run
    from chdrl.core.runlog import RunLog

    recipe = tiny_coop_recipe(CSPC, ["coop.reinject=true", "agents.cem.pop_size=4", "agents.cem.parents=2"], steps=1000)
    log = RunLog(recipe, root=tmp_path)
    run = Run(recipe, log, progress=False)
    try:
        run.transfer.step({"sac": 500.0, "ppo": 200.0, "cem": 0.0})
        _new_generation(run.pool.agents["cem"])
        run.transfer.before_turn("cem")
    finally:
        run.close()
        log.close()
    kinds = [json.loads(line)["kind"] for line in (log.dir / "events.jsonl").read_text().split("\n") if line]
    assert kinds.count("transfer") == 3 and kinds.count("reinjection") == 2
    assert (log.dir / "scalars/coop/reinjections.csv").read_text().split()[-1] == "0,2.0"


def test_sampled_scoring_uses_its_own_stream_and_differs_from_deterministic(small_cspc_pool):
    """eval.sampled_agents: a sampled score differs from the deterministic one on the same start states, and the
    draws come from the agent's own stream: the global torch stream (training's) is left as it was."""
    p, _ = small_cspc_pool
    sac = p.agents["sac"]
    det = sac.evaluate(1, seed=7)
    assert sac.evaluate(1, seed=7) == det
    before = torch.get_rng_state()
    sampled = sac.evaluate(1, seed=7, sampled=True)
    assert torch.equal(torch.get_rng_state(), before)
    assert sampled != det
    assert sac.evaluate(1, seed=7, sampled=True) != sampled  # the stream goes on (it is in the checkpoint)
    state = checkpoint_roundtrip(sac.state_dict())
    nxt = sac.evaluate(1, seed=7, sampled=True)
    sac.load_state_dict(state)
    assert sac.evaluate(1, seed=7, sampled=True) == nxt
    assert sac.evaluation_steps() > 0


def test_a_population_agent_cannot_be_scored_sampled():
    with pytest.raises(RecipeError, match="eval.sampled_agents.0.*population"):
        load_recipe(CSPC, ["eval.sampled_agents=[cem]"])
    with pytest.raises(RecipeError, match="unknown agent 'td3'"):
        load_recipe(CSPC, ["eval.sampled_agents=[td3]"])


def test_sampled_scoring_changes_scores_not_training(tmp_path):
    """Sampled and deterministic scoring of SAC and PPO: SAC's warm-up training returns agree exactly (the draws
    do not touch training's streams), their scores do not, and each sampled score is marked."""
    runs = {}
    for name, agents in (("det", "[]"), ("sampled", "[sac,ppo]")):
        recipe = tiny_coop_recipe(
            CSPC, [f"eval.sampled_agents={agents}", FEWER_UPDATES], steps=400, warmup=400, T=200
        )  # the warm-up alone: SAC's two episodes, scored at 0, 200 and 400; PPO and CEM at 0 and 400
        runs[name] = run_recipe(tmp_path / name, recipe)[2]
    read = {
        k: {f: (d / f"scalars/sac/{f}.csv").read_text() for f in ("train_return", "eval_score")}
        for k, d in runs.items()
    }
    assert read["det"]["train_return"] == read["sampled"]["train_return"]
    assert read["det"]["eval_score"] != read["sampled"]["eval_score"]
    assert (runs["sampled"] / "scalars/sac/eval_sampled.csv").is_file()
    assert not (runs["det"] / "scalars/sac/eval_sampled.csv").exists()
    assert not (runs["sampled"] / "scalars/cem/eval_sampled.csv").exists()


@pytest.mark.parametrize("turns", ["reference", "fixed"])
def test_turn_lengths(tmp_path, turns):
    """coop.turns: reference - CEM runs whole generations (4 members x 200 steps = 800 > T = 300), and the
    iteration's PPO and SAC turns last as many steps; fixed: every turn T (CEM: whole episodes, 400)."""
    recipe = tiny_coop_recipe(
        CSPC,
        [f"coop.turns={turns}", "agents.cem.pop_size=4", "agents.cem.parents=2", FEWER_UPDATES],
        steps=400 + 3 * 800 if turns == "reference" else 400 + 1100 + 800,
        warmup=400,
        T=300,
    )  # the warm-up, then an iteration of three 800-step turns (reference); fixed: an iteration of CEM 400, PPO
    # 400 (two 200-step rollouts) and SAC 300, then the next one's CEM and PPO turns
    summary, _, run = run_recipe(tmp_path, recipe)

    def turns_of(agent):
        rows = (run / f"scalars/{agent}/turn_steps.csv").read_text().split()
        return [int(float(r.split(",")[1])) for r in rows]

    if turns == "reference":
        assert (
            turns_of("cem")[:1] == [800]
            and turns_of("ppo")[:1] == [800]
            and turns_of("sac")[-len(turns_of("cem")) :][0] == 800
        )
    else:
        assert turns_of("cem")[:2] == [400, 400] and turns_of("ppo")[:2] == [400, 400]


def test_reference_turn_targets():
    """The first agent's target: T, then min(turn_cap, steps made) once a turn made more than T (the reference's
    engines.py); the other turns of the iteration last what the first one made."""
    pool = SimpleNamespace(order=["cem", "ppo", "sac"], global_name="sac", summed_steps=0, iteration=0)
    c = Schedule(pool, 0, 5000, 10**6, turns="reference", turn_cap=10_000)
    assert c._next_turn() == ("cem", 5000, "iteration")
    c._turn_made("iteration", 5600)
    c.k = 1
    assert c._next_turn() == ("ppo", 5600, "iteration")
    c.k = 0
    assert c._next_turn() == ("cem", 5600, "iteration")
    c._turn_made("iteration", 12000)
    assert c.target == 10_000 and c.lead_made == 12000
    c._turn_made("iteration", 4000)  # not more than T: the target stays
    assert c.target == 10_000
    fixed = Schedule(pool, 0, 5000, 10**6)
    fixed._turn_made("iteration", 12000)
    assert fixed._next_turn() == ("cem", 5000, "iteration")


class _Global:
    kind = __import__("chdrl.agents", fromlist=["AgentKind"]).AgentKind.OFF_POLICY

    def updates_due(self, new_steps, summed_steps, memory_len):
        return new_steps


@pytest.mark.parametrize("block", [True, False])
def test_update_timing(block):
    """coop.update_timing: after_local_turn - a local turn's updates come as one block with its last chunk (the
    reference's sac.update(cem_timesteps)); per_step: with each chunk. SAC's own turn: per step either way."""
    pool = SimpleNamespace(global_agent=_Global(), summed_steps=0, is_global=lambda name: name == "sac")
    hook = GlobalReplayHook(pool, memory=[0] * 1000, block_local_turns=block)
    owed = []
    for agent, last in (("cem", False), ("cem", False), ("cem", True), ("sac", False), ("sac", True)):
        owed.append(hook.owed_for(Chunk(agent, "iteration", Experience(100), last)))
    assert owed == ([0, 0, 300, 100, 100] if block else [100, 100, 100, 100, 100])


def test_every_run_writes_heldout_final_k_and_evaluation_steps(tmp_path):
    """The held-out scores: the elite's final policy and the policy behind the best in-run score, on held-out
    start states; final-k: the mean of the pool curve's last 3 scorings; evaluation steps per agent."""
    recipe = tiny_coop_recipe(CSPC, [FEWER_UPDATES, "eval.heldout_episodes=2"], steps=1000)
    summary, _, _ = run_recipe(tmp_path, recipe)
    h = summary["heldout"]
    assert h["agent"] == summary["elite_agent"] and h["episodes"] == 2
    assert h["best_in_run_score"] == max(v for _, v in summary["curve"])
    assert math.isfinite(h["final"]) and math.isfinite(h["best"]) and h["env_steps"] == 4 * 200
    assert summary["final_k"] == pytest.approx(sum(v for _, v in summary["curve"][-3:]) / 3)
    # 1 episode per scoring: SAC at 0, 600, 1000; PPO and CEM at 0 and 1000
    assert summary["evaluation_steps"] == {"sac": 600, "ppo": 400, "cem": 400}


def test_heldout_score_is_a_function_of_the_policy(small_cspc_pool):
    p, recipe = small_cspc_pool
    params = p.agents["sac"].get_mean_policy()
    a = heldout_score("Hopper-v5", params, [32, 24], "relu", 2)
    assert a == heldout_score("Hopper-v5", params, [32, 24], "relu", 2) and a[1] > 0


COOPERATION_KEYS = {"reinject", "turns", "iteration_steps", "warmup_turn_steps", "update_timing"}
# the keys of the authors' code's last differences, on top of the cooperation keys (docs/reference-code.md)
REFERENCE_KEYS = {
    "coop": COOPERATION_KEYS | {"own_turn", "reset_optimizers"},
    "network": {"bias_init"},
    "eval": {"sampled_agents", "max_from"},
    "agents": {"sac": {"update_after"}, "ppo": {"rollouts", "time_limit"}, "cem": {"first_policy", "action_map"}},
}


def _changed(a: dict, b: dict) -> set:
    return {k for k in set(a) | set(b) if a.get(k) != b.get(k)}


@pytest.mark.parametrize("env", ["hopper", "walker2d", "ant", "humanoid", "swimmer"])
def test_reference_presets_differ_from_cspc_only_on_the_reference_keys(env):
    """Each CSPC-ref preset is its env's CSPC recipe plus the reference's keys, and nothing else; the 3e5 study's
    CSPC-ref (recipes/reference_v1/) is it plus the cooperation keys only."""
    base = load_recipe(ROOT / ("recipes/cspc_own_walker2d.yaml" if env == "walker2d" else f"recipes/cspc_{env}.yaml"))
    base = base.to_dict()
    ref = load_recipe(ROOT / f"recipes/cspc_reference_{env}.yaml").to_dict()
    v1 = load_recipe(ROOT / f"recipes/reference_v1/cspc_reference_{env}.yaml").to_dict()
    assert ref["method"] == v1["method"] == "CSPC-ref" and base["method"] == "CSPC"
    assert ref["name"] == v1["name"] == f"cspc_reference_{env}"
    assert _changed(ref, base) == {"name", "method", "coop", "network", "eval", "agents"}, env
    for section in ("coop", "network", "eval"):
        assert _changed(ref[section], base[section]) == REFERENCE_KEYS[section], (env, section)
    for agent, keys in REFERENCE_KEYS["agents"].items():
        assert _changed(ref["agents"][agent], base["agents"][agent]) == keys, (env, agent)
    assert _changed(v1, base) == {"name", "method", "coop", "eval"}
    assert _changed(v1["coop"], base["coop"]) == COOPERATION_KEYS and _changed(v1["eval"], base["eval"]) == {
        "sampled_agents"
    }
    assert ref["eval"]["sampled_agents"] == v1["eval"]["sampled_agents"] == ["sac", "ppo"]


def test_shipped_cspc_recipes_carry_the_keys_the_study_chose():
    """recipes/cspc_<env>.yaml ships CSPC's own cooperation keys (the paper's) on every env (docs/decisions.md): the
    MuJoCo study, capped at the budget and with both intervals, finds no evidence for CSPC-ref's keys over them on
    Hopper-v5, Walker2d-v5 (5 seeds against 5) or Ant-v5, and runs no CSPC-ref on Swimmer-v5 or Humanoid-v5."""
    shipped = {
        env: load_recipe(ROOT / f"recipes/cspc_{env}.yaml").to_dict()
        for env in ("hopper", "walker2d", "ant", "humanoid", "swimmer")
    }
    for env, recipe in shipped.items():
        ref = load_recipe(ROOT / f"recipes/reference_v1/cspc_reference_{env}.yaml").to_dict()  # the study's CSPC-ref
        assert _changed(recipe["coop"], ref["coop"]) == COOPERATION_KEYS, env
        assert recipe["eval"]["sampled_agents"] == [] and ref["eval"]["sampled_agents"] == ["sac", "ppo"], env
        assert recipe["name"] == f"cspc_{env}" and recipe["method"] == "CSPC", env
        assert recipe["coop"] == shipped["hopper"]["coop"], env
    own = load_recipe(ROOT / "recipes/cspc_own_walker2d.yaml").to_dict()
    assert own == shipped["walker2d"] and own["env"] == "Walker2d-v5"
