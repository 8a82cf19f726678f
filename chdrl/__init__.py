"""chdrl: Cooperative Heterogeneous Deep Reinforcement Learning (CHDRL, NeurIPS 2020) on TorchRL.

The three mechanisms of the paper live in:

* cooperative exploration (CE): :mod:`chdrl.coop.transfer` (hierarchical policy transfer hook),
* local-global memory (LGM): :mod:`chdrl.memory`,
* distinctive update (DU): each agent's own ``explore``/``train`` in :mod:`chdrl.agents`,
  orchestrated by the loop in :mod:`chdrl.coop`.
"""

# No torch here: ``chdrl --help`` and ``chdrl --version`` answer without it. The upstream work-arounds
# (chdrl/core/compat.py) come with the networks (chdrl/nets.py), which every agent and policy is built from.

__version__ = "0.1.0"
