"""The base of chdrl's TorchRL trainer hooks (the loop's and the policy transfer's).

A hook names the Trainer stage it runs at; registering it adds it there and as a Trainer module, so
its ``state_dict`` is part of the run's checkpoint. Lives above :mod:`chdrl.coop` and
:mod:`chdrl.coop.transfer`, which both build on it.
"""

from __future__ import annotations

from torchrl.trainers import TrainerHookBase

# What hooks hand on to later hooks goes through the batch: the scores hook (Algorithm 1 line 10) puts an
# iteration's {agent: score} under this key, and the policy transfer hook (lines 11-19) acts on them.
ITERATION_SCORES = "iteration_scores"


class TrainerHook(TrainerHookBase):
    stage: str  # a torchrl Trainer stage: "batch_process", "pre_epoch", "post_steps_log", ...

    def register(self, trainer, name: str | None = None):
        name = name or type(self).__name__
        trainer.register_op(self.stage, self)
        trainer.register_module(name, self)

    def state_dict(self):
        return {}

    def load_state_dict(self, state_dict):
        pass
