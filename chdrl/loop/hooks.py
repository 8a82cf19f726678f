"""TorchRL trainer hooks of the cooperative loop, each one mechanism of the paper.

* :class:`MemoryRelayHook` - local-global memory writes (LGM, Algorithm 2 lines 9-13).
* :class:`GlobalReplayHook` - the global agent's replay, one Bernoulli-chosen batch per env step
  (LGM, Algorithm 3 lines 3-8; Algorithm 1 line 6).
* :class:`GlobalLearnerStepper` - one gradient step of the global agent (Algorithm 3 line 9).
* :class:`DistinctiveUpdateHook` - local off-policy agents learn by their own rule (DU; C3SAC, 3SAC).
* :class:`ScoreHook` - test scores after each iteration (Algorithm 1 line 10), logging, progress bar.
The policy transfer hook (CE) lives in :mod:`chdrl.transfer`.
"""

from __future__ import annotations

import math

from tensordict import TensorDict, TensorDictBase
from torchrl.trainers import OptimizationStepper, TrainerHookBase

from chdrl.agents import episode_return
from chdrl.loop.pool import Pool
from chdrl.loop.schedule import CooperativeCollector
from chdrl.safety import NonFiniteError, RunStopped


class _Hook(TrainerHookBase):
    stage: str

    def register(self, trainer, name: str | None = None):
        name = name or type(self).__name__
        trainer.register_op(self.stage, self)
        trainer.register_module(name, self)

    def state_dict(self):
        return {}

    def load_state_dict(self, state_dict):
        pass


class MemoryRelayHook(_Hook):
    """Every finished episode goes to global memory, and to local memory when the gating rule holds."""

    stage = "batch_process"

    def __init__(self, pool: Pool, collector: CooperativeCollector, memory, run_log, local_during_warmup: bool = False,
                 diagnostics=None):
        self.pool, self.collector, self.memory, self.run_log = pool, collector, memory, run_log
        self.local_during_warmup, self.diagnostics = local_during_warmup, diagnostics
        self.episodes = {name: 0 for name in pool.agents}
        self.local_episodes = {name: 0 for name in pool.agents}

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        chunk, pool = self.collector.current, self.pool
        agent = pool.agents[chunk.agent]
        step = pool.summed_steps
        # R_m; during the warm-up the reference writes nothing to local memory (its threshold is unset then)
        threshold = math.inf if chunk.phase == "warmup" and not self.local_during_warmup else pool.min_score
        for episode in chunk.experience.episodes:
            ret = episode_return(episode)
            if not math.isfinite(ret):
                raise NonFiniteError(chunk.agent, "reward (episode return)")
            self.run_log.scalar(chunk.agent, "train_return", ret, step)
            self.episodes[chunk.agent] += 1
            to_local = self.memory is not None and self.memory.add_episode(
                episode, from_global_agent=pool.is_global(chunk.agent),
                accepted_transfer=agent.accepted_transfer, episode_return=ret, min_score=threshold)
            self.local_episodes[chunk.agent] += int(to_local)
            if self.diagnostics is not None:
                self.diagnostics.on_episode(chunk.agent, episode.shape[0], ret, to_local, step)
        partial = chunk.experience.partial  # cut at the end of the turn: global memory only (no full return)
        if self.memory is not None and partial is not None:
            self.memory.add_episode(partial, from_global_agent=pool.is_global(chunk.agent), min_score=math.inf)
        for key, value in chunk.experience.info.items():
            self.run_log.scalar(chunk.agent, key, value, step)
        return batch

    def state_dict(self):
        return {"episodes": dict(self.episodes), "local_episodes": dict(self.local_episodes)}

    def load_state_dict(self, state_dict):
        self.episodes.update(state_dict["episodes"])
        self.local_episodes.update(state_dict["local_episodes"])


