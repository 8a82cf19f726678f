"""Environments: any gymnasium env (MuJoCo ``-v5`` tasks in particular) as a TorchRL env.

The stack is kept short because the env is on every agent's hot path: the float32 cast is done
on the gymnasium side (cheaper than TorchRL's ``DoubleToFloat``), then TorchRL's ``RewardSum``
(``episode_reward``) and ``StepCounter`` (``step_count``).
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


def make_env(env_id: str, seed: int | None = None, *, max_episode_steps: int | None = None,
             device: str = "cpu", **gym_kwargs) -> TransformedEnv:
    """Build ``env_id`` as a seeded TorchRL env with float32 observations, episode return and step count."""
    kwargs = dict(gym_kwargs)
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = max_episode_steps
    genv = _float32_obs(gym.make(env_id, **kwargs))
    if not isinstance(genv.action_space, gym.spaces.Box):
        raise ValueError(f"env '{env_id}': chdrl agents need a continuous (Box) action space")
    env = TransformedEnv(GymWrapper(genv, device=device), Compose(RewardSum(), StepCounter()))
    if seed is not None:
        env.set_seed(seed)
    return env


def env_dims(env) -> tuple[int, int]:
    return env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
