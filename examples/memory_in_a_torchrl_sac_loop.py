"""The local-global memory in a plain TorchRL SAC loop: a collector, TorchRL's SACLoss, and chdrl's memory as the
replay buffer. Episodes whose return beats a threshold also go to local memory (the memory rule), and each
batch of the learner comes whole from local memory with probability p (Algorithm 3, lines 3-8).

    python examples/memory_in_a_torchrl_sac_loop.py [--frames 4000]

It asserts what it shows: batches were drawn from local memory, about p of them once local memory was ready.
"""

from __future__ import annotations

import argparse

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torchrl.collectors import Collector
from torchrl.envs import GymEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate

import chdrl


def main(frames: int = 4000, p_local: float = 0.5, seed: int = 0) -> dict:
    torch.manual_seed(seed)
    env = GymEnv("Pendulum-v1")
    env.set_seed(seed)
    obs, act = env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
    actor = ProbabilisticActor(
        TensorDictModule(
            torch.nn.Sequential(MLP(in_features=obs, out_features=2 * act, num_cells=[64, 64]), NormalParamExtractor()),
            ["observation"],
            ["loc", "scale"],
        ),
        in_keys=["loc", "scale"],
        spec=env.action_spec,
        distribution_class=TanhNormal,
        return_log_prob=False,
    )
    qnet = ValueOperator(
        MLP(in_features=obs + act, out_features=1, num_cells=[64, 64]), in_keys=["observation", "action"]
    )
    loss = SACLoss(actor, qnet, num_qvalue_nets=2)
    loss.make_value_estimator(gamma=0.99)
    target = SoftUpdate(loss, eps=0.995)
    optim = torch.optim.Adam(loss.parameters(), lr=1e-3)
    memory = chdrl.LocalGlobalMemory(
        global_capacity=100_000, local_capacity=2_000, p_local=p_local, min_local=400, batch_size=64, seed=seed
    )
    # the actor is a plain MLP policy: it needs no transform on the env (torchrl 0.15 warns it may add one)
    collector = Collector(env, actor, frames_per_batch=200, total_frames=frames, auto_register_policy_transforms=False)
    best = -float("inf")  # the threshold: an episode at least as good as the best so far goes to local memory
    local_batches = ready_batches = 0
    for batch in collector:
        episodes, _ = chdrl.split_episodes(batch)  # Pendulum: a 200-step episode per batch
        for ep in episodes:
            ret = ep.get(("next", "reward")).sum().item()
            memory.add_episode(ep, from_global_agent=True, episode_return=ret, min_score=best - 1e-6)
            best = max(best, ret)
        for _ in range(50):  # a few updates per batch
            sample = memory.sample()
            ready_batches += memory.local_ready
            local_batches += memory.last_from_local
            losses = loss(sample)
            (losses["loss_actor"] + losses["loss_qvalue"] + losses["loss_alpha"]).backward()
            optim.step()
            optim.zero_grad()
            target.step()
    collector.shutdown()
    out = {
        "global": memory.len_global,
        "local": memory.len_local,
        "local_fraction": memory.local_fraction,
        "local_batches": local_batches,
        "batches_once_ready": ready_batches,
    }
    assert out["local"] > 0 and local_batches > 0, out
    share = local_batches / max(ready_batches, 1)  # Bernoulli(p) per batch once local memory is ready
    assert abs(share - p_local) < 0.15, (share, out)
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=4000)
    print(main(parser.parse_args().frames))
