"""Recipe schema: typed, strict sections of a recipe YAML.

Every section forbids unknown keys; values are type-checked by pydantic. Each agent section is validated
by the config class registered with its agent (:func:`chdrl.agents.register_agent`: each agent module holds
its config), the memory section by :class:`chdrl.memory.config.MemoryConfig`. Defaults are the reference
CSPC values (docs/reference-code.md: the authors' code).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field, NonNegativeInt, PositiveInt, field_validator, model_validator

from chdrl.core.section import KeyProblem, Section
from chdrl.memory.config import MemoryConfig


class NetworkConfig(Section):
    """Sizes shared by every agent of a run, so mean policies mu_phi can move between them."""

    # hidden layer sizes of every actor and critic (the paper: 400, 300)
    hidden: list[PositiveInt] = Field(default_factory=lambda: [400, 300])
    activation: Literal["relu", "tanh", "elu"] = "relu"  # hidden activation of every network
    # zero: every MLP layer (actor trunks, V and Q critics) starts with zero bias (the reference's _core.py); the
    # mean and log-std heads keep PyTorch's default. default: PyTorch's default everywhere
    bias_init: Literal["default", "zero"] = "default"


class EvalConfig(Section):
    episodes: PositiveInt = 5  # paper: average return over five episodes
    every: PositiveInt = 5000  # summed env steps between evaluations (single-agent runs)
    max_episode_steps: PositiveInt | None = None  # None: the env's own time limit
    # reference: every scoring of every agent runs on the same K start states (an evaluation env seeded
    # seed + 100 each time), so the gap test f compares like with like; false: one continuing stream per agent
    same_start_states: bool = True
    # agents scored with sampled actions (the reference scores SAC and PPO so: its test_policy samples); their
    # draws come from a stream of their own, so scoring leaves training as it was. []: every agent deterministic
    sampled_agents: list[str] = Field(default_factory=list)
    # at the run's end: the reported agent's final policy, and the policy its best in-run score selected, each
    # scored deterministically on this many episodes from held-out start states (chdrl/coop/heldout.py); 0: off
    heldout_episodes: NonNegativeInt = 20
    # the max average return (summary.json's best_score, Table 1): start - the highest of every scoring, step 0
    # and the warm-up's included; first_iteration - of the scorings from the first iteration on (the reference's
    # MaxTestScore). summary.json keeps both figures (max_all_scorings, max_from_first_iteration)
    max_from: Literal["start", "first_iteration"] = "start"


class CheckpointConfig(Section):
    every: PositiveInt | None = 50_000  # summed env steps between checkpoints (at the next turn end); None: off
    keep: PositiveInt = 2  # the last K checkpoints are kept


class TransferEdge(Section):
    """One arrow of the hierarchy: ``src``'s mean policy may move to ``dst`` (to population ``member``)."""

    src: str  # the agent whose mean policy moves
    dst: str  # the agent that receives it
    member: NonNegativeInt | None = None  # population slot for a population destination
    value: bool = True  # also copy src's V(s) into dst's critic when both have one


