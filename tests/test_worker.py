"""coop.worker: PPO and CEM in a second process make the same schedule, the same memory traffic, reproducibly."""

import multiprocessing

from chdrl.config import load_recipe
from chdrl.loop.cooperative import Run
from chdrl.loop.worker import RemoteAgent
from chdrl.runlog import RunLog
from test_resume import OVERRIDES, ROOT

TINY = [o for o in OVERRIDES if not o.startswith("checkpoint")] + ["checkpoint.every=null"]


def _run(tmp_path, worker: bool, tag: str) -> tuple[dict, Run]:
    recipe = load_recipe(ROOT / "recipes/cspc_hopper.yaml", TINY + [f"coop.worker={str(worker).lower()}"])
    log = RunLog(recipe, root=tmp_path / tag)
    run = Run(recipe, log, progress=False)
    summary = run.train()
    log.close()
    return summary, run


def test_worker_keeps_schedule_memory_traffic_and_transfers(tmp_path):
    seq, _ = _run(tmp_path, False, "seq")
    par, run = _run(tmp_path, True, "par")
    assert isinstance(run.pool.agents["ppo"], RemoteAgent) and isinstance(run.pool.agents["cem"], RemoteAgent)
    assert not isinstance(run.pool.agents["sac"], RemoteAgent)  # the global learner stays with the memory
    # the same turns, the same summed-step split, one global update per env step of any agent
    for key in ("summed_steps", "agent_steps", "iterations", "global_updates", "transfers"):
        assert par[key] == seq[key], key
    assert par["transfers"] > 0  # f = -inf: PPO and CEM received policies through the worker
    # every local agent episode reached the memory relay (PPO's rollouts are whole 200-step episodes)
    assert par["episodes"] == seq["episodes"] and par["episodes"]["cem"] > 0
    assert {n: len(c) for n, c in par["curves"].items()} == {n: len(c) for n, c in seq["curves"].items()}
    assert run.worker is None and not multiprocessing.active_children()  # the worker process is gone


def test_worker_runs_are_reproducible(tmp_path):
    a, _ = _run(tmp_path, True, "a")
    b, _ = _run(tmp_path, True, "b")
    assert a["curves"] == b["curves"] and a["final_scores"] == b["final_scores"]
