"""The examples/ scripts run at a tiny budget and assert what each demonstrates (their own asserts)."""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _example(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_memory_in_a_torchrl_sac_loop():
    out = _example("memory_in_a_torchrl_sac_loop").main(frames=2000)
    assert out["local_batches"] > 0 and out["local"] > 0  # local batches, drawn at about p (asserted inside)


def test_transfer_hook_in_a_torchrl_trainer():
    _example("transfer_hook_in_a_torchrl_trainer").main()  # fires past the gap, not below it (asserted inside)


def test_cspc_from_python(tmp_path):
    summary = _example("cspc_from_python").main(steps=1500, root=tmp_path)
    assert set(summary["curves"]) == {"sac", "ppo", "cem"}


@pytest.mark.parametrize("name", ["memory_in_a_torchrl_sac_loop", "transfer_hook_in_a_torchrl_trainer",
                                  "cspc_from_python"])
def test_each_example_says_what_it_shows(name):
    doc = _example(name).__doc__
    assert doc and "python examples/" in doc and "asserts" in doc
