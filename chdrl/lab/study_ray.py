"""``chdrl study STUDY.yaml --backend ray [--address ADDR]``: a study's runs as Ray tasks, on one machine or a cluster.

Each (recipe, seed) that is not finished becomes one Ray task that declares what its run needs (CPUs: the
run's processes x its threads; a GPU with ``device: cuda``) and runs the very ``python -m chdrl.cli train``
command the process backend would, on whichever node Ray places it. The run writes its directory in the
study folder, which on a cluster must be storage every node sees (the same path everywhere), and its
checkpoints there or under ``--checkpoint-dir`` (shared too). At each start, first or retried, the task
looks for a checkpoint: found, it resumes (``--resume``); none, it starts the run afresh. A task whose node
or worker process dies, or whose run is killed by a signal (e.g. the OOM killer), is retried by Ray
(``max_retries``) and so continues from the run's last checkpoint; a run that exits with an error (a bad
recipe, a non-finite loss) is not retried and is reported as failed, as with processes.

Without ``--address`` a local Ray is started with this machine's CPUs (and stopped at the end); with one,
the study joins that cluster (``ray start --head`` on one node, ``ray start --address=HEAD:6379`` on the
others; see the README's "Scale out"). Ray is an extra: ``pip install 'chdrl[ray]'``.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

from chdrl.core.ray_runtime import start_ray

RETRIES = 3  # Ray retries of a run whose node, worker or process died


class RunKilled(RuntimeError):
    """The run's process died of a signal (not an error of its own): Ray retries the task."""


def run_resources(recipe) -> dict:
    """What one run asks Ray for: a CPU per thread of each of its processes; a GPU when it trains on CUDA."""
    from chdrl.runtime.setup import run_processes

    threads = 1 if recipe.threads == "auto" else int(recipe.threads)
    out = {"num_cpus": run_processes(recipe) * threads}
    if str(recipe.device).startswith("cuda"):
        out["num_gpus"] = 1
    return out


def train_task(
    fresh: list[str], resume: list[str], run_dir: str, checkpoints: str | None, log: str, pid_file: str, cores: int
) -> int:
    """One run, on a Ray worker: resume from its last checkpoint if it has one, else start it afresh."""
    from chdrl.core.checkpoint_paths import list_checkpoints  # (no torch in the task's worker)
    from chdrl.core.launch import child_setup

    run = Path(run_dir)
    found = list_checkpoints(run, Path(checkpoints) if checkpoints else None)
    resuming = bool(found) and (run / "recipe.yaml").is_file()
    if not resuming and run.exists():  # a start killed before its first checkpoint
        shutil.rmtree(run)
    cmd = resume if resuming else fresh
    with open(log, "a") as fh:
        fh.write(
            f"# chdrl study (ray task, {'resume' if resuming else 'fresh'}) "
            f"{time.strftime('%Y-%m-%d %H:%M:%S')}: {' '.join(cmd)}\n"
        )
        fh.flush()
        proc = subprocess.Popen(
            cmd,
            stdout=fh,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env={**os.environ, "CHDRL_CORES": str(cores)},
            preexec_fn=child_setup(),
        )
    Path(pid_file).write_text(f"{os.getpid()}\n{proc.pid}\n")  # the worker and the run (tests kill the worker)
    try:
        code = proc.wait()
    except KeyboardInterrupt:  # ray.cancel: the study is stopping; the run checkpoints at its next turn end
        proc.send_signal(signal.SIGTERM)
        proc.wait()
        raise
    if code < 0:
        raise RunKilled(f"run process killed by signal {-code}")
    return code


def run_on_ray(
    study,
    pending: list,
    checkpoint_dir: Path | None,
    address: str | None,
    on_poll,
    poll_s: float,
    cores: int,
    *,
    command,
    take_lock,
    release_lock,
    run_failure,
) -> list[str]:
    """Submit every pending run as a Ray task and wait for all; ``on_poll(running, ended)`` after each poll.

    Returns the failed runs' descriptions. Ctrl-C / SIGTERM cancels the tasks: each run stops at its next
    checkpoint (its task sends it SIGTERM), as with processes. ``command``, ``take_lock``, ``release_lock`` and
    ``run_failure`` are the study's own (:mod:`chdrl.lab.study`), so a run means the same on either backend.
    """
    ray, started_here = start_ray(address, cores)
    task = ray.remote(train_task)
    refs, ended, failed = {}, [], []
    try:
        for run in pending:
            take_lock(run)
            resources = run_resources(run.recipe_model)
            opts = {**resources, "max_retries": RETRIES, "retry_exceptions": [RunKilled]}
            checkpoints = str((checkpoint_dir / run.name).absolute()) if checkpoint_dir is not None else None
            pid_file = run.log.with_suffix(".ray")
            if run.status == "fresh":
                run.log.write_text("")
            ref = task.options(**opts).remote(
                command(run, study, checkpoint_dir, "fresh"),
                command(run, study, checkpoint_dir, "resume"),
                str(run.dir.absolute()),
                checkpoints,
                str(run.log.absolute()),
                str(pid_file.absolute()),
                resources["num_cpus"],
            )
            refs[ref] = run
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=len(refs), timeout=poll_s)
            for ref in ready:
                run = refs.pop(ref)
                release_lock(run)
                ended.append(run)
                try:
                    code = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - its retries are spent
                    failed.append(f"{run.name} ({type(exc).__name__}: {str(exc).splitlines()[0]}, see {run.log})")
                    continue
                if (why := run_failure(run, study, code)) is not None:
                    failed.append(why)
            on_poll(list(refs.values()), ended)
    except BaseException:
        for ref in refs:
            ray.cancel(ref)  # KeyboardInterrupt in the task: its run checkpoints, then exits
        if refs:
            ray.wait(list(refs), num_returns=len(refs), timeout=None)
        for run in refs.values():
            release_lock(run)
        raise
    finally:
        if started_here:
            ray.shutdown()
    return failed
