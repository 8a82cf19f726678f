"""The cooperative loop (Algorithm 1) on TorchRL's ``Trainer``: one global learner, several explorers.

The Trainer iterates the :class:`~chdrl.loop.schedule.CooperativeCollector` (who explores when),
and its hooks carry the paper's mechanisms: the memory relay and the global agent's replay (LGM),
each agent's own update (DU), the scores, and the policy transfer (CE).
"""

from __future__ import annotations

from dataclasses import asdict

from torchrl.trainers import Trainer

from chdrl.loop.common import build_agents, progress_bar, setup_torch
from chdrl.loop.hooks import DistinctiveUpdateHook, GlobalLearnerStepper, GlobalReplayHook, MemoryRelayHook, ScoreHook
from chdrl.loop.pool import Pool
from chdrl.loop.schedule import CooperativeCollector
from chdrl.memory import LocalGlobalMemory
from chdrl.transfer import PolicyTransferHook


def _memory(recipe, pool: Pool):
    off_policy = [a for a in pool.agents.values() if a.kind == "off_policy"]
    if not off_policy:
        return None
    m = recipe.memory
    batch = pool.global_agent.config.batch_size if pool.global_agent.kind == "off_policy" else off_policy[0].config.batch_size
    return LocalGlobalMemory(global_capacity=m.global_capacity, local_capacity=m.local_capacity, p_local=m.p_local,
                             min_local=m.min_local, batch_size=batch, use_local=m.use_local,
                             share_global=m.share_global, seed=recipe.seed)


def build_trainer(recipe, run_log, progress: bool = True):
    """Everything of a cooperative run, wired on a TorchRL Trainer; returns (trainer, parts)."""
    setup_torch(recipe)
    coop = recipe.coop
    agents = build_agents(recipe)
    pool = Pool(agents, coop.global_agent, list(coop.order or agents))
    memory = _memory(recipe, pool)
    collector = CooperativeCollector(pool, coop.warmup_steps, coop.iteration_steps, recipe.total_steps)
    glob = pool.global_agent
    stepper = GlobalLearnerStepper(glob) if glob.kind == "off_policy" else None
    trainer = Trainer(
        collector=collector, total_frames=recipe.total_steps, frame_skip=1, optim_steps_per_batch=None,
        loss_module=getattr(glob, "loss", None), optimization_stepper=stepper, optimizer=None, logger=None,
        clip_grad_norm=False, progress_bar=False, save_trainer_file=None, auto_log_optim_steps=False)
    bar = progress_bar(recipe.total_steps, progress, f"{recipe.name} seed {recipe.seed}")
    relay = MemoryRelayHook(pool, collector, memory, run_log)
    replay = GlobalReplayHook(pool, collector, memory, all_steps=coop.global_updates == "all_steps")
    scores = ScoreHook(pool, collector, memory, run_log, recipe.eval.episodes, bar, replay)
    relay.register(trainer, "memory_relay")  # order matters: episodes reach memory before it is sampled
    DistinctiveUpdateHook(pool, collector, memory).register(trainer, "distinctive_update")
    replay.register(trainer, "global_replay")
    scores.register(trainer, "scores")
    transfer = None
    if coop.cooperative_exploration and coop.transfers:

        def log_event(event):
            run_log.event(**asdict(event))
            run_log.scalar("coop", "transfers", len(transfer.events), event.summed_step)

        transfer = PolicyTransferHook(pool, coop.transfers, coop.gap, scores_ready=scores, on_event=log_event)
        transfer.register(trainer, "policy_transfer")
    parts = dict(pool=pool, memory=memory, collector=collector, relay=relay, replay=replay, scores=scores,
                 transfer=transfer, bar=bar)
    return trainer, parts


def train_cooperative(recipe, run_log, progress: bool = True) -> dict:
    trainer, parts = build_trainer(recipe, run_log, progress)
    pool, scores, memory, transfer = parts["pool"], parts["scores"], parts["memory"], parts["transfer"]
    try:
        scores.score(list(pool.agents))  # initial test scores S_s, S_p, S_c (Algorithm 1 inputs)
        trainer.train()
    finally:
        parts["bar"].close()
        pool.close()
    final = {name: curve[-1][1] for name, curve in scores.curves.items()}
    best = {name: max(s for _, s in curve) for name, curve in scores.curves.items()}
    elite = max(final, key=final.get)
    wall = run_log.summary()["wall_time_s"]
    return run_log.summary(
        method=recipe.method, env=recipe.env, seed=recipe.seed, summed_steps=pool.summed_steps,
        iterations=pool.iteration, final_score=final[elite], best_score=max(best.values()), elite_agent=elite,
        final_scores=final, best_scores=best, curves=scores.curves,
        curve=[(s, max(v)) for s, v in _pool_curve(scores.curves)],
        transfers=len(transfer.events) if transfer else 0,
        global_updates=parts["replay"].updates,
        local_fraction=memory.local_fraction if memory is not None else None,
        episodes=parts["relay"].episodes, local_episodes=parts["relay"].local_episodes,
        agent_steps={n: a.env_steps for n, a in pool.agents.items()},
        wall_time_s=wall, steps_per_s=round(pool.summed_steps / max(wall, 1e-9), 2))


def _pool_curve(curves):
    """Pool score at each scoring step: the best agent's latest score (the paper's CSPC curve)."""
    latest, out = {}, []
    events = sorted((s, n, v) for n, c in curves.items() for s, v in c)
    for i, (step, name, value) in enumerate(events):
        latest[name] = value
        if i + 1 == len(events) or events[i + 1][0] != step:
            out.append((step, list(latest.values())))
    return out
