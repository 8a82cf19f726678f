"""One run from a recipe: the agents, the memory and the parts of Algorithm 1, wired; checkpoints and the summary.

:class:`Run` builds what a recipe says and hands it to :class:`~chdrl.coop.loop.CooperativeLoop`, which is
Algorithm 1 read top to bottom (:mod:`chdrl.coop.loop`): the schedule (:mod:`chdrl.coop.schedule`), the memory
relay, the distinctive updates, the global agent's replay, the scoring and the checkpoints
(:mod:`chdrl.coop.hooks`) and the policy transfer (:mod:`chdrl.coop.transfer`, a TorchRL trainer hook).

A recipe with a single agent and no ``coop`` section is a pool of one: it explores ``eval.every`` steps per
iteration and is scored after each, so the paper's SAC / PPO / CEM columns run through the same loop.
"""

from __future__ import annotations

import sys
from dataclasses import asdict

from chdrl.agents import AgentKind
from chdrl.config import recipe_differences
from chdrl.config.schema import CoopConfig
from chdrl.coop.diagnostics import Diagnostics, probe_states
from chdrl.coop.heldout import HELDOUT_SEED, heldout_score
from chdrl.coop.hooks import CheckpointHook, DistinctiveUpdateHook, GlobalReplayHook, MemoryRelayHook, ScoreHook
from chdrl.coop.loop import CooperativeLoop
from chdrl.coop.pool import Pool
from chdrl.coop.schedule import Schedule
from chdrl.coop.transfer import PolicyTransferHook
from chdrl.core.checkpoint import checkpoint_dir, list_checkpoints, rng_state, set_rng_state
from chdrl.core.curves import capped, elite_of, final_k, from_first_iteration, pool_curve
from chdrl.core.errors import ChdrlError
from chdrl.core.progress import progress_bar
from chdrl.core.provenance import code_record, commits_of
from chdrl.core.safety import NonFiniteError, StopSignals
from chdrl.core.seeding import EVAL_OFFSET
from chdrl.memory import TRANSITION_KEYS, LocalGlobalMemory
from chdrl.runtime.setup import agent_context, build_agents, setup_torch, start_worker
from chdrl.runtime.worker import WorkerDied


def coop_config(recipe) -> CoopConfig:
    if recipe.coop is not None:
        return recipe.coop
    (name,) = recipe.agents
    return CoopConfig(global_agent=name, order=[name], warmup_steps=0, iteration_steps=recipe.eval.every)


def _memory(recipe, pool: Pool, run_dir):
    off_policy = [a for a in pool.agents.values() if a.kind is AgentKind.OFF_POLICY]
    if not off_policy:
        return None
    m = recipe.memory
    learner = pool.global_agent if pool.global_agent.kind is AgentKind.OFF_POLICY else off_policy[0]
    single = recipe.coop is None  # one agent alone: a plain FIFO replay (the global storage)
    # memmap storage lives beside the checkpoints (a study keeps those out of its results folder)
    if m.storage == "memmap" and run_dir is None:
        raise ChdrlError(
            "memory.storage 'memmap' keeps the replay memory in files: give the run a run_dir, "
            "or use memory.storage=memory"
        )
    path = checkpoint_dir(run_dir) / "memory" if m.storage == "memmap" else None
    return LocalGlobalMemory(
        global_capacity=m.global_capacity,
        local_capacity=m.local_capacity,
        p_local=m.p_local,
        min_local=min(m.min_local, m.local_capacity),
        batch_size=learner.config.batch_size,
        use_local=m.use_local and not single,
        share_global=m.share_global,
        seed=recipe.seed,
        device=recipe.device,
        storage=m.storage,
        path=path,
        keys=TRANSITION_KEYS,
    )


class _NoSignals:
    """No handler installed: :class:`~chdrl.core.safety.StopSignals`' place when the host keeps its own."""

    signum = None

    def __enter__(self) -> _NoSignals:
        return self

    def __exit__(self, *exc) -> None:
        pass


