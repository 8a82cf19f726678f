import io
import os

import pytest
import torch

torch.set_num_threads(1)
# threads: auto (the recipes' default) divides CHDRL_CORES among a run's processes: one thread each here, so
# the tests' tiny networks do not oversubscribe the cores (subprocess runs inherit it)
os.environ.setdefault("CHDRL_CORES", "1")


def tiny_recipe(agent: dict, *, env="Pendulum-v1", steps=2000, hidden=(32, 32), every=None, episodes=2, **top):
    base = {"name": f"test_{agent['type']}", "env": env, "seed": 0, "total_steps": steps,
            "network": {"hidden": list(hidden)}, "eval": {"episodes": episodes, "every": every or steps},
            "memory": {"global_capacity": 50_000}, "agents": {agent["type"]: agent}}
    base.update(top)
    return base


@pytest.fixture
def make_tiny_recipe():
    return tiny_recipe


def checkpoint_roundtrip(state):
    """A checkpoint's way: through torch.save / torch.load, so no tensor is shared with the live agent."""
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return torch.load(buffer, weights_only=False)


# `make test` runs one file per xdist worker (--dist loadfile --no-loadscope-reorder): the files go out in this
# order, the slowest first (summed test + fixture seconds from `make test`'s durations, session 15; test_resume.py
# second since the signal tests joined it, session 18), so neither worker is left with a long file at the end
# while the other idles. Order only changes the suite's wall time.
SLOWEST_FIRST = ("test_study.py", "test_resume.py", "test_cooperative.py", "test_learning.py", "test_safety.py",
                 "test_bench_smoke.py", "test_report.py", "test_worker.py", "test_agent_interface.py",
                 "test_new_instances.py", "test_td3.py", "test_cli.py", "test_diagnostics.py", "test_parallel_episodes.py",
                 "test_a2c.py", "test_cmaes.py")


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: the rest keep their order
