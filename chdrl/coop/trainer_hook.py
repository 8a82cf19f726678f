"""The base of chdrl's TorchRL trainer hooks: the policy transfer is one (:mod:`chdrl.coop.transfer`).

A hook names the Trainer stage it runs at; registering it adds it there and as a Trainer module, so
its ``state_dict`` is part of the Trainer's. chdrl's own loop (:mod:`chdrl.coop.loop`) calls the transfer
directly, on the scores of each iteration; a user's ``Trainer`` runs it as a registered hook.
"""

from __future__ import annotations

from torchrl.trainers import TrainerHookBase

# In a user's Trainer, the scores reach the policy transfer hook (Algorithm 1 lines 11-19) through the batch: a
# scoring op registered before it (line 10) puts an iteration's {agent: score} under this key.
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