def _recipe(recipe, overrides, env_factory):
    """A validated Recipe from a recipe file, a dict or a Recipe, with ``key=value`` overrides; ``env_factory`` is
    registered under the recipe's ``env`` first (``chdrl.register_env``)."""
    import copy
    from pathlib import Path

    from chdrl.config import Recipe, validate_recipe
    from chdrl.config.recipe import apply_overrides, read_recipe_file
    from chdrl.core.envs import register_env
    from chdrl.core.errors import RecipeError

    if isinstance(recipe, (str, Path)):
        raw, source = read_recipe_file(Path(recipe)), str(recipe)
    elif isinstance(recipe, Recipe):
        raw, source = recipe.to_dict(), "<Recipe>"
    elif isinstance(recipe, dict):
        raw, source = copy.deepcopy(recipe), "<dict>"
    else:
        raise TypeError(f"recipe: a recipe file's path, a dict of recipe keys or a Recipe, got {type(recipe).__name__}")
    if overrides and isinstance(raw, dict):
        if isinstance(overrides, str) or not all(isinstance(o, str) for o in overrides):
            raise TypeError(f"overrides: a list of 'key=value' strings (as on the command line), got {overrides!r}")
        raw = apply_overrides(raw, list(overrides))
    if env_factory is not None:
        env = raw.get("env") if isinstance(raw, dict) else None
        if not isinstance(env, str) or not env:
            raise RecipeError(
                "recipe key 'env': with env_factory, name the env (any name: the factory is registered under it)"
            )
        register_env(env, env_factory)
    return validate_recipe(raw, source=source)


