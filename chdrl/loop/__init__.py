"""The training loops: one agent alone, or a cooperative pool (Algorithm 1)."""


def train(recipe, run_log, progress: bool = True) -> dict:
    if recipe.coop is None:
        from chdrl.loop.single import train_single

        return train_single(recipe, run_log, progress)
    from chdrl.loop.cooperative import train_cooperative

    return train_cooperative(recipe, run_log, progress)
