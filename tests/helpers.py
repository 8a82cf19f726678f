"""Helpers the test files share (``from helpers import ...``; pytest puts tests/ on ``sys.path`` when it loads
tests/conftest.py, which keeps the fixtures and hooks): tiny recipes, a run of one, checkpoint round trips,
seeded pools, a finished run's folder for the report."""

import io
import json
import time
from pathlib import Path

import torch
import yaml

from chdrl.config import load_recipe
from chdrl.coop import train
from chdrl.core.runlog import RunLog

ROOT = Path(__file__).resolve().parents[1]  # the checkout
# For runs whose test is about scheduling, transfers or scoring, not SAC's update count: SAC's gradient steps
# are about half of a tiny run's time (cProfile)
FEWER_UPDATES = "agents.sac.updates_per_step=0.25"

TINY_CSPC_OVERRIDES = [
    "env=Pendulum-v1",
    "total_steps=1400",
    "coop.warmup_steps=600",
    "coop.iteration_steps=400",
    "coop.gap=always",
    "network.hidden=[16,16]",
    "eval.episodes=1",
    "eval.heldout_episodes=1",
    "memory.global_capacity=5000",
    "memory.min_local=200",
    "agents.sac.random_steps=200",
    "agents.sac.update_after=200",
    "agents.sac.batch_size=32",
    "agents.sac.compile=false",
    "agents.ppo.rollout_steps=200",
    "agents.ppo.epochs=2",
    "agents.ppo.value_epochs=2",
    "checkpoint.every=600",
    "checkpoint.keep=2",
    "agents.sac.updates_per_step=0.25",
]  # a tiny CSPC run (1400 steps: warm-up 600, then 400 a turn) for the checkpoint, resume and worker tests;
# a quarter of the updates (suite time; the fractional update credit is checkpointed too)


def tiny_recipe(agent: dict, *, env="Pendulum-v1", steps=2000, hidden=(32, 32), every=None, episodes=2, **top):
    base = {
        "name": f"test_{agent['type']}",
        "env": env,
        "seed": 0,
        "total_steps": steps,
        "network": {"hidden": list(hidden)},
        "eval": {"episodes": episodes, "every": every or steps, "heldout_episodes": 1},
        "memory": {"global_capacity": 50_000},
        "agents": {agent["type"]: agent},
    }
    base.update(top)
    return base


def tiny_coop_recipe(recipe_path, extra=(), steps=3000, warmup=1000, T=600):
    """Pendulum episodes are 200 steps: PPO rollouts of 200 and CEM episodes divide T exactly."""
    base = load_recipe(recipe_path)
    over = [
        "env=Pendulum-v1",
        f"total_steps={steps}",
        f"coop.warmup_steps={warmup}",
        f"coop.iteration_steps={T}",
        "network.hidden=[16,16]",
        "eval.episodes=1",
        "memory.global_capacity=20000",
        "memory.min_local=200",
        "coop.worker=false",
        "eval.heldout_episodes=1",
    ]  # one process here (tests/test_worker.py covers the worker)
    for name, cfg in base.agents.items():
        if cfg.type == "sac":
            over += [
                f"agents.{name}.random_steps=200",
                f"agents.{name}.update_after=200",
                f"agents.{name}.batch_size=32",
                f"agents.{name}.compile=false",
            ]  # eager: no compile time
        elif cfg.type == "ppo":
            over += [f"agents.{name}.rollout_steps=200", f"agents.{name}.epochs=2", f"agents.{name}.value_epochs=2"]
    return load_recipe(recipe_path, over + list(extra))


def run_recipe(tmp_path, recipe):
    log = RunLog(recipe, root=tmp_path)
    summary = train(recipe, log, progress=False)
    log.close()
    events = [e for e in map(json.loads, (log.dir / "events.jsonl").read_text().splitlines()) if e["kind"] != "code"]
    return summary, events, log.dir


def seeded_pool(recipe, global_agent: str, order: list[str]):
    """For a fixture (``yield from``): the recipe's agents built after ``torch.manual_seed(0)``, as a Pool with
    the recipe, closed after the test."""
    from chdrl.coop.pool import Pool
    from chdrl.runtime.setup import build_agents

    torch.manual_seed(0)
    agents = build_agents(recipe)
    try:
        yield Pool(agents, global_agent, order), recipe
    finally:
        for agent in agents.values():
            agent.close()