class Run:
    """Everything of one run, wired for Algorithm 1's loop; ``state_dict`` / ``load_state_dict`` for resume.

    From Python: :meth:`from_recipe` (a new run, with or without a run directory) or :meth:`resume` (a run
    directory's latest checkpoint), then :meth:`fit`, which returns a :class:`~chdrl.coop.result.RunResult`.
    ``Run(recipe, run_log)`` itself is what ``chdrl train`` builds.

    Args:
        recipe: a validated ``Recipe``.
        run_log: a ``RunLog`` (a run directory) or a ``MemoryLog`` (no files).
        progress: a progress bar on stderr.
    """

    @classmethod
    def from_recipe(cls, recipe, overrides=None, *, run_dir=None, env_factory=None, progress: bool = False) -> Run:
        """A new run of ``recipe`` (a recipe file's path, a dict of the keys of the recipes reference, or a
        ``Recipe``), with ``overrides`` (``["total_steps=20000", "coop.gap=50"]``, as on the command line).

        ``run_dir``: None (the default) writes no file: scalars, events and summary stay in memory, no checkpoint is
        kept, and ``memory.storage=memmap`` is refused. A folder: the run directory is made inside it, as by
        ``chdrl train --run-dir`` (recipe.yaml, scalars/, events.jsonl, checkpoints, summary.json).
        ``env_factory``: a callable returning a TorchRL env, registered under the recipe's ``env``
        (:func:`chdrl.register_env`: this process only; a gymnasium-registered id works everywhere).
        ``progress``: a progress bar on stderr.
        """
        from chdrl.core.runlog import MemoryLog, RunLog
        from chdrl.runtime.setup import check_device, check_memory_fits

        recipe = _recipe(recipe, overrides, env_factory)
        check_device(recipe.device)
        check_memory_fits(recipe)
        log = MemoryLog() if run_dir is None else RunLog(recipe, root=run_dir)
        try:
            return cls(recipe, log, progress)
        except BaseException:  # a start-up failure leaves no half-made run directory (as chdrl train)
            log.close()
            if log.dir is not None:
                import shutil

                shutil.rmtree(log.dir, ignore_errors=True)
            raise

    @classmethod
    def resume(cls, run_dir, *, checkpoint_dir=None, progress: bool = False) -> Run:
        """The run of ``run_dir`` at its latest checkpoint (as ``chdrl train --resume``; ``checkpoint_dir``: its
        ``--checkpoint-dir``). Continue it with :meth:`fit`: a resumed seed computes what it would have computed
        uninterrupted. Resume a run from one process at a time (``chdrl train`` holds a lock; this does not)."""
        from pathlib import Path

        from chdrl.config import load_recipe
        from chdrl.core.checkpoint import resume_checkpoint
        from chdrl.core.runlog import RunLog

        run_dir = Path(run_dir)
        if not (run_dir / "recipe.yaml").is_file():
            raise ChdrlError(f"resume: '{run_dir}' is not a chdrl run directory (no recipe.yaml in it)")
        folder = None if checkpoint_dir is None else Path(checkpoint_dir) / run_dir.name
        state = resume_checkpoint(run_dir, folder)
        recipe = load_recipe(run_dir / "recipe.yaml")
        log = RunLog(recipe, existing=run_dir)
        run = None
        try:
            run = cls(recipe, log, progress)
            run.load_state_dict(state)
        except BaseException:
            if run is not None:
                run.bar.close()
                run.close()
            log.close()
            raise
        return run

    def fit(self, handle_signals: bool = False):
        """Train to the budget (:meth:`train`) and return a :class:`~chdrl.coop.result.RunResult`; the run log is
        closed after. ``handle_signals``: as in :meth:`train` (off: the host program keeps its signals)."""
        from chdrl.coop.result import RunResult

        try:
            summary = self.train(handle_signals=handle_signals)
            return RunResult(
                summary=summary,
                events=self.run_log.read_events(),
                run_dir=self.run_log.dir,
                scalars=self.run_log.read_scalars(),
            )
        finally:
            self.run_log.close()

    def __init__(self, recipe, run_log, progress: bool = True):
        if recipe.coop is not None and recipe.total_steps < recipe.coop.warmup_steps:
            # a warning, not a refusal: a smoke run of a shipped recipe at a tiny budget stays one override long
            print(
                f"chdrl: warning: total_steps {recipe.total_steps} ends inside the warm-up (coop.warmup_steps "
                f"{recipe.coop.warmup_steps}): only the global agent '{recipe.coop.global_agent}' explores, and "
                f"no transfer is decided; lower coop.warmup_steps for a cooperative run",
                file=sys.stderr,
            )
        self.threads = setup_torch(recipe)
        self.recipe, self.run_log = recipe, run_log
        coop = coop_config(recipe)
        agents, self.worker = build_agents(recipe), None
        if recipe.coop is not None and recipe.coop.worker:  # the second core (chdrl/runtime/worker.py)
            contexts = {name: agent_context(recipe, i) for i, name in enumerate(recipe.agents)}
            self.worker, agents = start_worker(
                agents,
                contexts,
                self.threads,
                recipe.flush_denormal,
                recipe.seed,
                backend=recipe.coop.backend,
                timeout_s=recipe.coop.worker_timeout_s,
            )
        self.pool = pool = Pool(agents, coop.global_agent, list(coop.order or recipe.agents))
        self.memory = memory = _memory(recipe, pool, run_log.dir)
        self.schedule = Schedule(
            pool,
            coop.warmup_steps,
            coop.iteration_steps,
            recipe.total_steps,
            turns=coop.turns,
            turn_cap=coop.turn_cap,
            warmup_turn_steps=coop.warmup_turn_steps,
        )
        self.bar = progress_bar(recipe.total_steps, progress, f"{recipe.name} seed {recipe.seed}")
        self.diagnostics = None
        if recipe.diagnostics:
            probe = probe_states(recipe.env, recipe.seed, max_episode_steps=recipe.eval.max_episode_steps)
            self.diagnostics = Diagnostics(pool, memory, run_log, probe.to(recipe.device), recipe.memory.local_capacity)
        self.relay = MemoryRelayHook(pool, memory, run_log, recipe.memory.local_during_warmup, self.diagnostics)
        self.replay = GlobalReplayHook(
            pool,
            memory,
            all_steps=coop.global_updates == "all_steps",
            block_local_turns=coop.update_timing == "after_local_turn",
            block_own_episodes=coop.own_turn == "episodes",
        )
        self.scores = ScoreHook(
            pool,
            memory,
            run_log,
            recipe.eval.episodes,
            self.bar,
            self.replay,
            eval_seed=recipe.seed + EVAL_OFFSET if recipe.eval.same_start_states else None,
            after_warmup=coop.transfer_after_warmup and len(pool.agents) > 1,
            diagnostics=self.diagnostics,
            sampled=tuple(recipe.eval.sampled_agents),
            budget=recipe.total_steps,
        )
        self.transfer = None
        if coop.cooperative_exploration and coop.transfers:
            self.transfer = PolicyTransferHook(
                pool,
                coop.transfers,
                coop.gap,
                on_event=self._log_event,
                on_decision=self.diagnostics.on_decision if self.diagnostics else None,
                reinject=coop.reinject,
                reset_optimizers=coop.reset_optimizers,
            )
        ck = recipe.checkpoint
        self.checkpoints = CheckpointHook(pool, run_log.dir, ck.every, ck.keep, self.state_dict)
        self.loop = CooperativeLoop(
            self.schedule,
            self.relay,
            DistinctiveUpdateHook(pool, memory),
            self.replay,
            self.scores,
            self.transfer,
            self.checkpoints,
        )
        self.started = False

    @property
    def hooks(self) -> list[tuple[str, object]]:
        """The loop's parts in the order they run for each chunk, as ``(name, part)``: the name its state is
        checkpointed under, and the object (None where the recipe switches it off)."""
        loop = self.loop
        return [
            ("relay", loop.relay),
            ("distinctive", loop.distinctive),
            ("replay", loop.replay),
            ("scores", loop.scores),
            ("transfer", loop.transfer),
            ("checkpoints", loop.checkpoints),
        ]

    def add_hook(self, hook) -> None:
        """Call ``hook(chunk)`` with every chunk of env steps, after the loop's own parts (a
        :class:`~chdrl.coop.schedule.Chunk`: who made it, its experience, where it stands in the schedule; the
        run's state is on the run: ``run.pool.summed_steps``, ``run.pool.scores``)."""
        if not callable(hook):
            raise TypeError(f"add_hook: a callable chunk -> None, got {type(hook).__name__}")
        self.loop.extra.append(hook)

    def _log_event(self, event) -> None:
        self.run_log.event(**asdict(event))
        if event.kind == "reinjection":
            self.run_log.scalar("coop", "reinjections", len(self.transfer.reinjections), event.summed_step)
        else:
            self.run_log.scalar("coop", "transfers", len(self.transfer.events), event.summed_step)

    def _hooks(self) -> dict:
        """The hooks with a state to checkpoint, by name (from :attr:`hooks`), and the diagnostics."""
        hooks = {name: hook for name, hook in self.hooks if hook is not None and name != "distinctive"}
        if self.diagnostics is not None:
            hooks["diagnostics"] = self.diagnostics
        return hooks

    def state_dict(self) -> dict:
        pool = self.pool
        return {
            "recipe": self.recipe.to_dict(),
            "summed_steps": pool.summed_steps,
            "iteration": pool.iteration,
            "scores": dict(pool.scores),
            "schedule": self.schedule.state_dict(),
            "agents": {n: a.state_dict() for n, a in pool.agents.items()},
            "memory": self.memory.state_dict() if self.memory is not None else None,
            "hooks": {n: h.state_dict() for n, h in self._hooks().items()},
            "rng": rng_state(),
            "elapsed_s": self.run_log.elapsed(),
        }

    def load_state_dict(self, state: dict) -> None:
        keys = recipe_differences(state["recipe"], self.recipe)
        if keys:
            raise ChdrlError(
                f"--resume: the recipe differs from the checkpoint's in: {', '.join(keys)}; "
                f"restore the run's recipe.yaml or start a new run"
            )
        pool = self.pool
        pool.summed_steps, pool.iteration, pool.scores = (
            state["summed_steps"],
            state["iteration"],
            dict(state["scores"]),
        )
        self.schedule.load_state_dict(state["schedule"])
        for name, agent in pool.agents.items():
            agent.load_state_dict(state["agents"][name])
        if self.memory is not None:
            self.memory.load_state_dict(state["memory"])
        for name, hook in self._hooks().items():
            if name in state["hooks"]:  # (diagnostics switched on for a run saved without them: they start here)
                hook.load_state_dict(state["hooks"][name])
        set_rng_state(state["rng"])
        self.run_log.resume_at(pool.summed_steps, state["elapsed_s"])
        self.bar.update(pool.summed_steps)
        self.started = True

    def train(self, handle_signals: bool = False) -> dict:
        """Train to the budget. A non-finite value stops at once (:class:`NonFiniteError`, with the summed step).

        ``handle_signals`` (what ``chdrl train`` asks for): while it trains, SIGTERM / SIGINT cut the turn and stop
        after a checkpoint (:class:`RunStopped`), SIGUSR1 pauses at the turn's end. Otherwise (a host program's
        default) the run installs no signal handler: a signal does what it does in the host (Python's default:
        SIGINT is a KeyboardInterrupt, SIGTERM ends the process). Either way a stopped run writes no summary."""
        try:
            with StopSignals() if handle_signals else _NoSignals() as signals:
                self.checkpoints.signals = signals
                # the code of this part of the run: at its start, and again at every resume (events.jsonl)
                self.run_log.event(
                    kind="code", summed_step=self.pool.summed_steps, resumed=self.started, **code_record()
                )
                if not self.started:
                    self.scores.score(list(self.pool.agents))  # initial test scores S_s, S_p, S_c
                self.loop.run()
                self.finals = self._finals()  # before the agents (and a worker holding some) close
        except NonFiniteError as exc:
            if exc.summed_step is None:
                exc.summed_step = self.pool.summed_steps
            raise
        except WorkerDied as exc:  # name the checkpoint a --resume continues from
            found = [] if self.run_log.dir is None else list_checkpoints(self.run_log.dir, self.checkpoints.folder)
            exc.checkpoint = found[-1] if found else None
            raise
        finally:
            self.checkpoints.signals = None
            self.bar.close()
            self.close()
        return self.summary()

    def close(self) -> None:
        self.pool.close()
        if self.worker is not None:
            self.worker.close()
            self.worker = None

    def _capped(self) -> dict:
        """Each agent's curve at or before the budget: what every figure of the summary counts."""
        return capped(self.scores.curves, self.recipe.total_steps)

    def _elite(self) -> str:
        return elite_of(self._capped(), list(self.pool.agents))

    def _finals(self) -> dict:
        """What the summary reads off the agents at the run's end: evaluation steps and the held-out scores."""
        recipe, agents = self.recipe, self.pool.agents
        out = {"evaluation_steps": {n: a.evaluation_steps() for n, a in agents.items()}, "heldout": None}
        episodes = recipe.eval.heldout_episodes
        if episodes:
            elite, best = self._elite(), self.scores.best

            def score(name, params):
                return heldout_score(
                    recipe.env,
                    params,
                    recipe.agents[name].hidden or recipe.network.hidden,
                    recipe.network.activation,
                    episodes,
                    recipe.eval.max_episode_steps,
                    getattr(recipe.agents[name], "action_map", "squash"),
                )

            # the final policy is the one scored last within the budget; a scoring past it came from a last turn
            # that ended a whole unit past the budget, and so its policy too
            last = self.scores.at_budget
            past = any(s > recipe.total_steps for c in self.scores.curves.values() for s, _ in c)
            if past and last is not None:
                elite, final_params = last.agent, last.params
            else:
                final_params = agents[elite].get_mean_policy()
            final, steps = score(elite, final_params)
            at_best, best_steps = score(best.agent, best.params)
            out["heldout"] = {
                "episodes": episodes,
                "seed": HELDOUT_SEED,
                "agent": elite,
                "final": final,
                "best": at_best,
                "best_agent": best.agent,
                "best_step": best.summed_step,
                "best_in_run_score": best.score,
                "env_steps": steps + best_steps,
                "final_step": last.summed_step if past and last is not None else self.pool.summed_steps,
            }
        return out

    def summary(self) -> dict:
        recipe, pool = self.recipe, self.pool
        curves = self._capped()  # every figure counts only the scorings within the budget
        past = sorted({s for c in self.scores.curves.values() for s, _ in c if s > recipe.total_steps})
        final = {name: curve[-1][1] for name, curve in curves.items()}
        best = {name: max(s for _, s in curve) for name, curve in curves.items()}
        elite = self._elite()
        curve = pool_curve(curves)
        maxima = {
            "start": max(v for _, v in curve),
            "first_iteration": max(v for _, v in from_first_iteration(curve, coop_config(recipe).warmup_steps)),
        }
        finals = getattr(self, "finals", None) or {"evaluation_steps": None, "heldout": None}
        wall = self.run_log.elapsed()
        return self.run_log.summary(
            method=recipe.method,
            env=recipe.env,
            seed=recipe.seed,
            summed_steps=pool.summed_steps,
            iterations=pool.iteration,
            final_score=final[elite],
            best_score=maxima[recipe.eval.max_from],
            elite_agent=elite,
            max_all_scorings=maxima["start"],
            max_from_first_iteration=maxima["first_iteration"],
            final_k=final_k(curve),
            heldout=finals["heldout"],
            evaluation_steps=finals["evaluation_steps"],
            sampled_agents=list(recipe.eval.sampled_agents),
            final_scores=final,
            best_scores=best,
            curve=curve,
            curves=self.scores.curves,
            budget=recipe.total_steps,
            scorings_past_budget=past,
            transfers=len(self.transfer.events) if self.transfer else 0,
            reinjections=len(self.transfer.reinjections) if self.transfer else 0,
            global_updates=self.replay.updates,
            local_fraction=self.memory.local_fraction if self.memory is not None else None,
            episodes=self.relay.episodes,
            local_episodes=self.relay.local_episodes,
            agent_steps={n: a.env_steps for n, a in pool.agents.items()},
            wall_time_s=round(wall, 2),
            steps_per_s=round(pool.summed_steps / max(wall, 1e-9), 2),
            runtime=self._runtime(),
            code=code_record(),
            code_parts=commits_of(self.run_log.read_events()),
        )

    def _runtime(self) -> dict:
        """What ``auto`` and fall-backs chose on this machine: torch threads per process, denormal flushing, and
        whether each agent's compiled loss ran (``compile`` falls back to eager with a warning)."""
        compiled = {n: a.compiled for n, a in self.pool.agents.items() if getattr(a, "compiled", None) is not None}
        return {
            "threads": self.threads,
            "threads_key": self.recipe.threads,
            "flush_denormal": self.recipe.flush_denormal,
            "compiled": compiled,
        }