class GlobalReplayHook(_Hook):
    """Owes the global agent one gradient step per env step, and serves one memory batch per step.

    ``all_steps`` (Algorithm 1 line 6): the global agent updates for every agent's steps; ``own_steps``
    (3SAC): only for its own.
    """

    stage = "batch_process"

    def __init__(self, pool: Pool, collector: CooperativeCollector, memory, all_steps: bool = True):
        self.pool, self.collector, self.memory, self.all_steps = pool, collector, memory, all_steps
        self.remaining = 0
        self.updates = 0

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        chunk, agent = self.collector.current, self.pool.global_agent
        if self.memory is not None and agent.kind == "off_policy" and (
                self.all_steps or self.pool.is_global(chunk.agent)):
            self.remaining = agent.updates_due(chunk.experience.steps, self.pool.summed_steps, len(self.memory))
        return batch

    def sample(self, batch: TensorDictBase) -> TensorDictBase:
        # torchrl 0.14: an op that returns None does not end Trainer.optim_steps (the collector batch is used
        # instead); only StopIteration does, so the quota of owed updates ends with it.
        if self.remaining <= 0:
            raise StopIteration
        self.remaining -= 1
        self.updates += 1
        return self.memory.sample()

    def register(self, trainer, name: str | None = None):
        super().register(trainer, name)
        trainer.register_op("process_optim_batch", self.sample)

    def state_dict(self):
        return {"updates": self.updates}

    def load_state_dict(self, state_dict):
        self.updates = state_dict["updates"]


_NO_METRICS = TensorDict()


class GlobalLearnerStepper(OptimizationStepper):
    """The global agent's own gradient step (its loss, optimizer and target update), once per memory batch."""

    def __init__(self, agent):
        self.agent = agent

    def step(self, trainer, sub_batch: TensorDictBase) -> TensorDictBase:
        # The agent keeps its last losses for logging; an empty result spares the Trainer a per-step
        # detach and running average of every loss key on this hot path.
        self.agent.learn(sub_batch)
        return _NO_METRICS

    def register(self, trainer, name: str = "optimization_stepper"):
        trainer.register_module(name, self)

    def state_dict(self):
        return {}

    def load_state_dict(self, state_dict):
        pass


class _GlobalOnly:
    """Local off-policy agents replay the shared global memory uniformly (3SAC: "only shared global memory")."""

    def __init__(self, memory):
        self.memory = memory

    def __len__(self):
        return self.memory.len_global

    def sample(self, batch_size=None):
        return self.memory.sample_global(batch_size)


class DistinctiveUpdateHook(_Hook):
    """Local off-policy agents take their own gradient steps for their own env steps (DU)."""

    stage = "batch_process"

    def __init__(self, pool: Pool, collector: CooperativeCollector, memory):
        self.pool, self.collector, self.view = pool, collector, _GlobalOnly(memory) if memory is not None else None

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        chunk = self.collector.current
        agent = self.pool.agents[chunk.agent]
        if self.view is not None and agent.kind == "off_policy" and not self.pool.is_global(chunk.agent):
            agent.train(chunk.experience.steps, self.view, summed_steps=agent.env_steps)
        return batch


