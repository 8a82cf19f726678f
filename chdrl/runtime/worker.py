"""The second core: local agents that never replay the memory (on-policy, population) in a worker process.

CHDRL's agents explore independently; only the global learner is tied to the replay memory. With
``coop.worker: true`` the PPO and CEM agents of a pool live in one worker process. During their turn
the worker explores (and makes their own updates, DU) and streams each chunk back while the main
process relays it to the memories and makes the global agent's owed updates for it: chunk k+1 is
explored while the updates for chunk k run. The chunks, their order, the memory rules and the
schedule are those of the sequential loop; only the agents' random streams differ (the worker has
its own, seeded from the run's seed by :func:`chdrl.core.seeding.worker_seed`). Their evaluation episodes run in the worker while the global agent is evaluated.

The worker starts from the very agents the main process built (same initial weights, env seeds),
and a checkpoint holds their full state and the worker's RNG, so a run resumes exactly.

Every wait on the worker is bounded. A thread of the worker counts a heartbeat every second, whatever its agents
compute (a long turn, a long evaluation); a worker that is stopped (SIGSTOP) or frozen stops counting. While
the main process waits for a reply it looks at the worker each second: dead, the run stops with
:class:`WorkerDied`; silent for ``coop.worker_timeout_s`` (``AgentWorker``'s ``timeout_s``), it is killed and the run
stops with :class:`WorkerHung`; after a stop was asked for (SIGTERM / SIGINT / SIGUSR1,
:func:`chdrl.core.safety.stop_signal`), silent for :data:`STOP_GRACE_S`, it is killed and the run stops with
:class:`WorkerStopped` (exit 128 + signal). None of them writes a checkpoint: ``--resume`` continues from the
last one. A second signal (``KeyboardInterrupt``) during a wait kills the worker at once.

:class:`RemoteAgent` is the main process's stand-in: it implements the :class:`~chdrl.agents.Agent`
interface explicitly, by messages (``explore`` streams; everything else is a call). The worker builds
each agent from its class (pickled by reference), so an agent registered anywhere runs there too.
"""

from __future__ import annotations

import atexit
import multiprocessing as mp
import queue
import threading
import time
import traceback
from collections.abc import Iterator
from typing import Any

from chdrl.agents import Agent, AgentKind, Experience
from chdrl.core.errors import ChdrlError
from chdrl.core.safety import RunStopped, stop_signal

_STOP = "__stop__"

_START = {"method": "spawn"}  # how AgentWorker starts its process (set_worker_start_method)


def set_worker_start_method(method: str = "spawn", preload: tuple[str, ...] = ()) -> None:
    """How every later :class:`AgentWorker` of this process starts its worker process.

    The run computes the same either way: the worker builds its agents from the specs it is sent and seeds its
    own random streams.

    Args:
        method: ``"spawn"`` (the default): a fresh interpreter, which imports torch, torchrl and the agents'
            modules (seconds of CPU for each worker). ``"forkserver"``: forked from a server process that
            imported ``preload`` once (started with the first worker); spawn's semantics otherwise (the specs
            are pickled, the agents' classes imported by reference). For a host that starts many workers, such
            as a test suite. Not on Windows.
        preload: modules the forkserver imports before it forks any worker (``"forkserver"`` only).

    Returns:
        None.

    Raises:
        ChdrlError: ``method`` is neither ``"spawn"`` nor ``"forkserver"``, or this platform has no forkserver.
    """
    if method not in ("spawn", "forkserver"):
        raise ChdrlError(f"worker start method {method!r}: use 'spawn' or 'forkserver'")
    if method == "forkserver":
        if "forkserver" not in mp.get_all_start_methods():
            raise ChdrlError("this platform has no forkserver start method: use 'spawn'")
        mp.get_context("forkserver").set_forkserver_preload(list(preload))
    _START["method"] = method


def build_host(specs: list[tuple[str, type, Any, Any]], threads: int, flush_denormal: bool) -> dict:
    """In the worker (a process or a Ray actor): threads, then the agents, each from its class."""
    from chdrl.core.cores import configure_threads

    configure_threads(threads, flush_denormal)
    return {name: agent_cls(name, config, ctx) for name, agent_cls, config, ctx in specs}


