"""The training loop: a pool of agents (one, or a cooperative hierarchy) on a TorchRL Trainer."""


def train(recipe, run_log, progress: bool = True, resume_state: dict | None = None) -> dict:
    from chdrl.loop.cooperative import Run

    run = Run(recipe, run_log, progress)
    if resume_state is not None:
        run.load_state_dict(resume_state)
    return run.train()
