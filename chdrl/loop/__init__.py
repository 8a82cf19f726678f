"""The training loop: a pool of agents (one, or a cooperative hierarchy) on a TorchRL Trainer."""


def train(recipe, run_log, progress: bool = True, resume_state: dict | None = None) -> dict:
    from chdrl.loop.cooperative import Run

    run = Run(recipe, run_log, progress)
    if resume_state is not None:
        try:
            run.load_state_dict(resume_state)
        except BaseException:  # e.g. a changed recipe: stop the agent worker before the error goes up
            run.bar.close()
            run.close()
            raise
    return run.train()
