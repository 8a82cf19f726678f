"""Environments: any gymnasium env (MuJoCo ``-v5`` tasks in particular) as a TorchRL env.

The stack is kept short because the env is on every agent's hot path: by default only a float32
cast, done on the gymnasium side (cheaper than TorchRL's ``DoubleToFloat``). Episode returns and
lengths come from the finished episodes themselves (:class:`chdrl.agents.EpisodeAssembler`), so
TorchRL's ``RewardSum`` (``episode_reward``) and ``StepCounter`` (``step_count``) are opt-in
(``episode_stats=True``). Hopper-v5 here, one run of ``python bench/bench_env.py``: raw gymnasium
4964 steps/s, TorchRL ``GymEnv`` 1811, the sota-implementations stack 1282, ``make_env`` 2366,
``make_env(episode_stats=True)`` 1409.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from torchrl.envs import Compose, GymWrapper, RewardSum, StepCounter, TransformedEnv


def _float32_obs(env: gym.Env) -> gym.Env:
    space = env.observation_space
    if isinstance(space, gym.spaces.Box) and space.dtype != np.float32:
        box = gym.spaces.Box(space.low.astype(np.float32), space.high.astype(np.float32), space.shape, np.float32)
        env = gym.wrappers.TransformObservation(env, lambda o: np.asarray(o, dtype=np.float32), box)
    return env


def make_env(env_id: str, seed: int | None = None, *, max_episode_steps: int | None = None, device: str = "cpu",
             episode_stats: bool = False, **gym_kwargs):
    """Build ``env_id`` as a seeded TorchRL env with float32 observations (``episode_stats``: also
    ``episode_reward`` and ``step_count``)."""
    kwargs = dict(gym_kwargs)
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = max_episode_steps
    genv = _float32_obs(gym.make(env_id, **kwargs))
    if not isinstance(genv.action_space, gym.spaces.Box):
        raise ValueError(f"env '{env_id}': chdrl agents need a continuous (Box) action space")
    env = GymWrapper(genv, device=device)
    if episode_stats:  # an empty TransformedEnv alone costs ~25% of steps/s, so none unless asked for
        env = TransformedEnv(env, Compose(RewardSum(), StepCounter()))
    if seed is not None:
        env.set_seed(seed)
    return env


def env_dims(env) -> tuple[int, int]:
    return env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