class CoopConfig(Section):
    """The cooperative loop (Algorithm 1): the hierarchy, T_g, T, f and the CE switch."""

    global_agent: str = "sac"  # the global, off-policy agent: it alone explores the warm-up and replays the memory
    order: list[str] | None = None  # exploration order each iteration; None: agents' order
    warmup_steps: NonNegativeInt = 50_000  # T_g
    iteration_steps: PositiveInt = 10_000  # T
    # f: an arrow fires when S_src - S_dst > f; a finite number >= 0, or always (every arrow fires at every
    # decision, whatever the scores: smoke tests)
    gap: float | Literal["always"] = 100.0
    # the arrows src -> dst of the hierarchical policy transfer (CE), below
    transfers: list[TransferEdge] = Field(default_factory=list)
    cooperative_exploration: bool = True  # False: CSPC-CE ablation, no transfer at all
    global_updates: Literal["all_steps", "own_steps"] = "all_steps"  # all_steps: Algorithm 1 line 6
    # reference: right after T_g all agents are scored and the transfers decided once, before the first
    # iteration (PPO and CEM may start it from SAC's policy); false: only the global agent is scored there
    transfer_after_warmup: bool = True
    # reference: after a transfer into a population member, every later turn of the population agent starts
    # by writing the source's newest transferred policy into that member again (its engines.py never resets
    # the "transferred" flags); false: the member is written once, at the transfer
    reinject: bool = False
    # fixed: every turn lasts T (iteration_steps). reference: the iteration's first agent (the population
    # agent) runs whole generations from a target that starts at T and becomes min(turn_cap, steps it made)
    # once it made more than T; the iteration's other turns last as many steps as that first turn made
    turns: Literal["fixed", "reference"] = "fixed"
    turn_cap: PositiveInt = 10_000  # the reference's bound on the first agent's target (its engines.py: 1e4)
    warmup_turn_steps: PositiveInt | None = None  # the warm-up's turn length (each scored); None: iteration_steps
    # per_step: the global agent's updates for a local turn follow each chunk of it (pipelined with the worker);
    # after_local_turn: one block of them after the turn (the reference's sac.update(cem_timesteps))
    update_timing: Literal["per_step", "after_local_turn"] = "per_step"
    # true: an agent that receives weights starts fresh optimizer moments (Adam's belong to the old parameters);
    # false: it keeps them (the reference: its PPO transfer copies values into the same parameters)
    reset_optimizers: bool = True
    # steps: the global agent's own turns (the warm-up's too) last their steps exactly, one update per step;
    # episodes: they run whole episodes, past their steps to the episode's end, and the global agent's updates
    # for them come as one block after each episode (the reference's sac.py)
    own_turn: Literal["steps", "episodes"] = "steps"
    # the second core: on-policy / population agents explore, update and are evaluated in a worker
    # process, pipelined with the global agent's updates (chdrl/runtime/worker.py)
    worker: bool = False
    # where that worker runs: a local process, or a Ray actor (chdrl/runtime/ray_worker.py; chdrl[ray]) on this
    # machine or the cluster at RAY_ADDRESS; the same seed gives the same curves either way
    backend: Literal["process", "ray"] = "process"
    # seconds a run waits on a process worker (backend: process) that gives no heartbeat before it kills it and
    # stops, exit 4, without a new checkpoint (--resume continues from the last). The worker beats every second
    # whatever it computes; stopped (SIGSTOP) or frozen, it does not. Once a stop was asked for (SIGTERM, SIGINT,
    # SIGUSR1): at most 10 s, then exit 128 + signal
    worker_timeout_s: float = 60.0

    @model_validator(mode="after")
    def _timeout_is_positive_and_finite(self) -> CoopConfig:
        value = self.worker_timeout_s
        if not (math.isfinite(value) and value > 0):
            raise KeyProblem(
                "worker_timeout_s",
                f"the seconds to wait on a silent agent worker must be a positive finite number, e.g. 60; got {value}",
            )
        return self

    @model_validator(mode="after")
    def _gap_is_finite_and_not_negative(self) -> CoopConfig:
        gap = self.gap
        if gap != "always" and not (math.isfinite(gap) and gap >= 0):
            raise KeyProblem(
                "gap",
                f"f must be a finite number >= 0 (an arrow fires when S_src - S_dst > f), or "
                f"always (every arrow fires at every decision); got {gap}",
            )
        return self


class RecipeModel(Section):
    name: str  # the run directory's name starts with it: a plain name (no path separator, not '.' or '..')
    method: str | None = None  # label in reports; defaults to name
    env: str  # gymnasium env id, e.g. Hopper-v5 (MuJoCo tasks: -v5)
    seed: NonNegativeInt = 0  # the run's seed; every random stream derives from it (chdrl/core/seeding.py)
    total_steps: PositiveInt  # budget in summed env steps over all agents (warm-up included, evaluation excluded)
    # torch intra-op threads per process; auto: the cores this process may use (CHDRL_CORES when a
    # study or --jobs shares the machine) divided by the processes the run starts (SAC alone on 2 cores: 2;
    # CSPC with its worker: 1 + 1)
    threads: PositiveInt | Literal["auto"] = "auto"
    # flush denormal floats to zero (CPU FTZ/DAZ). Adam's second moments of tiny gradients fall below
    # 1.2e-38 in Hopper runs, and float arithmetic on them is many times slower (bench/RESULTS.md section 2).
    # Values below 1.2e-38 do not matter to an RL run; false reproduces PyTorch's default.
    flush_denormal: bool = True
    device: str = "cpu"  # torch device of the networks and the memory: cpu or cuda (population agents stay on the CPU)
    run_dir: str = "runs"  # the folder run directories are made in (chdrl train --run-dir overrides it)
    # cheap per-scoring scalars that explain a run (chdrl/coop/diagnostics.py); they change nothing it computes
    diagnostics: bool = True
    network: NetworkConfig = Field(default_factory=NetworkConfig)
    eval: EvalConfig = Field(default_factory=EvalConfig)
    memory: MemoryConfig = Field(default_factory=MemoryConfig)
    checkpoint: CheckpointConfig = Field(default_factory=CheckpointConfig)
    loggers: list[Literal["tensorboard", "wandb"]] = Field(default_factory=list)  # besides CSV, always written
    # name -> agent section (its type's keys, below); a name is how the hierarchy refers to it
    agents: dict[str, dict[str, Any]]
    # the hierarchy (Algorithm 1); absent: one agent alone, scored every eval.every steps
    coop: CoopConfig | None = None

    @field_validator("name")
    @classmethod
    def _plain_name(cls, value: str) -> str:
        if not value or "/" in value or "\\" in value or value in (".", "..") or "\0" in value:
            raise ValueError(
                "give a plain name (no '/', no '..'), e.g. cspc_hopper: run directories are named <name>_seed<seed>"
            )
        return value
