"""coop.worker: PPO and CEM in a second process make the same schedule, the same memory traffic, reproducibly; so
does the worker as a Ray actor, and a population's member episodes on Ray workers equal those played in turn."""

import multiprocessing

import pytest
import torch
from helpers import ROOT
from helpers import TINY_CSPC_OVERRIDES as OVERRIDES
from tensordict import TensorDict

from chdrl.config import load_recipe
from chdrl.coop.run import Run
from chdrl.core.runlog import RunLog
from chdrl.runtime.setup import agent_context, build_agent
from chdrl.runtime.worker import RemoteAgent

TINY = [o for o in OVERRIDES if not o.startswith("checkpoint")] + ["checkpoint.every=null"]


def _run(tmp_path, worker: bool, tag: str, extra=()) -> tuple[dict, Run]:
    recipe = load_recipe(ROOT / "recipes/cspc_hopper.yaml", TINY + [f"coop.worker={str(worker).lower()}", *extra])
    log = RunLog(recipe, root=tmp_path / tag)
    run = Run(recipe, log, progress=False)
    summary = run.train()
    log.close()
    return summary, run


@pytest.fixture(scope="module")
def in_worker(tmp_path_factory) -> tuple[dict, Run]:
    """The tiny run with PPO and CEM in the worker process, made once for the two tests that compare with it."""
    return _run(tmp_path_factory.mktemp("worker"), True, "par")


def test_worker_keeps_schedule_memory_traffic_and_transfers(tmp_path, in_worker):
    seq, _ = _run(tmp_path, False, "seq")
    par, run = in_worker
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


@pytest.mark.parametrize("worker", [False, True])
def test_a_budget_met_mid_generation_ends_the_run_at_the_generations_end(tmp_path, worker):
    """coop.turns: reference runs CEM in whole generations (4 members x 200 steps). A budget of 1000 is met
    two episodes into the first iteration's CEM turn (600 + 400): the run ends with that turn, at 1400, and
    scores every agent there. With the agents in a worker the last scoring must not read the turn's
    unconsumed chunks as scores (it did: a float() of an Experience at the run's end)."""
    summary, run = _run(
        tmp_path,
        worker,
        "w" if worker else "s",
        ["coop.turns=reference", "agents.cem.pop_size=4", "agents.cem.parents=2", "total_steps=1000"],
    )
    assert summary["summed_steps"] == 1400 and summary["agent_steps"]["cem"] == 800
    assert summary["agent_steps"]["ppo"] == 0  # the budget is met: no turn after CEM's
    assert {name: curve[-1][0] for name, curve in summary["curves"].items()} == {"sac": 1400, "ppo": 1400, "cem": 1400}
    assert all(isinstance(score, float) for score in summary["final_scores"].values())
    # the budget is a cap: the scoring at 1400 is recorded but counts in no figure; the final scores are the
    # warm-up's end (600, every agent scored), and the held-out final policy is the elite's as scored there
    assert summary["scorings_past_budget"] == [1400] and summary["budget"] == 1000
    within = {n: [(s, v) for s, v in c if s <= 1000] for n, c in summary["curves"].items()}
    assert summary["final_scores"] == {n: c[-1][1] for n, c in within.items()}
    assert summary["best_score"] == max(v for c in within.values() for _, v in c)
    assert max(s for s, _ in summary["curve"]) == 600
    assert summary["heldout"]["final_step"] == 600 and summary["heldout"]["best_step"] <= 1000
    assert summary["heldout"]["agent"] == summary["elite_agent"] == run.scores.at_budget.agent


def _events(run: Run) -> str:
    return "".join(
        line for line in (run.run_log.dir / "events.jsonl").read_text().splitlines(True) if '"kind": "code"' not in line
    )