class ScoreHook(_Hook):
    """Scores every agent (K deterministic episodes, not counted) when an iteration ends (Algorithm 1 line 10).

    During the warm-up only the global agent is scored after each of its turns, except after the last one
    when ``after_warmup`` (the reference): then every agent is scored and the scores are marked fresh, so
    the transfer hook decides once before the first iteration. ``eval_seed`` (the reference: seed + 100)
    reseeds each agent's evaluation env before each scoring: all agents, at every scoring, meet the same K
    start states; None: each agent's evaluation stream goes on from where it was.
    """

    stage = "post_steps"

    def __init__(self, pool: Pool, collector: CooperativeCollector, memory, run_log, episodes: int, bar,
                 replay: GlobalReplayHook, eval_seed: int | None = None, after_warmup: bool = False,
                 diagnostics=None):
        self.pool, self.collector, self.memory, self.run_log = pool, collector, memory, run_log
        self.episodes, self.bar, self.replay, self.diagnostics = episodes, bar, replay, diagnostics
        self.eval_seed, self.after_warmup = eval_seed, after_warmup
        self.curves: dict[str, list[tuple[int, float]]] = {name: [] for name in pool.agents}
        self.fresh = False  # scores from this iteration, not yet acted on by the transfer hook

    def score(self, names) -> None:
        step = self.pool.summed_steps
        self.run_log.scalar("coop", "wall_time_s", self.run_log.elapsed(), step)  # reached step, before scoring
        agents = self.pool.agents
        for name in names:  # agents in a worker process evaluate while the others do
            if hasattr(agents[name], "start_evaluate"):
                agents[name].start_evaluate(self.episodes, self.eval_seed)
        scores = {name: agents[name].evaluate(self.episodes, self.eval_seed) for name in names}
        for name in names:
            agent, score = agents[name], scores[name]
            self.pool.scores[name] = score
            self.curves[name].append((step, score))
            self.run_log.scalar(name, "eval_score", score, step)
            for key, value in (agent.losses() if hasattr(agent, "losses") else {}).items():
                self.run_log.scalar(name, key, value, step)
        if self.memory is not None:
            self.run_log.scalar("memory", "local_fraction", self.memory.local_fraction, step)
            self.run_log.scalar("memory", "len_local", self.memory.len_local, step)
            self.run_log.scalar("memory", "len_global", self.memory.len_global, step)
        self.run_log.scalar("coop", "global_updates", self.replay.updates, step)
        if self.diagnostics is not None:
            self.diagnostics.at_scoring(step)
        self.bar.set_postfix({n: f"{s:.0f}" for n, s in self.pool.scores.items()}, refresh=False)

    def __call__(self) -> None:
        chunk = self.collector.current
        self.bar.update(chunk.experience.steps)
        if chunk.phase == "warmup" and chunk.last_of_turn:
            if self.after_warmup and self.collector.warmup_done:  # T_g reached: score all, transfer once
                self.score(list(self.pool.agents))
                self.fresh = True
            else:
                self.score([self.pool.global_name])
        elif self.collector.iteration_done or self.pool.summed_steps >= self.collector.total_steps:
            self.score(list(self.pool.agents))
            self.fresh = self.collector.iteration_done

    def state_dict(self):
        return {"curves": self.curves}

    def load_state_dict(self, state_dict):
        self.curves = state_dict["curves"]


class CheckpointHook(_Hook):
    """Every ``every`` summed steps, at the end of the turn that crosses it, and at the end of the run.

    Into ``folder``, or where the run directory says (``chdrl.checkpoint.checkpoint_dir``: its
    ``checkpoints.txt``, else ``<run_dir>/checkpoints``), resolved once here.
    """

    stage = "post_steps"

    def __init__(self, collector: CooperativeCollector, run_dir, every: int | None, keep: int, capture, folder=None):
        from chdrl.checkpoint import checkpoint_dir

        self.collector, self.run_dir, self.every, self.keep, self.capture = collector, run_dir, every, keep, capture
        self.folder = checkpoint_dir(run_dir, folder)
        self.next_at = every
        self.signals = None  # a chdrl.safety.StopSignals while the run trains

    def __call__(self) -> None:
        from chdrl.checkpoint import save_checkpoint

        chunk, steps = self.collector.current, self.collector.pool.summed_steps
        if not chunk.last_of_turn:
            return
        due = self.every is not None and steps >= self.next_at
        stop = self.signals is not None and self.signals.signum is not None  # SIGTERM / SIGINT received
        if due or stop or steps >= self.collector.total_steps:
            while self.every is not None and self.next_at <= steps:
                self.next_at += self.every
            path = save_checkpoint(self.run_dir, steps, self.capture(), self.keep, folder=self.folder)
            if stop and steps < self.collector.total_steps:
                raise RunStopped(self.signals.signum, steps, path)

    def state_dict(self):
        return {"next_at": self.next_at}

    def load_state_dict(self, state_dict):
        self.next_at = state_dict["next_at"]
