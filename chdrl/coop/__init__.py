"""The training loop: a pool of agents (one, or a cooperative hierarchy) on a TorchRL Trainer."""


def train(recipe, run_log, progress: bool = True, resume_state: dict | None = None, on_start=None,
          handle_signals: bool = False) -> dict:
    """Build the run (agents, memory, hooks) and train it; ``on_start()`` is called once it is built and loaded:
    a failure before that is a start-up failure (the CLI then removes the new run's directory).
    ``handle_signals``: chdrl's checkpoint-on-signal (:meth:`chdrl.coop.run.Run.train`), which the CLI asks for;
    by default a run inside a host program leaves signals to the host."""
    from chdrl.coop.run import Run

    run = Run(recipe, run_log, progress)
    if resume_state is not None:
        try:
            run.load_state_dict(resume_state)
        except BaseException:  # e.g. a changed recipe: stop the agent worker before the error goes up
            run.bar.close()
            run.close()
            raise
    if on_start is not None:
        on_start()
    return run.train(handle_signals=handle_signals)
