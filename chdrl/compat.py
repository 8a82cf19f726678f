"""Work-arounds for upstream (tensordict / TorchRL) gaps, each in one place, each naming what it fixes.

Imported by :mod:`chdrl` itself, so every entry point gets them.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

# tensordict 0.14: ``TensorDictBase.from_any(tensor)`` returns the tensor unchanged, but only after
# ``importlib.util.find_spec("pandas")`` (a sys.path search, ~0.1 ms) on every call. TensorDictModule
# calls it for each output of each forward (``_write_to_tensordict``), i.e. every env step of every
# policy: ~10% of a collector's step on Hopper (cProfile, bench/RESULTS.md). A plain tensor takes the
# same exit without the search; everything else goes to tensordict's own method.
_from_any = TensorDictBase.from_any.__func__
if not getattr(_from_any, "_chdrl_fast_tensor_path", False):
    def _fast_from_any(cls, obj, *args, **kwargs):
        if isinstance(obj, torch.Tensor) and not isinstance(obj, TensorDictBase):
            return obj
        return _from_any(cls, obj, *args, **kwargs)

    _fast_from_any._chdrl_fast_tensor_path = True
    TensorDictBase.from_any = classmethod(_fast_from_any)
