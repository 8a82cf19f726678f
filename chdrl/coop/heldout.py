"""Held-out scoring: a run's policies scored on start states that no scoring of the run ever saw.

The max average return (the paper's Table 1) is the highest of many scorings, each on the same few start
states that also decide the transfers, and for a pool the highest over its agents too: an optimistic
figure. At the run's end the reported agent's final policy (the elite of a pool; the agent of a
single-agent run), and the copy of the policy its best in-run score selected, are each scored
deterministically on ``eval.heldout_episodes`` episodes from an evaluation env seeded
:data:`HELDOUT_SEED`, the same start states for every run of an env, whatever its seed or method; these
steps are not counted. :func:`random_reference` scores a uniformly random policy on those start states,
the 0 of the report's fixed-reference normalisation; :func:`still_reference` the policy that always plays the
middle of the action box (no torque on a MuJoCo body), which on an env that pays for staying healthy (Ant)
is the score of standing still, a floor a learned policy must clear to have learned to move.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase

from chdrl.core.envs import env_dims, make_env
from chdrl.core.evaluation import play_episodes
from chdrl.core.seeding import HELDOUT_SEED
from chdrl.nets import MeanPolicy, deterministic_actor


def heldout_env(env_id: str, max_episode_steps: int | None = None):
    return make_env(env_id, HELDOUT_SEED, max_episode_steps=max_episode_steps)


def heldout_score(
    env_id: str,
    params: TensorDictBase,
    hidden: list[int],
    activation: str,
    episodes: int,
    max_episode_steps: int | None = None,
    action_map: str = "squash",
) -> tuple[float, int]:
    """The mean return of ``episodes`` deterministic episodes of the mean policy ``params`` on the held-out
    start states, and the env steps they took; ``action_map`` as the scored agent acts
    (:class:`~chdrl.nets.DeterministicPolicy`)."""
    env = heldout_env(env_id, max_episode_steps)
    try:
        obs_dim, act_dim = env_dims(env)
        module = MeanPolicy(obs_dim, act_dim, list(hidden), activation)
        TensorDict.from_module(module).data.copy_(params.to("cpu"))
        return play_episodes(env, deterministic_actor(module, env.action_spec, action_map), episodes)
    finally:
        env.close()


def _reference(env_id: str, make_policy, episodes: int, max_episode_steps: int | None) -> float:
    """The mean return on the held-out start states of ``make_policy(action_spec)``, its draws seeded too."""
    env = heldout_env(env_id, max_episode_steps)
    try:
        with torch.no_grad(), torch.random.fork_rng(devices=[]):
            torch.manual_seed(HELDOUT_SEED)
            return play_episodes(env, make_policy(env.action_spec), episodes)[0]
    finally:
        env.close()


def random_reference(env_id: str, episodes: int = 20, max_episode_steps: int | None = None) -> float:
    """The mean return of a uniformly random policy on the held-out start states."""
    from torchrl.envs.utils import RandomPolicy

    return _reference(env_id, RandomPolicy, episodes, max_episode_steps)


def still_reference(env_id: str, episodes: int = 20, max_episode_steps: int | None = None) -> float:
    """The mean return of the policy that plays the middle of the action box at every step, on the held-out
    start states."""

    def still(spec):
        middle = (spec.space.low + spec.space.high) / 2
        return lambda td: td.set("action", middle.clone())

    return _reference(env_id, still, episodes, max_episode_steps)
