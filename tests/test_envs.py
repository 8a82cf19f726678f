"""make_env's step (``LeanGymWrapper``) gives what TorchRL's ``GymWrapper`` step gives, bit for bit: the same keys in
the same order, dtypes, shapes, device and values, through terminations (Hopper falls) and time limits (Pendulum's
200 steps); an env it does not cover takes ``GymWrapper``'s own step."""

import gymnasium as gym
import pytest
import torch
from torchrl.envs import GymWrapper

from chdrl.core.envs import LeanGymWrapper, _float32_obs, make_env


def _pair(env_id: str, seed: int, **kwargs):
    lean = make_env(env_id, seed, **kwargs)
    plain = GymWrapper(_float32_obs(gym.make(env_id, **kwargs)), device="cpu")
    plain.set_seed(seed)
    assert type(lean) is LeanGymWrapper
    return lean, plain


def _same(a, b) -> None:
    assert list(a.keys(True, True)) == list(b.keys(True, True))
    assert a.batch_size == b.batch_size and a.device == b.device
    for key in a.keys(True, True):
        x, y = a.get(key), b.get(key)
        assert x.dtype == y.dtype and x.shape == y.shape and x.device == y.device, key
        assert torch.equal(x, y), key


@pytest.mark.parametrize("env_id, steps", [("Hopper-v5", 400), ("Pendulum-v1", 450)])
def test_the_lean_step_is_gymwrappers_step(env_id, steps):
    lean, plain = _pair(env_id, 3, max_episode_steps=150 if env_id == "Hopper-v5" else None)
    gen = torch.Generator().manual_seed(0)
    td_a, td_b = lean.reset(), plain.reset()
    _same(td_a, td_b)
    ends = {"terminated": 0, "truncated": 0}
    for i in range(steps):
        action = lean.action_spec.space.low + (lean.action_spec.space.high - lean.action_spec.space.low) * torch.rand(
            lean.action_spec.shape, generator=gen
        )
        td_a, td_b = td_a.set("action", action.clone()), td_b.set("action", action.clone())
        if i % 2:  # through EnvBase.step, which calls _step
            out_a, out_b = lean.step(td_a)["next"], plain.step(td_b)["next"]
        else:
            out_a, out_b = lean._step(td_a), plain._step(td_b)
        _same(out_a, out_b)
        if bool(out_a["done"]):
            ends["terminated" if bool(out_a["terminated"]) else "truncated"] += 1
            td_a, td_b = lean.reset(), plain.reset()
            _same(td_a, td_b)
        else:
            td_a, td_b = out_a.clone(), out_b.clone()
    # the episode ends the test went through: Hopper falls (or reaches its 150-step limit), Pendulum's limit
    assert ends["terminated" if env_id == "Hopper-v5" else "truncated"] > 0, ends
    assert lean.__dict__["_lean_step_parts"] is not None  # the lean step ran, not GymWrapper's
    lean.close(), plain.close()


def test_rollouts_match_and_an_env_it_does_not_cover_takes_gymwrappers_step():
    lean, plain = _pair("Pendulum-v1", 0)
    policy = lambda td: td.set("action", torch.tanh(td["observation"][..., :1]) * 2)  # noqa: E731
    _same(
        lean.rollout(500, policy, break_when_any_done=False, auto_reset=True),
        plain.rollout(500, policy, break_when_any_done=False, auto_reset=True),
    )
    skip = LeanGymWrapper(_float32_obs(gym.make("Pendulum-v1")), frame_skip=2, device="cpu")
    skip.set_seed(0)
    skip._step(skip.reset().set("action", torch.zeros(1)))
    assert skip.__dict__["_lean_step_parts"] is None  # two frames a step: GymWrapper's own loop
    lean.close(), plain.close(), skip.close()