def test_worker_draws_its_own_random_stream_derived_from_the_seed(tmp_path):
    """The worker is seeded from the run's seed (worker_seed), not handed a copy of the main process's state:
    its torch stream is not the main one, and it is the one ``seed_everything(worker_seed(seed))`` gives, a
    function of the seed alone (so the same for the same seed)."""
    import torch

    from chdrl.core.seeding import seed_everything, worker_seed

    recipe = load_recipe(ROOT / "recipes/cspc_hopper.yaml", TINY + ["coop.worker=true"])
    log = RunLog(recipe, root=tmp_path)
    run = Run(recipe, log, progress=False)
    main_state = torch.get_rng_state()
    worker_state = run.worker.call("rng", None)["torch"]
    run.close()
    log.close()
    assert not torch.equal(worker_state, main_state)  # not a copy of this process's stream
    seed_everything(worker_seed(recipe.seed))
    assert torch.equal(worker_state, torch.get_rng_state())


def test_a_worker_starts_by_spawn_or_from_a_forkserver_and_nothing_else():
    """``set_worker_start_method``: spawn (a run's default) or a forkserver (this suite's in-process runs,
    tests/conftest.py); a plain fork of a process that holds torch state is refused in one line."""
    from chdrl.core.errors import ChdrlError
    from chdrl.runtime import worker

    assert worker._START["method"] == "forkserver"  # (conftest) and the other tests here ran their workers so
    with pytest.raises(ChdrlError, match=r"worker start method 'fork': use 'spawn' or 'forkserver'"):
        worker.set_worker_start_method("fork")
    assert worker._START["method"] == "forkserver"  # a refused method changes nothing


# --- on Ray (chdrl[ray]): one local Ray for the file (a Ray start is seconds; a run uses a Ray it finds started) -


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    from chdrl.core.ray_runtime import connect_ray

    connect_ray(2)
    yield ray
    ray.shutdown()


def test_worker_runs_are_reproducible_on_a_process_and_on_ray(tmp_path, in_worker, local_ray):
    """A run with its worker in a process and the same run with it in a Ray actor (coop.backend: ray, a local
    Ray), each from scratch: the same eval curves, final scores and transfer events."""
    a, run_a = in_worker
    on_ray, run_ray = _run(tmp_path, True, "ray", ["coop.backend=ray"])
    assert on_ray["curves"] == a["curves"] and on_ray["final_scores"] == a["final_scores"]
    assert _events(run_ray) == _events(run_a) and a["transfers"] > 0


def _cem(workers: int):
    recipe = load_recipe(
        ROOT / "recipes/pendulum/cspc.yaml",
        [
            "network.hidden=[16,16]",
            "agents.cem.pop_size=4",
            "agents.cem.parents=2",
            "agents.cem.sigma_init=0.1",
            f"agents.cem.eval_workers={workers}",
        ],
    )
    torch.manual_seed(0)
    return build_agent("cem", recipe.agents["cem"], agent_context(recipe, 2))


def _turns(agent, donor):
    out = []
    for turn in range(4):  # 400 steps = 2 of a generation's 4 members a turn (200-step episodes)
        for exp in agent.explore(400):
            out.append((exp.steps, exp.episodes[0]["next", "reward"].clone(), exp.info))
        if turn == 0:  # a transfer into the member the next turn would play second
            agent.set_mean_policy(donor, member=3)
    return out, agent.mu.clone(), agent.cov.clone(), list(agent.fitness)


def test_parallel_member_episodes_equal_sequential_ones(local_ray):
    """agents.cem.eval_workers: a generation's member episodes on Ray workers are the episodes played one after
    another: the same fitness, episodes and search distribution, a transfer into a member mid-generation
    included."""
    sequential = _cem(1)
    donor = TensorDict.from_module(sequential.new_mean_policy()).detach().clone()
    want = _turns(sequential, donor)
    got = _turns(_cem(2), donor)
    assert len(got[0]) == len(want[0]) == 8
    for (s1, r1, i1), (s2, r2, i2) in zip(got[0], want[0]):
        assert s1 == s2 and torch.equal(r1, r2) and i1 == i2
    assert torch.equal(got[1], want[1]) and torch.equal(got[2], want[2]) and got[3] == want[3]
