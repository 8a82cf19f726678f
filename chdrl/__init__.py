"""chdrl: Cooperative Heterogeneous Deep Reinforcement Learning (CHDRL, NeurIPS 2020) on TorchRL.

The three mechanisms of the paper live in:

* cooperative exploration (CE): :mod:`chdrl.transfer` (hierarchical policy transfer hook),
* local-global memory (LGM): :mod:`chdrl.memory`,
* distinctive update (DU): each agent's own ``explore``/``train`` in :mod:`chdrl.agents`,
  orchestrated by the loop in :mod:`chdrl.loop`.
"""

from chdrl import compat as _compat  # noqa: F401  (upstream work-arounds, see chdrl/compat.py)

__version__ = "0.1.0"