def handle(agents: dict, op: str, name: str | None, args, kwargs) -> tuple[str, Any]:
    """One request (anything but ``explore``) to the agents of a worker: ("ok", result) or what went wrong."""
    from chdrl.core.checkpoint import rng_state, set_rng_state
    from chdrl.core.safety import NonFiniteError

    try:
        if op == "close":
            for agent in agents.values():
                agent.close()
            return "ok", None
        if op == "rng":
            return "ok", rng_state()
        if op == "set_rng":
            set_rng_state(args[0])
            return "ok", None
        if op == "seed":
            from chdrl.core.seeding import seed_everything

            seed_everything(args[0])
            return "ok", None
        if op == "setattr":
            setattr(agents[name], args[0], args[1])
            return "ok", None
        return "ok", getattr(agents[name], op)(*args, **kwargs)  # a method of the agent interface
    except NonFiniteError as exc:  # a user-facing stop (exit 3), not a crash
        return "nonfinite", (exc.agent, exc.quantity)
    except Exception:  # noqa: BLE001 - reported to the main process, which raises it
        return "error", traceback.format_exc()


def explore_replies(agents: dict, name: str, n_steps: int) -> Iterator[tuple[str, Any]]:
    """``explore`` in the worker: ("chunk", Experience) replies, then ("ok", _STOP), or what went wrong."""
    from chdrl.core.safety import NonFiniteError

    try:
        for exp in agents[name].explore(n_steps):
            yield "chunk", exp
        yield "ok", _STOP
    except NonFiniteError as exc:
        yield "nonfinite", (exc.agent, exc.quantity)
    except Exception:  # noqa: BLE001
        yield "error", traceback.format_exc()


def _beat(beats, period: float) -> None:
    """(Agent worker) add one to ``beats`` every ``period`` seconds for as long as this process runs.

    A daemon thread of its own, so the heartbeat does not depend on how long the agents' work takes; a stopped
    (SIGSTOP) or frozen process stops counting.

    Args:
        beats: a ``multiprocessing`` shared unsigned integer the main process reads.
        period: seconds between beats.
    """
    while True:
        beats.value += 1
        time.sleep(period)


def _serve(
    requests,
    replies,
    specs: list[tuple[str, type, Any, Any]],
    threads: int,
    flush_denormal: bool,
    cut=None,
    beats=None,
    period: float = 1.0,
) -> None:
    """Worker process main loop: build the agents, then answer requests in order until told to close. ``cut``:
    the main process's turn-cut Event (a stop: the agent exploring here ends its turn at its next chunk).
    ``beats``: the heartbeat counter, counted every ``period`` seconds from the start (:func:`_beat`)."""
    import signal

    from chdrl.core.safety import follow_turn_cut

    if beats is not None:
        threading.Thread(target=_beat, args=(beats, period), daemon=True, name="chdrl-heartbeat").start()
    if cut is not None:
        follow_turn_cut(cut)

    # SIGINT / SIGTERM go to the main process, which stops at a checkpoint and then closes this worker (a
    # Ctrl-C in a terminal reaches the whole process group)
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1):  # (SIGUSR1: a pause, chdrl.core.safety)
        signal.signal(sig, signal.SIG_IGN)
    parent = mp.parent_process()
    try:
        agents = build_host(specs, threads, flush_denormal)
        replies.put(("ready", None))
    except Exception:  # noqa: BLE001 - reported to the main process, which raises it
        replies.put(("error", traceback.format_exc()))
        return
    while True:
        try:
            op, name, args, kwargs = requests.get(timeout=1.0)
        except queue.Empty:
            if parent is not None and not parent.is_alive():  # the main process died (e.g. SIGKILL)
                return
            continue
        if op == "explore":
            for reply in explore_replies(agents, name, *args):
                replies.put(reply)
            continue
        replies.put(handle(agents, op, name, args, kwargs))
        if op == "close":
            return


class WorkerError(RuntimeError):
    """An agent raised inside the worker process (the message carries its traceback)."""


WORKER_DIED_EXIT = 4  # the CLI's exit code when the agent worker died (documented in the README's exit codes)
POLL_S = 1.0  # every wait on the worker is a bounded wait of this long, then a check that it is alive
BEAT_S = 1.0  # the worker's heartbeat period (shorter for a timeout under 4 s: a quarter of it)
WORKER_TIMEOUT_S = 60.0  # coop.worker_timeout_s's default (chdrl/config/schema.py)
STOP_GRACE_S = 10.0  # after a stop was asked for, a worker silent this long (or the timeout, if shorter) is killed


