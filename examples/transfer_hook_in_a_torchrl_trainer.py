"""chdrl's policy transfer hook in one's own TorchRL ``Trainer``, with two plain TorchRL actors.

After each collected batch a scoring op (registered first, at ``post_steps_log``) scores both actors on the same
start states and writes ``{name: score}`` under the batch key ``"iteration_scores"``; the transfer hook, at the
same stage, moves the better actor's weights into the other when the score gap exceeds f (Algorithm 1, lines
11-19). No chdrl pool, recipe or run directory is involved.

    python examples/transfer_hook_in_a_torchrl_trainer.py

It asserts what it shows: with f below the measured gap the transfer fires (and the receiver then acts as the
source did), with f above it nothing moves.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import Collector
from torchrl.envs import GymEnv
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.modules import MLP, Actor
from torchrl.trainers import Trainer

import chdrl
from chdrl.coop.transfer import TorchRLPolicy


def _actor(env, seed: int) -> Actor:
    torch.manual_seed(seed)
    obs, act = env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
    net = torch.nn.Sequential(MLP(in_features=obs, out_features=act, num_cells=[32]), torch.nn.Tanh())
    return Actor(TensorDictModule(net, ["observation"], ["action"]).module, spec=env.action_spec)


def _score(env, actor) -> float:
    env.set_seed(100)  # the same start state for both: the gap compares like with like
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return env.rollout(200, actor).get(("next", "reward")).sum().item()


def run(gap: float) -> tuple[list, dict]:
    env = GymEnv("Pendulum-v1")
    actors = {"a": _actor(env, 0), "b": _actor(env, 1)}
    agents = {name: TorchRLPolicy(actor, torch.optim.Adam(actor.parameters())) for name, actor in actors.items()}
    collector = Collector(  # (a plain MLP policy: no env transform to add, torchrl 0.15 warns it may add one)
        GymEnv("Pendulum-v1"),
        actors["a"],
        frames_per_batch=200,
        total_frames=400,
        auto_register_policy_transforms=False,
    )
    trainer = Trainer(
        collector=collector,
        total_frames=400,
        frame_skip=1,
        optim_steps_per_batch=0,
        loss_module=None,
        optimizer=None,
        logger=None,
        progress_bar=False,
        save_trainer_file=None,
    )
    measured = {}

    def score(batch):
        measured.update({name: _score(env, actor) for name, actor in actors.items()})
        batch.set_non_tensor("iteration_scores", dict(measured))  # the hook's documented batch key

    trainer.register_op("post_steps_log", score)
    edges = [("a", "b"), ("b", "a")]
    events = []
    chdrl.PolicyTransferHook(agents, edges, gap=gap, on_event=events.append).register(trainer, "transfer")
    trainer.train()
    return events, measured


def main() -> dict:
    _, scores = run(gap=1e12)  # measure the gap once (a gap f far past any score: nothing can fire)
    gap = abs(scores["a"] - scores["b"])
    fired, after = run(gap=gap / 2)
    assert len(fired) == 1 and fired[0].score_gap > gap / 2, fired  # past f: the better one's weights moved
    assert after["a"] == after["b"]  # the receiver now acts as the source
    none, _ = run(gap=2 * gap)
    assert none == []  # below f: nothing moves
    print(
        f"gap {gap:.1f}: transfer {fired[0].src} -> {fired[0].dst} with f = {gap / 2:.1f}, none with f = {2 * gap:.1f}"
    )
    return {"gap": gap, "fired": fired, "after": after, "none": none}


if __name__ == "__main__":
    main()
