"""Recipe schema: typed, strict sections of a recipe YAML.

Every section forbids unknown keys; values are type-checked by pydantic. Agent sections are
looked up by their ``type`` in :data:`AGENT_CONFIGS`, so a new agent (TD3, A2C, CMA-ES) registers
its config class with :func:`register_agent_config` and needs no change here.
Defaults are the reference CSPC values (``shared/paper/REFERENCE_NOTES.md``).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt, NonNegativeInt, field_validator


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class NetworkConfig(Section):
    """Sizes shared by every agent of a run, so mean policies mu_phi can move between them."""

    hidden: list[PositiveInt] = Field(default_factory=lambda: [400, 300])
    activation: Literal["relu", "tanh", "elu"] = "relu"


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
    # scored deterministically on this many episodes from held-out start states (chdrl/heldout.py); 0: off
    heldout_episodes: NonNegativeInt = 20


class MemoryConfig(Section):
    """Local-global memory (paper: LGM). ``use_local: false`` is CSPC-LM, ``share_global: false`` CSPC-GM."""

    global_capacity: PositiveInt = 1_000_000
    local_capacity: PositiveInt = 20_000
    p_local: float = Field(0.3, ge=0.0, le=1.0)
    min_local: NonNegativeInt = 10_000
    use_local: bool = True
    share_global: bool = True
    # reference: nothing goes to local memory during the warm-up T_g (its write threshold is -inf then)
    local_during_warmup: bool = False
    # memmap: both memories in files (LazyMemmapStorage) under the run's memory folder; checkpoints then
    # reference the files instead of holding the transitions (chdrl/memory/local_global.py)
    storage: Literal["memory", "memmap"] = "memory"


class CheckpointConfig(Section):
    every: PositiveInt | None = 50_000  # summed env steps between checkpoints (at the next turn end); None: off
    keep: PositiveInt = 2  # the last K checkpoints are kept


class AgentConfig(Section):
    type: str
    hidden: list[PositiveInt] | None = None  # None: network.hidden (agents that swap policies must agree)


class SACConfig(AgentConfig):
    type: Literal["sac"] = "sac"
    variant: Literal["value", "twin_q"] = "value"  # value: SAC with V(s) (reference); twin_q: SAC v2
    lr: PositiveFloat = 1e-3
    batch_size: PositiveInt = 100
    gamma: float = Field(0.99, gt=0.0, le=1.0)
    polyak: float = Field(0.995, ge=0.0, lt=1.0)  # target <- polyak * target + (1 - polyak) * online
    alpha: PositiveFloat = 0.2
    auto_alpha: bool = False
    random_steps: NonNegativeInt = 10_000  # first steps with uniform random actions
    update_after: NonNegativeInt = 1_000  # no gradient step before the memory holds this many
    updates_per_step: PositiveFloat = 1.0
    frames_per_batch: PositiveInt = 1  # collector batch; updates stay at updates_per_step per frame
    log_std_min: float = -20.0
    log_std_max: float = 2.0
    # reference: log-std = min + (max - min) (tanh(x) + 1) / 2 (a gradient everywhere); clamp: hard clip
    log_std_bound: Literal["tanh", "clamp"] = "tanh"
    # value variant: each Q regressed on the whole batch (reference, SpinningUp); halves: TorchRL's SACLoss,
    # Q_i on the i-th half of the batch (what impl: torchrl computes)
    q_batch: Literal["full", "halves"] = "full"
    loss_function: Literal["l2", "smooth_l1"] = "l2"
    # hot path (bench/RESULTS.md): "lean" computes what TorchRL's SACLoss computes, with less overhead
    impl: Literal["lean", "torchrl"] = "lean"
    precision: Literal["float32", "bfloat16"] = "float32"  # bfloat16: the networks in autocast, the rest float32
    # torch.compile of the loss; reduce-overhead = CUDA graphs (device: cuda only)
    compile: Literal[False, "default", "max-autotune-no-cudagraphs", "reduce-overhead"] = False
    fused_adam: bool = True  # one fused Adam kernel where the device supports it (else foreach)


class PPOConfig(AgentConfig):
    type: Literal["ppo"] = "ppo"
    rollout_steps: PositiveInt = 1000
    epochs: PositiveInt = 80  # policy passes over the rollout (SpinningUp train_pi_iters)
    value_epochs: PositiveInt = 80  # critic passes (SpinningUp train_v_iters)
    minibatch_size: PositiveInt | None = None  # None: full batch, as SpinningUp
    target_kl: PositiveFloat | None = 0.01  # early stop policy passes at KL > 1.5 * target_kl
    clip: PositiveFloat = 0.2
    gamma: float = Field(0.99, gt=0.0, le=1.0)
    lam: float = Field(0.97, ge=0.0, le=1.0)  # GAE lambda of the advantages
    # the critic's regression target: reward_to_go (reference, SpinningUp: the discounted return,
    # bootstrapped with V at a rollout cut) or lambda_return (GAE's advantage + V)
    value_target: Literal["reward_to_go", "lambda_return"] = "reward_to_go"
    pi_lr: PositiveFloat = 3e-4
    vf_lr: PositiveFloat = 1e-3
    entropy_coeff: float = Field(0.0, ge=0.0)
    log_std_init: float = -0.5
    max_grad_norm: PositiveFloat | None = None


class CEMConfig(AgentConfig):
    type: Literal["cem"] = "cem"
    pop_size: PositiveInt = 10
    parents: PositiveInt | None = None  # None: pop_size // 2
    sigma_init: PositiveFloat = 1e-3  # the initial VARIANCE of each parameter (CEM-RL sepCEM), std sqrt(1e-3)
    damp: PositiveFloat = 1e-3
    damp_limit: PositiveFloat = 1e-5
    damp_tau: float = Field(0.95, ge=0.0, le=1.0)
    antithetic: bool = True
    elitism: bool = False
    # > 1: a generation's members play their episodes in parallel on Ray workers (chdrl[ray];
    # chdrl/agents/parallel_episodes.py), the very episodes they would play one after another
    eval_workers: PositiveInt = 1


AGENT_CONFIGS: dict[str, type[AgentConfig]] = {"sac": SACConfig, "ppo": PPOConfig, "cem": CEMConfig}


def register_agent_config(type_name: str, config_cls: type[AgentConfig]) -> None:
    AGENT_CONFIGS[type_name] = config_cls


class TransferEdge(Section):
    """One arrow of the hierarchy: ``src``'s mean policy may move to ``dst`` (to population ``member``)."""

    src: str
    dst: str
    member: NonNegativeInt | None = None  # population slot for a population destination
    value: bool = True  # also copy src's V(s) into dst's critic when both have one


