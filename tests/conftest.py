import json
import os
from pathlib import Path

import pytest


def _is_xdist_controller(config) -> bool:
    """The process that only hands files to xdist's workers (``-n N``): it runs no test and needs no torch."""
    return bool(getattr(config.option, "numprocesses", None)) and not hasattr(config, "workerinput")


def pytest_configure(config):
    # (suite time) torch, torchrl and chdrl are imported where tests run, not in xdist's controller, whose
    # start every worker waits for
    if _is_xdist_controller(config):
        return
    import torch

    from chdrl.runtime.worker import set_worker_start_method

    torch.set_num_threads(1)
    # threads: auto (the recipes' default) divides CHDRL_CORES among a run's processes: one thread each here, so
    # the tests' tiny networks do not oversubscribe the cores (subprocess runs inherit it)
    os.environ.setdefault("CHDRL_CORES", "1")
    # (suite time) the agent workers of the runs made in this process fork from a server that imported torch,
    # torchrl and the agents once, instead of each paying that import in a fresh interpreter; a chdrl process a
    # test starts spawns its own (tests/forked_cli.py), as a user's run does
    set_worker_start_method(
        "forkserver", preload=("chdrl.runtime.setup", "chdrl.runtime.worker", "gymnasium.envs.mujoco")
    )


@pytest.fixture
def make_tiny_recipe():
    from helpers import tiny_recipe

    return tiny_recipe


@pytest.fixture
def tiny_sac():
    """Overrides that make ``recipes/pendulum/sac.yaml`` a 400-step run scored at 0, 200 and 400 (seconds)."""
    return [
        "total_steps=400",
        "eval.every=200",
        "eval.episodes=1",
        "eval.heldout_episodes=1",
        "network.hidden=[16,16]",
        "agents.sac.random_steps=100",
        "agents.sac.update_after=100",
        "agents.sac.batch_size=32",
        "agents.sac.compile=false",
        "agents.sac.updates_per_step=0.25",  # (suite time) no test of it counts SAC's gradient steps
    ]


@pytest.fixture
def small_cspc_pool():
    """CSPC's three agents on Hopper-v5, small (network [32, 24], 64-step PPO rollouts, a population of 4), built
    after ``torch.manual_seed(0)``: ``(pool, recipe)``, closed after the test."""
    from helpers import seeded_pool

    from chdrl.config import load_recipe

    recipe = load_recipe(
        Path(__file__).resolve().parents[1] / "recipes/cspc_hopper.yaml",
        [
            "network.hidden=[32,24]",
            "agents.ppo.rollout_steps=64",
            "agents.ppo.epochs=2",
            "agents.ppo.value_epochs=2",
            "agents.cem.pop_size=4",
            "agents.cem.parents=2",
        ],
    )
    yield from seeded_pool(recipe, "sac", ["cem", "ppo", "sac"])


# `make test` runs one file per xdist worker (--dist loadfile --no-loadscope-reorder): the files go out slowest
# first, by the seconds each file took in a recorded run (tests/durations.json: setup, call and teardown summed per
# file), so neither worker is left with a long file at the end while the other idles. A file the record does not
# know yet goes first. Order only changes the suite's wall time. Record it again after a change that moves it:
#   CHDRL_RECORD_DURATIONS=1 make test        (writes tests/durations.json; docs/development.md)
DURATIONS = Path(__file__).with_name("durations.json")
_SECONDS: dict[str, float] = {}


def pytest_collection_modifyitems(items):
    recorded = json.loads(DURATIONS.read_text()) if DURATIONS.is_file() else {}
    items.sort(key=lambda item: -recorded.get(item.path.name, float("inf")))  # stable within a file


def pytest_runtest_logreport(report):
    name = Path(report.location[0]).name  # (xdist: the controller sees every worker's reports)
    _SECONDS[name] = _SECONDS.get(name, 0.0) + report.duration


def pytest_sessionfinish(session, exitstatus):
    if os.environ.get("CHDRL_RECORD_DURATIONS") and not hasattr(session.config, "workerinput") and _SECONDS:
        ordered = dict(sorted(((k, round(v, 1)) for k, v in _SECONDS.items()), key=lambda kv: -kv[1]))
        DURATIONS.write_text(json.dumps(ordered, indent=1) + "\n")
