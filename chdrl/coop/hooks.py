"""The cooperative loop's hooks, each one mechanism of the paper, called by the loop with each chunk.

:mod:`chdrl.coop.loop` calls them in this order for every :class:`~chdrl.coop.schedule.Chunk` of env steps:

* :class:`MemoryRelayHook` - local-global memory writes (LGM, Algorithm 2 lines 9-13);
* :class:`DistinctiveUpdateHook` - local off-policy agents learn by their own rule (DU; C3SAC, 3SAC);
* :class:`GlobalReplayHook` - the global agent's updates owed for the chunk (Algorithm 1 line 6), each on
  one Bernoulli-chosen batch of the memory (LGM, Algorithm 3 lines 3-9);
* :class:`ScoreHook` - test scores after each iteration (Algorithm 1 line 10), handed to the policy transfer
  (CE, :mod:`chdrl.coop.transfer`);
* :class:`CheckpointHook` - a checkpoint at the end of a turn.

Each keeps its own state (``state_dict`` / ``load_state_dict``: part of the run's checkpoint).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tensordict import TensorDict, TensorDictBase

from chdrl.agents import AgentKind, episode_return
from chdrl.coop.pool import Pool
from chdrl.coop.schedule import Chunk
from chdrl.core.curves import elite_of
from chdrl.core.safety import NonFiniteError, RunStopped, turn_cut_requested


class MemoryRelayHook:
    """Every finished episode goes to global memory, and to local memory when the gating rule holds.

    It also logs each turn's length (``<agent>/turn_steps`` at the turn's end), which ``coop.turns`` decides.
    """

    def __init__(self, pool: Pool, memory, run_log, local_during_warmup: bool = False, diagnostics=None):
        self.pool, self.memory, self.run_log = pool, memory, run_log
        self.local_during_warmup, self.diagnostics = local_during_warmup, diagnostics
        self.episodes = {name: 0 for name in pool.agents}
        self.local_episodes = {name: 0 for name in pool.agents}
        self.turn_steps = 0  # env steps of the turn in progress

    def __call__(self, chunk: Chunk) -> None:
        pool = self.pool
        self.turn_steps += chunk.experience.steps
        if chunk.last_of_turn:
            self.run_log.scalar(chunk.agent, "turn_steps", self.turn_steps, pool.summed_steps)
            self.turn_steps = 0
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
                episode,
                from_global_agent=pool.is_global(chunk.agent),
                accepted_transfer=agent.accepted_transfer,
                episode_return=ret,
                min_score=threshold,
            )
            self.local_episodes[chunk.agent] += int(to_local)
            if self.diagnostics is not None:
                self.diagnostics.on_episode(chunk.agent, episode.shape[0], ret, to_local, step)
        partial = chunk.experience.partial  # cut at the end of the turn: global memory only (no full return)
        if self.memory is not None and partial is not None:
            self.memory.add_episode(partial, from_global_agent=pool.is_global(chunk.agent), min_score=math.inf)
        for key, value in chunk.experience.info.items():
            self.run_log.scalar(chunk.agent, key, value, step)

    def state_dict(self):  # (checkpoints are taken at turn ends: no turn in progress)
        return {"episodes": dict(self.episodes), "local_episodes": dict(self.local_episodes)}

    def load_state_dict(self, state_dict):
        self.episodes.update(state_dict["episodes"])
        self.local_episodes.update(state_dict["local_episodes"])


class GlobalReplayHook:
    """The global agent's updates: one gradient step per env step of a chunk, each on one memory batch.

    ``all_steps`` (Algorithm 1 line 6): the global agent updates for every agent's steps; ``own_steps``
    (3SAC): only for its own. The debt is counted once the chunk's episodes reached the memory (the loop calls
    it after the memory relay). ``block_local_turns`` (``coop.update_timing: after_local_turn``, the
    reference's ``sac.update(cem_timesteps)``): a local turn's updates are owed as one block with its last
    chunk. ``block_own_episodes`` (``coop.own_turn: episodes``, the reference's sac.py): the global agent's
    updates for its own steps are owed as one block with the chunk that ends each episode. A stop
    (chdrl.core.safety) leaves the rest of a chunk's updates ``owed``: they are made with the next chunk, after
    the resume.
    """

    def __init__(
        self,
        pool: Pool,
        memory,
        all_steps: bool = True,
        block_local_turns: bool = False,
        block_own_episodes: bool = False,
    ):
        self.pool, self.memory, self.all_steps, self.block_local_turns = pool, memory, all_steps, block_local_turns
        self.block_own_episodes = block_own_episodes
        self.held_own = 0  # block_own_episodes: the global agent's steps of the episode in progress
        self.updates = 0
        self.held = 0  # a local turn's env steps whose updates wait for its end (block_local_turns)
        self.owed = 0  # gradient steps a stop cut short (chdrl.core.safety), made with the next chunk

    def owed_for(self, chunk: Chunk) -> int:
        """The gradient steps owed now: this chunk's (by the rules above) and those a stop left over."""
        owed, self.owed = self.owed, 0
        agent = self.pool.global_agent
        if (
            self.memory is not None
            and agent.kind is AgentKind.OFF_POLICY
            and (self.all_steps or self.pool.is_global(chunk.agent))
        ):
            steps = chunk.experience.steps
            if self.block_local_turns and not self.pool.is_global(chunk.agent):
                self.held += steps
                steps = 0
                if chunk.last_of_turn:
                    steps, self.held = self.held, 0
            elif self.block_own_episodes and self.pool.is_global(chunk.agent):  # a block after each own episode
                self.held_own += steps
                steps = 0
                if chunk.experience.episodes or chunk.last_of_turn:
                    steps, self.held_own = self.held_own, 0
            if steps:
                owed += agent.updates_due(steps, self.pool.summed_steps, len(self.memory))
        return owed

    def __call__(self, chunk: Chunk) -> None:
        """Make the updates owed for ``chunk``: each samples one batch of the memory (a Bernoulli choice of
        storage) and takes the global agent's gradient step on it. A stop defers the rest (``owed``)."""
        owed = self.owed_for(chunk)
        for made in range(owed):
            if turn_cut_requested():  # a stop: the checkpoint comes first, the rest of these steps after the resume
                self.owed = owed - made
                return
            self.updates += 1
            self.pool.global_agent.learn(self.memory.sample())

    def state_dict(self):
        return {"updates": self.updates, "held": self.held, "owed": self.owed, "held_own": self.held_own}

    def load_state_dict(self, state_dict):
        self.updates = state_dict["updates"]
        self.held = state_dict.get("held", 0)
        self.owed = state_dict.get("owed", 0)
        self.held_own = state_dict.get("held_own", 0)


class DistinctiveUpdateHook:
    """Local off-policy agents take their own gradient steps for their own env steps (DU, Algorithm 3 lines 2-10).

    They replay the shared global memory uniformly (3SAC: "only shared global memory"): its global storage
    as a TorchRL buffer of its own (``memory.global_buffer``).
    """

    def __init__(self, pool: Pool, memory):
        self.pool, self.replay = pool, memory.global_buffer if memory is not None else None

    def __call__(self, chunk: Chunk) -> None:
        agent = self.pool.agents[chunk.agent]
        if self.replay is not None and agent.kind is AgentKind.OFF_POLICY and not self.pool.is_global(chunk.agent):
            agent.train(chunk.experience.steps, self.replay, summed_steps=agent.env_steps)


class ScoreHook:
    """Scores every agent (K deterministic episodes, not counted) when an iteration ends (Algorithm 1 line 10).

    During the warm-up only the global agent is scored after each of its turns, except after the last one
    when ``after_warmup`` (the reference): then every agent is scored and the scores are handed on for the
    transfer hook to decide once before the first iteration. ``eval_seed`` (the reference: seed + 100)
    reseeds each agent's evaluation env before each scoring: all agents, at every scoring, meet the same K
    start states; None: each agent's evaluation stream goes on from where it was. A call returns the scores
    the policy transfer is to act on (every agent's, once per iteration), else None.
    """

    def __init__(
        self,
        pool: Pool,
        memory,
        run_log,
        episodes: int,
        bar,
        replay: GlobalReplayHook,
        eval_seed: int | None = None,
        after_warmup: bool = False,
        diagnostics=None,
        sampled: tuple[str, ...] = (),
        budget: int | None = None,
    ):
        self.pool, self.memory, self.run_log = pool, memory, run_log
        self.budget = budget  # the run's total_steps: a scoring past it counts in no figure (chdrl.core.curves)
        self.episodes, self.bar, self.replay, self.diagnostics = episodes, bar, replay, diagnostics
        self.eval_seed, self.after_warmup, self.sampled = eval_seed, after_warmup, frozenset(sampled)
        self.curves: dict[str, list[tuple[int, float]]] = {name: [] for name in pool.agents}
        self.best: BestPolicy | None = None  # the policy behind the run's best score so far (held-out scoring)
        # the elite's policy at the last scoring within the budget (held-out scoring of the final policy when the
        # run's last scoring lies past the budget)
        self.at_budget: BestPolicy | None = None

    def _evaluate_args(self, name: str) -> tuple:
        return (self.episodes, self.eval_seed) + ((True,) if name in self.sampled else ())

    def score(self, names) -> dict[str, float]:
        step = self.pool.summed_steps
        self.run_log.scalar("coop", "wall_time_s", self.run_log.elapsed(), step)  # reached step, before scoring
        agents = self.pool.agents
        for name in names:  # agents in a worker process evaluate while the others do
            agents[name].start_evaluate(*self._evaluate_args(name))
        scores = {name: agents[name].evaluate(*self._evaluate_args(name)) for name in names}
        for name in names:
            agent, score = agents[name], scores[name]
            self.pool.record_score(name, score)
            self.curves[name].append((step, score))
            self.run_log.scalar(name, "eval_score", score, step)
            if name in self.sampled:  # this score is of sampled actions (eval.sampled_agents)
                self.run_log.scalar(name, "eval_sampled", 1.0, step)
            for key, value in agent.losses().items():
                self.run_log.scalar(name, key, value, step)
        top = max(names, key=scores.get)  # the max average return selects this policy, as it was scored
        within = self.budget is None or step <= self.budget
        if within and (self.best is None or scores[top] > self.best.score):
            self.best = BestPolicy(top, step, scores[top], agents[top].get_mean_policy())
        if within and self.budget is not None and len(names) == len(agents):  # every agent scored: a final candidate
            elite = elite_of(self.curves, list(agents))
            self.at_budget = BestPolicy(elite, step, scores[elite], agents[elite].get_mean_policy())
        if self.memory is not None:
            self.run_log.scalar("memory", "local_fraction", self.memory.local_fraction, step)
            self.run_log.scalar("memory", "len_local", self.memory.len_local, step)
            self.run_log.scalar("memory", "len_global", self.memory.len_global, step)
        self.run_log.scalar("coop", "global_updates", self.replay.updates, step)
        if self.diagnostics is not None:
            self.diagnostics.at_scoring(step)
        self.bar.set_postfix({n: f"{s:.0f}" for n, s in self.pool.scores.items()}, refresh=False)
        return scores

    def __call__(self, chunk: Chunk) -> dict[str, float] | None:
        self.bar.update(chunk.experience.steps)
        act_on = False
        if chunk.phase == "warmup" and chunk.last_of_turn:
            if self.after_warmup and chunk.warmup_done:  # T_g reached: score all, transfer once
                self.score(list(self.pool.agents))
                act_on = True
            else:
                self.score([self.pool.global_name])
        elif chunk.iteration_done or chunk.budget_done:
            self.score(list(self.pool.agents))
            act_on = chunk.iteration_done
        return dict(self.pool.scores) if act_on else None

    def state_dict(self):
        return {
            "curves": self.curves,
            "best": None if self.best is None else self.best.state_dict(),
            "at_budget": None if self.at_budget is None else self.at_budget.state_dict(),
        }

    def load_state_dict(self, state_dict):
        self.curves = state_dict["curves"]
        best = state_dict.get("best")  # (checkpoints written before held-out scoring: from here on)
        self.best = None if best is None else BestPolicy.from_state_dict(best)
        at_budget = state_dict.get("at_budget")  # (checkpoints written before the budget cap: from here on)
        self.at_budget = None if at_budget is None else BestPolicy.from_state_dict(at_budget)


@dataclass
class BestPolicy:
    """A copy of the mean policy that set the run's best score, taken when it set it (held-out scoring)."""

    agent: str
    summed_step: int
    score: float
    params: TensorDictBase

    def state_dict(self) -> dict:
        return {
            "agent": self.agent,
            "summed_step": self.summed_step,
            "score": self.score,
            "params": self.params.to_dict(),
        }

    @classmethod
    def from_state_dict(cls, state: dict) -> BestPolicy:
        return cls(state["agent"], state["summed_step"], state["score"], TensorDict(state["params"], batch_size=[]))


class CheckpointHook:
    """Every ``every`` summed steps, at the end of the turn that crosses it, and at the end of the run.

    Into ``folder``, or where the run directory says (``chdrl.core.checkpoint.checkpoint_dir``: its
    ``checkpoints.txt``, else ``<run_dir>/checkpoints``), resolved once here. Called last: the checkpoint
    sees every row of this chunk logged and every transfer of this chunk made.
    """

    def __init__(self, pool: Pool, run_dir, every: int | None, keep: int, capture, folder=None):
        from chdrl.core.checkpoint import checkpoint_dir

        self.pool, self.run_dir, self.every, self.keep, self.capture = pool, run_dir, every, keep, capture
        self.folder = None if run_dir is None else checkpoint_dir(run_dir, folder)  # None: a run without files
        self.next_at = every
        self.signals = None  # a chdrl.core.safety.StopSignals while the run trains

    def __call__(self, chunk: Chunk) -> None:
        from chdrl.core.checkpoint import save_checkpoint

        steps = self.pool.summed_steps
        if not chunk.last_of_turn:
            return
        due = self.every is not None and steps >= self.next_at
        stop = self.signals is not None and self.signals.signum is not None  # SIGTERM / SIGINT received
        if self.folder is None:  # no run directory: nothing is written
            if stop and not chunk.budget_done:
                raise RunStopped(self.signals.signum, steps, None)
            return
        if due or stop or chunk.budget_done:
            while self.every is not None and self.next_at <= steps:
                self.next_at += self.every
            path = save_checkpoint(self.run_dir, steps, self.capture(), self.keep, folder=self.folder)
            if stop and not chunk.budget_done:
                raise RunStopped(self.signals.signum, steps, path)

    def state_dict(self):
        return {"next_at": self.next_at}

    def load_state_dict(self, state_dict):
        self.next_at = state_dict["next_at"]
