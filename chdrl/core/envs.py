"""Environments: any gymnasium env (MuJoCo ``-v5`` tasks in particular) as a TorchRL env.

The stack is kept short because the env is on every agent's hot path: by default only a float32
cast, done on the gymnasium side (cheaper than TorchRL's ``DoubleToFloat``). Episode returns and
lengths come from the finished episodes themselves (:class:`chdrl.core.episodes.EpisodeStitcher`), so
TorchRL's ``RewardSum`` (``episode_reward``) and ``StepCounter`` (``step_count``) are opt-in
(``episode_stats=True``), and the env's step is :class:`LeanGymWrapper`'s. Hopper-v5, ``python
bench/bench_env.py`` (median of 3 rounds, ``bench/RESULTS.md``): raw gymnasium 5072 steps/s, TorchRL ``GymEnv``
2269, the sota-implementations stack 1477, this stack with ``GymWrapper``'s own step 2050, ``make_env`` 2326,
``make_env(episode_stats=True)`` 1722.

An env of one's own: register it with gymnasium (``gymnasium.register(id, entry_point="pkg.module:Class")``; it
then works everywhere, in worker processes too), or hand chdrl a factory of TorchRL envs with
:func:`register_env` (this process only).
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
from tensordict import TensorDict
from torchrl.data import Categorical, OneHot
from torchrl.envs import Compose, EnvBase, GymWrapper, RewardSum, StepCounter, TransformedEnv

_FACTORIES: dict[str, Callable[[], EnvBase]] = {}  # register_env: env name -> factory of TorchRL envs

# The paper's Ant and Humanoid, as its mujoco-py -v2 tasks were under MuJoCo >= 2.0: their contact forces
# (cfrc_ext) were all zeros (openai/gym#1541, Farama-Foundation/Gymnasium#214), so neither the observation
# carried them nor the reward their cost. The -v5 tasks with both switched off, as gymnasium ids of their own
# (registered on import, so a worker or Ray process that makes envs has them too): Ant's observation is 27-dim.
PAPER_TASKS = {"chdrl/AntPaper-v5": "Ant-v5", "chdrl/HumanoidPaper-v5": "Humanoid-v5"}
PAPER_TASK_KWARGS = {"include_cfrc_ext_in_observation": False, "contact_cost_weight": 0.0}


def _register_paper_tasks() -> None:
    for name, base in PAPER_TASKS.items():
        if name not in gym.registry:
            spec = gym.spec(base)
            gym.register(
                name,
                entry_point=spec.entry_point,
                max_episode_steps=spec.max_episode_steps,
                kwargs={**spec.kwargs, **PAPER_TASK_KWARGS},
            )


_register_paper_tasks()


def register_env(name: str, factory: Callable[[], EnvBase]) -> None:
    """Make ``name`` a recipe's ``env``: ``factory()`` returns a new TorchRL env (an ``EnvBase``) with an
    ``"observation"`` entry and a continuous (bounded) action spec. chdrl seeds each env it makes
    (``env.set_seed``), applies ``eval.max_episode_steps`` (TorchRL's ``StepCounter``) and reads
    ``("next", "reward")`` / ``("next", "done")`` as for a gymnasium env. The factory lives in this process: a
    run that moves agents to another one (``coop.worker``, a population's ``eval_workers``) needs a
    gymnasium-registered id instead. Registering a name again replaces its factory.

    Args:
        name: the recipe's ``env`` it answers to (not a gymnasium id).
        factory: a callable with no argument returning a new TorchRL ``EnvBase``.

    Returns:
        None.

    Raises:
        TypeError: a name that is not a string, or a factory that is not callable.
        ValueError: a name that is a gymnasium id.
    """
    if not isinstance(name, str) or not name:
        raise TypeError(f"register_env: name must be a non-empty string, got {name!r}")
    if not callable(factory):
        raise TypeError(f"register_env: factory must be callable (returning a TorchRL env), got {factory!r}")
    if name in gym.registry:
        raise ValueError(f"register_env: '{name}' is a gymnasium env id; give your env a name of its own")
    _FACTORIES[name] = factory


def registered_env(name: str) -> bool:
    """Whether ``name`` is an env of :func:`register_env` (not a gymnasium id)."""
    return name in _FACTORIES


def _from_factory(name: str, max_episode_steps: int | None) -> EnvBase:
    env = _FACTORIES[name]()
    if not isinstance(env, EnvBase):
        raise TypeError(
            f"env '{name}': its register_env factory returned {type(env).__name__}, not a TorchRL env "
            "(wrap a gymnasium env in torchrl.envs.GymWrapper)"
        )
    if "observation" not in env.observation_spec.keys():
        raise ValueError(
            f"env '{name}': chdrl agents read the 'observation' entry; the env has "
            f"{', '.join(map(str, env.observation_spec.keys()))} (rename it with torchrl's RenameTransform)"
        )
    if not env.action_spec.dtype.is_floating_point or not hasattr(getattr(env.action_spec, "space", None), "low"):
        raise ValueError(
            f"env '{name}': chdrl agents need a continuous bounded action spec, got {type(env.action_spec).__name__}"
        )
    if max_episode_steps is not None:
        env = TransformedEnv(env, StepCounter(max_steps=max_episode_steps))
    return env


class LeanGymWrapper(GymWrapper):
    """TorchRL's ``GymWrapper`` with a shorter step for the envs :func:`make_env` builds.

    TorchRL gap, worked around here only: ``GymWrapper._step`` (torchrl 0.15) looks its composite specs, keys and
    device up again on every step (the action spec through the full action spec, the reward spec, the first
    observation leaf, the reward key) and copies its output onto its own device; on a MuJoCo task that is most of
    a step's time, more than the simulation. For one env with a single observation and a single action (no frame
    skip, no info reader, not batched) this step calls the very functions it calls (the action spec's
    ``to_numpy``, the env's ``step`` and ``_output_transform``, ``read_done``, the leaf specs' ``encode``), with
    the leaf specs and keys looked up once, at the first step: the same tensors, bit for bit
    (``tests/test_envs.py`` steps both side by side). Any other env takes ``GymWrapper``'s own step.
    """

    def _lean_parts(self):
        obs = list(self.observation_spec.items(True, True))
        simple = (
            len(self.action_keys) == 1
            and len(obs) >= 1
            and self.wrapper_frame_skip == 1
            and self._convert_actions_to_numpy
            and not self.info_dict_reader
            and not self._is_batched
            and not isinstance(self.action_spec, (OneHot, Categorical))
        )
        if not simple:
            return None
        (obs_key, obs_spec) = obs[0]  # GymLikeEnv.read_obs encodes a non-dict observation with the first leaf
        return self.action_spec, obs_key, obs_spec, self.reward_spec, self.reward_key, self.action_key

    def _step(self, tensordict):
        parts = self.__dict__.get("_lean_step_parts", False)
        if parts is False or self.__dict__.get("_lean_step_device") != self.device:  # (env.to() makes new specs)
            parts = self.__dict__["_lean_step_parts"] = self._lean_parts()
            self.__dict__["_lean_step_device"] = self.device
        if parts is None:
            return super()._step(tensordict)
        action_spec, obs_key, obs_spec, reward_spec, reward_key, action_key = parts
        action = action_spec.to_numpy(tensordict[action_key], safe=False)
        obs, reward, terminated, truncated, done, _ = self._output_transform(self._env.step(action))
        terminated, truncated, done, _ = self.read_done(terminated=terminated, truncated=truncated, done=done)
        reward = 0 if reward is None else 0 + reward  # as GymLikeEnv._step sums a (skip-1) frame's reward
        if isinstance(reward, int) and reward == 0:
            reward = reward_spec.zero()
        else:
            reward = reward_spec.encode(reward, ignore_device=True)
        out = {obs_key: obs_spec.encode(obs, ignore_device=True), reward_key: reward}
        if truncated is not None:
            out["truncated"] = truncated
        out["done"] = done
        out["terminated"] = done.clone() if terminated is None else terminated
        if self.device is None or self.device.type == "cpu":  # (its tensors are on the CPU already)
            return TensorDict._new_unsafe(out, batch_size=tensordict.batch_size, device=self.device)
        return TensorDict._new_unsafe(out, batch_size=tensordict.batch_size).to(self.device)


def _float32_obs(env: gym.Env) -> gym.Env:
    space = env.observation_space
    if isinstance(space, gym.spaces.Box) and space.dtype != np.float32:
        box = gym.spaces.Box(space.low.astype(np.float32), space.high.astype(np.float32), space.shape, np.float32)
        env = gym.wrappers.TransformObservation(env, lambda o: np.asarray(o, dtype=np.float32), box)
    return env


def make_env(
    env_id: str,
    seed: int | None = None,
    *,
    max_episode_steps: int | None = None,
    device: str = "cpu",
    episode_stats: bool = False,
    **gym_kwargs,
):
    """Build ``env_id`` as a seeded TorchRL env with float32 observations (``episode_stats``: also
    ``episode_reward`` and ``step_count``)."""
    if env_id in _FACTORIES:
        env = _from_factory(env_id, max_episode_steps)
        if episode_stats:
            env = TransformedEnv(env, Compose(RewardSum(), StepCounter()))
        if seed is not None:
            env.set_seed(seed)
        return env
    kwargs = dict(gym_kwargs)
    if max_episode_steps is not None:
        kwargs["max_episode_steps"] = max_episode_steps
    genv = _float32_obs(gym.make(env_id, **kwargs))
    if not isinstance(genv.action_space, gym.spaces.Box):
        raise ValueError(f"env '{env_id}': chdrl agents need a continuous (Box) action space")
    env = LeanGymWrapper(genv, device=device)
    if episode_stats:  # an empty TransformedEnv alone costs ~25% of steps/s, so none unless asked for
        env = TransformedEnv(env, Compose(RewardSum(), StepCounter()))
    if seed is not None:
        env.set_seed(seed)
    return env


def env_dims(env) -> tuple[int, int]:
    return env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
