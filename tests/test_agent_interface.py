"""One agent interface: an agent defined in its own file (here: this one), registered with its config class,
runs in a CSPC-shaped hierarchy without an edit anywhere in chdrl, in the main process or in the agent worker."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Literal

import pytest
import torch
import yaml
from tensordict import TensorDict

from chdrl.agents import AgentConfig, AgentKind, EnvAgent, Experience, register_agent
from chdrl.config import load_recipe
from chdrl.coop import train
from chdrl.core.errors import RecipeError
from chdrl.core.runlog import RunLog
from chdrl.nets import deterministic_actor


class RandomSearchConfig(AgentConfig):
    type: Literal["random_search"] = "random_search"
    pop_size: int = 2
    sigma: float = 0.05


class RandomSearchAgent(EnvAgent):
    """A toy population agent: each member plays one episode per generation; the best one is kept and perturbed."""

    kind = AgentKind.POPULATION

    def __init__(self, name, config: RandomSearchConfig, ctx):
        super().__init__(name, config, ctx)
        self._gen = torch.Generator().manual_seed(ctx.seed)
        self.members = [self.new_mean_policy() for _ in range(config.pop_size)]
        self.best = 0
        self.received: list[int] = []  # members that a transfer re-initialised

    @property
    def mean_policy(self):
        return self.members[self.best]

    def set_mean_policy(self, params, member=None) -> None:
        TensorDict.from_module(self.members[member]).data.copy_(params)
        self.received.append(member)

    def explore(self, n_steps: int) -> Iterator[Experience]:
        made, returns = 0, []
        for member in self.members:
            if made >= n_steps:
                break
            with torch.no_grad():
                episode = self.env.rollout(
                    1000, deterministic_actor(member, self.action_spec), break_when_any_done=True
                )
            made += episode.shape[0]
            self.env_steps += episode.shape[0]
            returns.append(float(episode["next", "reward"].sum()))
            yield Experience(episode.shape[0], [episode])
        self.best = max(range(len(returns)), key=returns.__getitem__)
        with torch.no_grad():
            for i, member in enumerate(self.members):
                if i != self.best:
                    TensorDict.from_module(member).data.copy_(TensorDict.from_module(self.members[self.best]).data)
                    for p in member.parameters():
                        p.add_(self.config.sigma * torch.randn(p.shape, generator=self._gen))

    def state_dict(self):
        return {
            **super().state_dict(),
            "members": [m.state_dict() for m in self.members],
            "best": self.best,
            "received": list(self.received),
        }

    def load_state_dict(self, state):
        super().load_state_dict(state)
        for m, s in zip(self.members, state["members"]):
            m.load_state_dict(s)
        self.best, self.received = state["best"], list(state["received"])


register_agent("random_search", RandomSearchAgent, RandomSearchConfig)


def _recipe(tmp_path: Path, member: int | None = 0, worker: bool = False):
    transfer = {"src": "sac", "dst": "rs"} if member is None else {"src": "sac", "dst": "rs", "member": member}
    raw = {
        "name": "cspc_shaped",
        "method": "CSPC",
        "env": "Pendulum-v1",
        "seed": 0,
        "total_steps": 1600,
        "network": {"hidden": [16, 16]},
        "eval": {"episodes": 1, "heldout_episodes": 1},
        "memory": {"global_capacity": 10000, "local_capacity": 2000, "min_local": 200},
        "checkpoint": {"every": None},
        "coop": {
            "global_agent": "sac",
            "order": ["rs", "ppo", "sac"],
            "warmup_steps": 400,
            "iteration_steps": 400,
            "gap": "always",
            "worker": worker,
            "transfers": [transfer, {"src": "sac", "dst": "ppo"}],
        },
        "agents": {
            "sac": {
                "type": "sac",
                "batch_size": 32,
                "random_steps": 200,
                "update_after": 200,
                "compile": False,
                "updates_per_step": 0.25,  # the new agent is under test, not SAC's gradient steps
            },
            "ppo": {"type": "ppo", "rollout_steps": 200, "epochs": 2, "value_epochs": 2},
            "rs": {"type": "random_search", "pop_size": 2},
        },
    }
    path = tmp_path / "recipe.yaml"
    path.write_text(yaml.safe_dump(raw))
    return load_recipe(path)


def test_the_hierarchy_check_reads_the_new_agents_kind_from_the_registry(tmp_path):
    with pytest.raises(RecipeError, match=r"coop.transfers.0.member' is required for population agent 'rs'"):
        _recipe(tmp_path, member=None)
    with pytest.raises(RecipeError, match=r">= pop_size 2 of 'rs'"):
        _recipe(tmp_path, member=2)


@pytest.mark.parametrize("worker", [False, True], ids=["main_process", "agent_worker"])
def test_a_population_agent_defined_in_a_test_file_runs_in_a_cspc_hierarchy(tmp_path, worker):
    recipe = _recipe(tmp_path, worker=worker)
    log = RunLog(recipe, root=tmp_path)
    summary = train(recipe, log, progress=False)
    log.close()
    events = [e for e in map(json.loads, (log.dir / "events.jsonl").read_text().splitlines()) if e["kind"] != "code"]
    # warm-up 400 (SAC); iteration 1: rs 400 (two 200-step episodes), ppo 400, sac 400 (1600)
    assert summary["agent_steps"] == {"sac": 800, "ppo": 400, "rs": 400}
    assert summary["episodes"]["rs"] == 2  # its episodes went through the memory relay
    # f = -inf: SAC's mean policy moved into member 0 at the warm-up's end and after iteration 1
    assert [(e["summed_step"], e["dst"], e["member"]) for e in events if e["dst"] == "rs"] == [
        (400, "rs", 0),
        (1600, "rs", 0),
    ]
    assert set(summary["final_scores"]) == {"sac", "ppo", "rs"}