class WorkerDied(ChdrlError):
    """The agent worker (a process or a Ray actor) is gone: killed, out of memory, its node lost (exit 4)."""

    exit_code = WORKER_DIED_EXIT

    def __init__(self, agents: list[str], how: str):
        super().__init__(agents, how)
        self.agents, self.how = agents, how
        self.run_dir = None  # set by the CLI
        self.checkpoint = None  # the run's latest checkpoint, set by the loop

    def __str__(self) -> str:
        since = f"the latest checkpoint is {self.checkpoint}" if self.checkpoint else "no checkpoint was written yet"
        return (
            f"the agent worker holding {', '.join(self.agents)} died ({self.how}); the run stopped; {since}; "
            f"continue with: chdrl train --resume {self.run_dir or 'RUN_DIR'}"
        )


def _kept(checkpoint, run_dir) -> str:
    """What a stop that wrote no checkpoint leaves to continue from."""
    if checkpoint is None:
        return "no checkpoint was written yet: start the run again"
    return (
        f"no new checkpoint was written; the last one is kept ({checkpoint}) and "
        f"chdrl train --resume {run_dir or 'RUN_DIR'} continues from it"
    )


class WorkerHung(WorkerDied):
    """The agent worker stopped answering (no heartbeat for ``coop.worker_timeout_s``): killed, the run stopped
    without a new checkpoint (exit 4)."""

    def __init__(self, agents: list[str], pid: int, silent_s: float, timeout_s: float):
        super().__init__(agents, f"pid {pid}, no heartbeat for {silent_s:.0f} s, killed")
        self.pid, self.silent_s, self.timeout_s = pid, silent_s, timeout_s

    def __str__(self) -> str:
        return (
            f"the agent worker holding {', '.join(self.agents)} (pid {self.pid}) stopped answering for "
            f"{self.silent_s:.0f} s (no heartbeat: stopped or frozen; coop.worker_timeout_s is {self.timeout_s:g}), "
            f"so it was killed and the run stopped; {_kept(self.checkpoint, self.run_dir)}"
        )


class WorkerStopped(WorkerDied, RunStopped):
    """A stop (SIGTERM / SIGINT / SIGUSR1) while the agent worker stopped answering: the worker was killed after
    :data:`STOP_GRACE_S` and the run stopped without waiting for its turn's end, so without a new checkpoint
    (exit 128 + signal)."""

    def __init__(self, signum: int, agents: list[str], pid: int, silent_s: float):
        ChdrlError.__init__(self, signum, agents, pid, silent_s)
        self.signum, self.agents, self.pid, self.silent_s = signum, agents, pid, silent_s
        self.how = f"pid {pid}, no heartbeat for {silent_s:.0f} s at a stop, killed"
        self.exit_code = 128 + signum
        self.summed_step = None  # (not known to the worker's wait)
        self.run_dir = None  # set by the CLI
        self.checkpoint = None  # the run's latest checkpoint, set by the loop

    def __str__(self) -> str:
        import signal

        return (
            f"stopped by {signal.Signals(self.signum).name}: the agent worker holding {', '.join(self.agents)} "
            f"(pid {self.pid}) stopped answering for {self.silent_s:.0f} s (no heartbeat: stopped or frozen), so it "
            f"was killed instead of waiting for the turn's end; {_kept(self.checkpoint, self.run_dir)}"
        )


def raise_reply(kind: str, value):
    """A worker's reply that says something went wrong, raised here: NonFiniteError (exit 3) or WorkerError."""
    if kind == "nonfinite":
        from chdrl.core.safety import NonFiniteError

        raise NonFiniteError(*value)
    raise WorkerError(f"agent worker failed:\n{value}")


def stream_chunks(replies: Iterator[tuple[str, Any]], n_steps: int) -> Iterator[Experience]:
    """The chunks of one ``explore`` from a worker's replies, up to and including its end marker.

    The end marker is read together with the last chunk (the one marked ``last``, else the one that completes
    ``n_steps``: explore's contract), so the stream is finished, and the worker free for the next request, by
    the time that chunk reaches the caller's hooks (which may evaluate this agent right away).
    """
    made = 0
    for kind, value in replies:
        if kind in ("error", "nonfinite"):
            raise_reply(kind, value)
        if kind == "ok":  # the end marker without a last chunk: explore(0)
            return
        made += value.steps
        if value.last if value.last is not None else made >= n_steps:
            end = next(replies)  # the end marker (or what went wrong after the last chunk)
            if end[0] != "ok":
                raise_reply(*end)
            yield value
            return
        yield value


