"""One agent alone (the paper's SAC / PPO / CEM columns): explore, learn, evaluate every ``eval.every`` steps."""

from __future__ import annotations

from chdrl.agents import episode_return
from chdrl.loop.common import build_agents, progress_bar, setup_torch
from chdrl.memory import LocalGlobalMemory
from chdrl.runlog import RunLog


def train_single(recipe, run_log: RunLog, progress: bool = True) -> dict:
    setup_torch(recipe)
    (name, agent), = build_agents(recipe).items()
    memory = None
    if agent.kind == "off_policy":  # a plain FIFO replay: the global storage alone
        memory = LocalGlobalMemory(global_capacity=recipe.memory.global_capacity, local_capacity=1, p_local=0.0,
                                   min_local=0, use_local=False, batch_size=agent.config.batch_size, seed=recipe.seed)
    total, every, k = recipe.total_steps, recipe.eval.every, recipe.eval.episodes
    steps, next_eval, curve = 0, every, []
    bar = progress_bar(total, progress, f"{recipe.name} seed {recipe.seed}")

    def evaluate():
        score = agent.evaluate(k)
        curve.append((steps, score))
        run_log.scalar(name, "eval_score", score, steps)
        for key, value in agent.losses().items() if hasattr(agent, "losses") else ():
            run_log.scalar(name, key, value, steps)
        bar.set_postfix({name: f"{score:.1f}"})

    evaluate()
    try:
        while steps < total:
            for exp in agent.explore(min(next_eval, total) - steps):
                for ep in exp.episodes:
                    ret = episode_return(ep)
                    run_log.scalar(name, "train_return", ret, steps + exp.steps)
                    if memory is not None:
                        memory.add_episode(ep, from_global_agent=True, episode_return=ret)
                steps += exp.steps
                if memory is not None:
                    agent.train(exp.steps, memory)
                bar.update(exp.steps)
            if steps >= next_eval or steps >= total:
                evaluate()
                while next_eval <= steps:
                    next_eval += every
    finally:
        bar.close()
        agent.close()
    wall = run_log.summary()["wall_time_s"]
    best = max(s for _, s in curve)
    return run_log.summary(method=recipe.method, env=recipe.env, seed=recipe.seed, summed_steps=steps,
                           final_score=curve[-1][1], best_score=best, curve=curve, wall_time_s=wall,
                           steps_per_s=round(steps / max(wall, 1e-9), 2))
