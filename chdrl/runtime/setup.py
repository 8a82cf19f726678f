"""What every run needs: seeding, threads, the agents' context."""

from __future__ import annotations

import numpy as np
import torch

from chdrl.agents import AgentContext, build_agent
from chdrl.core.cores import available_cores, configure_threads
from chdrl.core.errors import ChdrlError
from chdrl.core.seeding import agent_seed, seed_everything, worker_seed
from chdrl.runtime.worker import WORKER_KINDS, AgentWorker, RemoteAgent, in_worker


def check_device(device: str) -> None:
    """This machine can run on the recipe's (validated) ``device``; else a one-line error saying what to do."""
    if torch.device(device).type == "cuda" and not torch.cuda.is_available():
        raise ChdrlError(
            f"device: {device} asked for, but this torch has no CUDA device "
            f"(torch.cuda.is_available() is False); set device: cpu"
        )


def available_memory() -> int | None:
    """Bytes this machine can still give a process (``MemAvailable`` in ``/proc/meminfo``); None: unknown."""
    try:
        for line in open("/proc/meminfo"):
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


GENEROUS_TRANSITION_BYTES = 4096  # more than a transition of any MuJoCo task (Humanoid-v5: about 2.8 KB)


def check_memory_fits(recipe) -> None:
    """The replay memory's in-RAM storage (allocated at full capacity on its first write) fits in this machine's
    available memory; else a one-line error naming the key, before the run directory exists."""
    from chdrl.agents import AGENTS
    from chdrl.agents.base import AgentKind

    m = recipe.memory
    if m.storage != "memory" or not any(AGENTS[c.type].kind is AgentKind.OFF_POLICY for c in recipe.agents.values()):
        return
    available = available_memory()
    local = m.local_capacity if recipe.coop is not None and m.use_local else 0
    if available is None or (m.global_capacity + local) * GENEROUS_TRANSITION_BYTES <= available:
        return  # fits whatever the env (no env made for the check)
    import gymnasium as gym

    from chdrl.memory import bytes_per_transition

    spec_env = gym.make(recipe.env)
    try:
        obs, act = int(np.prod(spec_env.observation_space.shape)), int(np.prod(spec_env.action_space.shape))
    finally:
        spec_env.close()
    need = bytes_per_transition(obs, act) * (m.global_capacity + local)
    if need > available:
        key = "memory.global_capacity" if m.global_capacity >= local else "memory.local_capacity"
        raise ChdrlError(
            f"recipe key '{key}': the replay memory needs {need / 2**30:.1f} GiB in RAM "
            f"({m.global_capacity} + {local} transitions of {recipe.env}), this machine has "
            f"{available / 2**30:.1f} GiB available; lower it, or set memory.storage=memmap"
        )


def run_processes(recipe) -> int:
    """Processes a run starts: the main one, plus the agent worker when the recipe has one with agents in it."""
    from chdrl.agents import AGENTS

    coop = recipe.coop
    worker = (
        coop is not None
        and coop.worker
        and any(AGENTS[cfg.type].kind in WORKER_KINDS for cfg in recipe.agents.values())
    )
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
    coop = recipe.coop
    name = list(recipe.agents)[index]
    return AgentContext(
        env_id=recipe.env,
        seed=agent_seed(recipe.seed, index),
        hidden=list(recipe.network.hidden),
        activation=recipe.network.activation,
        device=recipe.device,
        max_episode_steps=recipe.eval.max_episode_steps,
        flush_denormal=recipe.flush_denormal,
        whole_generations=coop is not None and coop.turns == "reference",
        bias_init=recipe.network.bias_init,
        whole_episodes=coop is not None and coop.own_turn == "episodes" and name == coop.global_agent,
    )


def _check_env_reach(recipe) -> None:
    """An env of ``chdrl.register_env`` lives in this process: refuse, in one line, a run that would need it in
    another one."""
    from chdrl.core.envs import registered_env
    from chdrl.core.errors import ChdrlError

    if not registered_env(recipe.env):
        return
    fix = "or register the env with gymnasium.register (a string entry point), which every process can import"
    if recipe.coop is not None and recipe.coop.worker:
        raise ChdrlError(
            f"env '{recipe.env}' comes from chdrl.register_env in this process, but coop.worker runs "
            f"agents in another process; set coop.worker=false, {fix}"
        )
    for name, cfg in recipe.agents.items():
        if getattr(cfg, "eval_workers", 1) > 1:
            raise ChdrlError(
                f"env '{recipe.env}' comes from chdrl.register_env in this process, but "
                f"agents.{name}.eval_workers plays episodes on Ray workers; set it to 1, {fix}"
            )


def build_agents(recipe) -> dict:
    _check_env_reach(recipe)
    return {
        name: build_agent(name, cfg, agent_context(recipe, i)) for i, (name, cfg) in enumerate(recipe.agents.items())
    }


def start_worker(
    agents: dict,
    contexts: dict,
    threads: int,
    flush_denormal: bool = False,
    seed: int = 0,
    backend: str = "process",
    timeout_s: float | None = None,
):
    """Move the agents that may run in a worker there, in the state built here (weights, env RNG, ...).

    ``backend``: a local process (:class:`AgentWorker`) or a Ray actor (``chdrl.runtime.ray_worker``); all of them
    in one worker, whose global random streams (torch, numpy, random) are seeded with :func:`worker_seed`.
    ``timeout_s``: a process worker silent this long is killed (``coop.worker_timeout_s``; None: the default).
    Returns the worker (None when no agent moves) and the pool's new name -> agent map.
    """
    moving = [n for n, a in agents.items() if in_worker(a)]
    if not moving:
        return None, agents
    specs = [(n, type(agents[n]), agents[n].config, contexts[n]) for n in moving]
    if backend == "ray":
        from chdrl.runtime.ray_worker import RayAgentWorker  # Ray is imported only for a Ray worker

        worker = RayAgentWorker(specs, threads, flush_denormal, cores=max(threads, available_cores()))
    else:
        worker = AgentWorker(specs, threads, flush_denormal, timeout_s=timeout_s)
    out = dict(agents)
    for name in moving:
        local = agents[name]
        worker.call("load_state_dict", name, local.state_dict())
        out[name] = RemoteAgent(worker, name, local)
        local.close()
    worker.call("seed", None, worker_seed(seed))  # its own stream, derived from the run's seed
    return worker, out