class AgentWorker:
    """One process hosting several agents; requests are answered strictly in order.

    ``timeout_s``: seconds without a heartbeat after which a wait gives the worker up (the recipe's
    ``coop.worker_timeout_s``; None: :data:`WORKER_TIMEOUT_S`).
    """

    def __init__(
        self,
        specs: list[tuple[str, type, Any, Any]],
        threads: int,
        flush_denormal: bool = False,
        timeout_s: float | None = None,
    ):
        # no plain fork of a process that holds torch / MuJoCo state: spawn, or a forkserver (set_worker_start_method)
        ctx = mp.get_context(_START["method"])
        self.names = [spec[0] for spec in specs]
        self.requests, self.replies = ctx.Queue(), ctx.Queue()
        self.cut = ctx.Event()  # set with the main process's turn cut (chdrl.core.safety)
        self.timeout_s = float(WORKER_TIMEOUT_S if timeout_s is None else timeout_s)
        self._poll_s = min(POLL_S, self.timeout_s / 4)
        self.beats = ctx.Value("Q", 0, lock=False)  # the worker's heartbeat count (_beat)
        self._seen, self._seen_at, self._looked_at = 0, 0.0, None  # the count last seen changing, when; last look
        self._closing = False
        self.process = ctx.Process(
            target=_serve,
            daemon=True,
            name="chdrl-agent-worker",
            args=(
                self.requests,
                self.replies,
                specs,
                threads,
                flush_denormal,
                self.cut,
                self.beats,
                min(BEAT_S, self.timeout_s / 4),
            ),
        )
        self.process.start()
        # The worker ignores SIGTERM (see _serve), so multiprocessing's exit-time terminate() could not stop it
        # if close() was never reached; this runs before that (atexit is last in, first out).
        atexit.register(self._kill_if_alive)
        from chdrl.core.safety import share_turn_cut

        share_turn_cut(self.cut)
        self._reply()  # "ready": the agents are built
        self.pending = 0  # replies owed for requests sent with ``send`` (evaluations started early)

    def _get(self) -> tuple[str, Any]:
        """The next reply; a bounded wait at a time, so a dead or silent worker ends the run instead of hanging it."""
        try:
            while True:
                try:
                    reply = self.replies.get(timeout=self._poll_s)
                except queue.Empty:
                    if not self.process.is_alive():
                        try:  # a reply it sent just before it ended
                            return self.replies.get(timeout=POLL_S)
                        except queue.Empty:
                            raise self._died() from None
                    self._check_heartbeat()
                    continue
                self._looked_at = None  # a reply: the worker lives; the next wait starts its own count
                return reply
        except KeyboardInterrupt:  # a second signal: stop at once; the reply it owes would never be read
            self._kill_if_alive()
            raise

    def _check_heartbeat(self) -> None:
        """(In a wait) kill the worker and raise when it gave no heartbeat for the timeout, or after a stop
        (or while closing) for :data:`STOP_GRACE_S`. Only waiting time counts: a look after a long pause of this
        process (its own work between waits, or both processes stopped and continued, as by Ctrl-Z) starts anew."""
        now, beats = time.monotonic(), self.beats.value
        if beats != self._seen or self._looked_at is None or now - self._looked_at > 2 * self._poll_s + 1:
            self._seen, self._seen_at = beats, now
        self._looked_at = now
        if beats == 0:  # still starting (its imports, before the first beat): watched for death only
            return
        signum = stop_signal()
        limit = min(self.timeout_s, STOP_GRACE_S) if signum is not None or self._closing else self.timeout_s
        silent = now - self._seen_at
        if silent < limit:
            return
        pid = self.process.pid
        self._kill_if_alive()
        if signum is not None:
            raise WorkerStopped(signum, self.names, pid, silent)
        raise WorkerHung(self.names, pid, silent, self.timeout_s)

    def _died(self) -> WorkerDied:
        code = self.process.exitcode
        if code is not None and code < 0:
            import signal

            how = f"killed by {signal.Signals(-code).name}" if -code in signal.valid_signals() else f"signal {-code}"
        else:
            how = f"exit code {code}"
        return WorkerDied(self.names, f"pid {self.process.pid}, {how}")

    def _reply(self):
        kind, value = self._get()
        if kind in ("error", "nonfinite"):
            raise_reply(kind, value)
        return value

    def send(self, op: str, name: str | None, *args, **kwargs) -> None:
        self.requests.put((op, name, args, kwargs))
        self.pending += 1

    def receive(self):
        self.pending -= 1
        return self._reply()

    def call(self, op: str, name: str | None, *args, **kwargs):
        self.send(op, name, *args, **kwargs)
        return self.receive()

    def explore(self, name: str, n_steps: int) -> Iterator[Experience]:
        """The agent's chunks as the worker makes them (it runs ahead while the caller works on one)."""
        self.send("explore", name, n_steps)
        replies = iter(self._get, None)
        try:
            yield from stream_chunks(replies, n_steps)
        finally:
            self.pending -= 1

    def _kill_if_alive(self) -> None:
        if self.process.is_alive():
            self.process.kill()  # (SIGKILL ends a stopped process too)
            self.process.join(timeout=10)
            for q in (self.requests, self.replies):  # nobody reads them now: exit must not wait on their pipes
                q.cancel_join_thread()

    def close(self) -> None:
        """Close the agents and end the worker; a silent one is given up after :data:`STOP_GRACE_S`, and one closed
        while a ``KeyboardInterrupt`` goes up (a second signal: stop at once) is killed at once."""
        import sys

        from chdrl.core.safety import unshare_turn_cut

        atexit.unregister(self._kill_if_alive)
        unshare_turn_cut(self.cut)
        self._closing = True
        try:
            if self.process.is_alive() and not isinstance(sys.exc_info()[1], KeyboardInterrupt):
                try:
                    self.call("close", None)
                except (WorkerError, WorkerDied, EOFError, OSError):
                    pass
                self.process.join(timeout=30)
        finally:
            self._kill_if_alive()