def checkpoint_roundtrip(state):
    """A checkpoint's way (chdrl.core.checkpoint: encoded, saved, loaded with weights_only, decoded), so no tensor is
    shared with the live agent."""
    from chdrl.core.checkpoint import decode, encode

    buffer = io.BytesIO()
    torch.save(encode(state), buffer)
    buffer.seek(0)
    return decode(torch.load(buffer, weights_only=True))


def resumed_twin(make, advance, next_step):
    """What "resumes exactly" means for an agent: ``a`` is made and advanced; its state goes through a checkpoint's
    round trip into ``b``, made from other initial weights (torch seed 1, not 0). Each then takes ``next_step``
    from the same global torch stream. Returns ``(a, b, next_step(a), next_step(b))``."""
    torch.manual_seed(0)
    a = make()
    advance(a)
    state = checkpoint_roundtrip(a.state_dict())
    torch.manual_seed(1)
    b = make()
    b.load_state_dict(state)
    rng = torch.get_rng_state()

    def from_rng(agent):
        torch.set_rng_state(rng)
        return next_step(agent)

    return a, b, from_rng(a), from_rng(b)


def with_adam_moments(agent) -> None:
    """One rollout and its update: the on-policy ``agent``'s Adam optimizers now hold moments (a transfer resets them)."""
    for _ in agent.explore(64):
        pass
    assert agent.pi_optimizer.state and agent.vf_optimizer.state


def finished_sac_run(root, name: str, seed: int, *, events=(), code_parts=None):
    """A finished SAC run's folder as a run writes it (recipe, eval curve, summary), 200 summed steps on
    Hopper-v5, scores 1, 10 + seed, 20 + seed; ``events``: its events.jsonl lines; ``code_parts``: a
    ``code_parts.json``'s parts (None: no such file)."""
    run = Path(root) / name
    (run / "scalars" / "sac").mkdir(parents=True)
    (run / "recipe.yaml").write_text(
        yaml.safe_dump({"name": name, "method": "SAC", "env": "Hopper-v5", "seed": seed, "total_steps": 200})
    )
    curve = [(0, 1.0), (100, 10.0 + seed), (200, 20.0 + seed)]
    (run / "scalars/sac/eval_score.csv").write_text("".join(f"{s},{v}\n" for s, v in curve))
    if events:
        (run / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    summary = {
        "method": "SAC",
        "env": "Hopper-v5",
        "seed": seed,
        "summed_steps": 200,
        "final_score": curve[-1][1],
        "best_score": curve[-1][1],
        "elite_agent": "sac",
        "curves": {"sac": [list(r) for r in curve]},
    }
    (run / "summary.json").write_text(json.dumps(summary))
    if code_parts is not None:
        (run / "code_parts.json").write_text(json.dumps({"parts": code_parts}))
    return run


def wait_for_checkpoint(proc, run_dir, what: str = "it could be stopped") -> Path:
    """The run folder under ``run_dir`` of a ``chdrl train`` process, once it has written a checkpoint (the process
    still running: asserted)."""
    from chdrl.core.checkpoint import list_checkpoints

    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        runs = list(Path(run_dir).glob("*"))
        if runs and list_checkpoints(runs[0]):
            break
        time.sleep(0.02)
    assert proc.poll() is None, f"the run ended before {what}"
    (run,) = Path(run_dir).iterdir()
    return run


def agent_worker_pid(pid: int) -> int:
    """The agent worker of the ``chdrl train`` process ``pid``: its one spawned child besides multiprocessing's
    resource tracker."""
    children = [int(c) for task in Path(f"/proc/{pid}/task").iterdir() for c in (task / "children").read_text().split()]
    workers = [
        c
        for c in children
        if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()
        and b"resource_tracker" not in Path(f"/proc/{c}/cmdline").read_bytes()
    ]
    assert len(workers) == 1, workers
    return workers[0]


def reports_without_figures(mp) -> None:
    """With the MonkeyPatch ``mp``: ``make_report`` (as ``chdrl.make_report`` and as a study calls it) draws no
    PNG, as ``chdrl report --no-figures``, for tests of what a report's tables say (tests/test_report.py tests
    the figures)."""
    import functools

    import chdrl
    import chdrl.lab.report as report

    tables_only = functools.partial(report.make_report, figures=False)
    mp.setattr(report, "make_report", tables_only)
    mp.setattr(chdrl, "make_report", tables_only)
