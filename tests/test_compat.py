"""The upstream work-arounds in chdrl/core/compat.py compute what the code they replace computes."""

import pytest
import torch
from tensordict import TensorDict, TensorDictBase

from chdrl.core.compat import fast_inductor_bool_masks


def test_from_any_fast_path_keeps_results():
    t = torch.arange(3)
    assert TensorDictBase.from_any(t) is t  # what tensordict returns for a tensor, without the pandas search
    td = TensorDict({"a": torch.zeros(2)}, [])
    assert TensorDictBase.from_any(td) is td  # anything else: tensordict's own method


def _masks(x, m):
    # bool stores (x <= 0, ~m) and bool loads (m) in vectorised kernels, with the ReLU's saved mask
    return torch.where(m, x, 0.0), x <= 0, ~m


@pytest.mark.parametrize(
    "shape,dtype", [((2, 64, 64), torch.float32), ((3, 37), torch.bfloat16), ((7,), torch.float32)]
)
def test_inductor_bool_masks_are_exact(shape, dtype):
    """Compiled with the fix: the same values as eager, and the generated kernels do use the fix."""
    from torch._inductor.utils import run_and_get_code

    assert fast_inductor_bool_masks()
    g = torch.Generator().manual_seed(0)
    x = torch.randn(shape, generator=g).to(dtype)
    m = torch.randn(shape, generator=g) > 0
    torch._dynamo.reset()
    (out, code) = run_and_get_code(torch.compile(_masks), x, m)
    for got, want in zip(out, _masks(x, m)):
        assert got.dtype == want.dtype and torch.equal(got, want)
    if shape[-1] >= 16:  # long enough for inductor to vectorise
        assert "chdrl_mask" in "".join(code)


def test_inductor_relu_backward_through_saved_masks():
    """A compiled ReLU MLP's gradients (masks saved as bool, reloaded in backward) match eager."""
    assert fast_inductor_bool_masks()
    torch.manual_seed(0)
    net = torch.nn.Sequential(
        torch.nn.Linear(5, 32), torch.nn.ReLU(), torch.nn.Linear(32, 32), torch.nn.ReLU(), torch.nn.Linear(32, 1)
    )
    x = torch.randn(64, 5)
    net(x).sum().backward()
    eager = [p.grad.clone() for p in net.parameters()]
    net.zero_grad()
    torch._dynamo.reset()
    torch.compile(net)(x).sum().backward()
    for got, want in zip((p.grad for p in net.parameters()), eager):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)


def test_flush_denormal_recipe_key_flushes_this_process():
    """``flush_denormal: true`` (the default) makes arithmetic on denormal floats give zero (FTZ/DAZ); false
    keeps them."""
    from helpers import tiny_recipe

    from chdrl.config import validate_recipe
    from chdrl.runtime.setup import setup_torch

    torch.set_flush_denormal(False)  # an earlier test of this process may have left it on: the constant below
    tiny = torch.tensor(1e-40)  # would be stored as 0; below float32's smallest normal, 1.18e-38
    try:
        setup_torch(validate_recipe(tiny_recipe({"type": "sac"})))  # the default
        assert float(tiny * 1.0) == 0.0
        setup_torch(validate_recipe(tiny_recipe({"type": "sac"}, flush_denormal=False)))
        assert float(tiny * 1.0) > 0.0
    finally:
        torch.set_flush_denormal(False)


def test_the_torchrl_internals_the_memory_uses_are_there():
    """Every private TorchRL name the memory relies on (chdrl.core.compat.TORCHRL_INTERNALS) exists in the installed
    TorchRL. On a TorchRL that changed one, this fails naming it: update chdrl/core/compat.py, the one place."""
    import torchrl

    from chdrl.core.compat import torchrl_internals_missing

    missing = torchrl_internals_missing()
    assert not missing, (
        f"TorchRL {torchrl.__version__} changed what chdrl's memory uses: {', '.join(missing)}; "
        f"update chdrl/core/compat.py"
    )


def test_a_changed_torchrl_internal_is_named(monkeypatch):
    from torchrl.data.replay_buffers.storages import Storage

    from chdrl.core.compat import torchrl_internals_missing

    monkeypatch.delattr(Storage, "_rand_given_ndim")
    assert torchrl_internals_missing() == ["torchrl.data.replay_buffers.storages.Storage._rand_given_ndim"]