class RemoteAgent(Agent):
    """The main process's handle on an agent that lives in an :class:`AgentWorker` (the same interface)."""

    def __init__(self, worker: AgentWorker, name: str, local_agent: Agent):
        self._worker, self.name = worker, name
        self.kind, self.config = local_agent.kind, local_agent.config
        self._has_value, self._takes_value = local_agent.has_value, local_agent.takes_value
        self.env_steps = local_agent.env_steps
        self._accepted = local_agent.accepted_transfer
        self._pending_eval = False

    def _call(self, op: str, *args):
        return self._worker.call(op, self.name, *args)

    # -- acting and learning (worker agents never replay the memory: the Agent defaults) ------------
    def explore(self, n_steps: int) -> Iterator[Experience]:
        for exp in self._worker.explore(self.name, n_steps):
            self.env_steps += exp.steps
            yield exp

    def start_evaluate(self, episodes: int, seed: int | None = None, sampled: bool = False) -> None:
        """Begin the evaluation in the worker; :meth:`evaluate` then collects the score."""
        self._worker.send("evaluate", self.name, episodes, seed, *((True,) if sampled else ()))
        self._pending_eval = True

    def evaluate(self, episodes: int, seed: int | None = None, sampled: bool = False) -> float:
        if self._pending_eval:
            self._pending_eval = False
            return self._worker.receive()
        return self._call("evaluate", episodes, seed, *((True,) if sampled else ()))

    def evaluation_steps(self) -> int:
        return self._call("evaluation_steps")

    def reinject_member(self, params, member: int) -> bool:
        return self._call("reinject_member", params, member)

    def losses(self) -> dict[str, float]:
        return self._call("losses")

    def value_estimates(self, obs) -> dict[str, float]:
        return self._call("value_estimates", obs)

    # -- transfer -----------------------------------------------------------------------------------
    def get_mean_policy(self):
        return self._call("get_mean_policy")

    def set_mean_policy(self, params, member: int | None = None) -> None:
        self._call("set_mean_policy", params, member)

    @property
    def has_value(self) -> bool:
        return self._has_value

    @property
    def takes_value(self) -> bool:
        return self._takes_value

    def value_params(self):
        return self._call("value_params")

    def set_value(self, params) -> None:
        self._call("set_value", params)

    def reset_optimizers(self) -> None:
        self._call("reset_optimizers")

    @property
    def accepted_transfer(self) -> bool:
        return self._accepted

    @accepted_transfer.setter
    def accepted_transfer(self, value: bool) -> None:
        self._worker.call("setattr", self.name, "accepted_transfer", value)
        self._accepted = value

    # -- checkpoints --------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"agent": self._call("state_dict"), "worker_rng": self._worker.call("rng", None)}

    def load_state_dict(self, state: dict) -> None:
        self._call("load_state_dict", state["agent"])
        self._worker.call("set_rng", None, state["worker_rng"])
        self.env_steps = state["agent"]["env_steps"]
        self._accepted = state["agent"]["accepted_transfer"]

    def close(self) -> None:
        pass  # the worker closes all its agents (Run.close -> AgentWorker.close)


WORKER_KINDS = (AgentKind.ON_POLICY, AgentKind.POPULATION)


def in_worker(agent) -> bool:
    """Agents the worker may host: they explore and update on their own, never replaying the memory."""
    return agent.kind in WORKER_KINDS
