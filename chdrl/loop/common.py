"""What every run needs: seeding, threads, the agents' context."""

from __future__ import annotations

import random

import numpy as np
import torch

from chdrl.agents import AgentContext, build_agent
from chdrl.cores import available_cores, configure_threads
from chdrl.errors import ChdrlError


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def check_device(device: str) -> None:
    """This machine can run on the recipe's (validated) ``device``; else a one-line error saying what to do."""
    if torch.device(device).type == "cuda" and not torch.cuda.is_available():
        raise ChdrlError(f"device: {device} asked for, but this torch has no CUDA device "
                         f"(torch.cuda.is_available() is False); set device: cpu")


def run_processes(recipe) -> int:
    """Processes a run starts: the main one, plus the agent worker when the recipe has one with agents in it."""
    from chdrl.agents import AGENTS
    from chdrl.loop.worker import WORKER_KINDS

    coop = recipe.coop
    worker = coop is not None and coop.worker and any(
        AGENTS[cfg.type].kind in WORKER_KINDS for cfg in recipe.agents.values())
    return 2 if worker else 1


def resolve_threads(recipe) -> int:
    """The recipe's ``threads``; ``auto``: the available cores divided by the run's processes (at least 1)."""
    if recipe.threads != "auto":
        return int(recipe.threads)
    return max(1, available_cores() // run_processes(recipe))


def setup_torch(recipe) -> int:
    """Device check, threads and denormal flushing, seeds; returns the threads per process."""
    check_device(recipe.device)
    threads = resolve_threads(recipe)
    configure_threads(threads, recipe.flush_denormal)
    seed_everything(recipe.seed)
    return threads


def agent_context(recipe, index: int = 0) -> AgentContext:
    return AgentContext(env_id=recipe.env, seed=recipe.seed + 1_000 * index, hidden=list(recipe.network.hidden),
                        activation=recipe.network.activation, device=recipe.device,
                        max_episode_steps=recipe.eval.max_episode_steps, flush_denormal=recipe.flush_denormal,
                        whole_generations=recipe.coop is not None and recipe.coop.turns == "reference")


def build_agents(recipe) -> dict:
    return {name: build_agent(name, cfg, agent_context(recipe, i)) for i, (name, cfg) in enumerate(recipe.agents.items())}