class CoopConfig(Section):
    """The cooperative loop (Algorithm 1): the hierarchy, T_g, T, f and the CE switch."""

    global_agent: str = "sac"
    order: list[str] | None = None  # exploration order each iteration; None: agents' order
    warmup_steps: NonNegativeInt = 50_000  # T_g
    iteration_steps: PositiveInt = 10_000  # T
    gap: float = 100.0  # f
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
    # the second core: on-policy / population agents explore, update and are evaluated in a worker
    # process, pipelined with the global agent's updates (chdrl/loop/worker.py)
    worker: bool = False
    # where that worker runs: a local process, or a Ray actor (chdrl/loop/ray_worker.py; chdrl[ray]) on this
    # machine or the cluster at RAY_ADDRESS; the same seed gives the same curves either way
    backend: Literal["process", "ray"] = "process"


class RecipeModel(Section):
    name: str  # the run directory's name starts with it: a plain name (no path separator, not '.' or '..')
    method: str | None = None  # label in reports; defaults to name
    env: str
    seed: NonNegativeInt = 0
    total_steps: PositiveInt
    # torch intra-op threads per process; auto: the cores this process may use (CHDRL_CORES when a
    # study or --jobs shares the machine) divided by the processes the run starts (SAC alone on 2 cores: 2;
    # CSPC with its worker: 1 + 1)
    threads: PositiveInt | Literal["auto"] = "auto"
    # flush denormal floats to zero (CPU FTZ/DAZ). Adam's second moments of tiny gradients fall below
    # 1.2e-38 in Hopper runs, and float arithmetic on them is many times slower (bench/RESULTS.md section 2).
    # Values below 1.2e-38 do not matter to an RL run; false reproduces PyTorch's default.
    flush_denormal: bool = True
    device: str = "cpu"
    run_dir: str = "runs"
    # cheap per-scoring scalars that explain a run (chdrl/loop/diagnostics.py); they change nothing it computes
    diagnostics: bool = True
    network: NetworkConfig = Field(default_factory=NetworkConfig)
    eval: EvalConfig = Field(default_factory=EvalConfig)
    memory: MemoryConfig = Field(default_factory=MemoryConfig)
    checkpoint: CheckpointConfig = Field(default_factory=CheckpointConfig)
    loggers: list[Literal["tensorboard", "wandb"]] = Field(default_factory=list)  # besides CSV, always written
    agents: dict[str, dict[str, Any]]
    coop: CoopConfig | None = None

    @field_validator("name")
    @classmethod
    def _plain_name(cls, value: str) -> str:
        if not value or "/" in value or "\\" in value or value in (".", "..") or "\0" in value:
            raise ValueError("give a plain name (no '/', no '..'), e.g. cspc_hopper: run directories are named "
                             "<name>_seed<seed>")
        return value
