"""The examples/ scripts run at a tiny budget; each returns what it demonstrates, and the test asserts it here
(the examples' own asserts are for a reader, and vanish under ``python -O``)."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _example(name: str):
    if str(ROOT / "examples") not in sys.path:  # as `python examples/<name>.py` has it: the examples import each other
        sys.path.insert(0, str(ROOT / "examples"))
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # as an import has it (pydantic resolves a config's annotations there)
    spec.loader.exec_module(module)
    return module


def test_memory_in_a_torchrl_sac_loop():
    out = _example("memory_in_a_torchrl_sac_loop").main(frames=2000, p_local=0.5)
    assert out["local_batches"] > 0 and out["local"] > 0
    assert abs(out["local_batches"] / max(out["batches_once_ready"], 1) - 0.5) < 0.15  # Bernoulli(p) per batch


def test_transfer_hook_in_a_torchrl_trainer():
    out = _example("transfer_hook_in_a_torchrl_trainer").main()
    (fired,) = out["fired"]  # past f = gap / 2: one transfer, the better one's weights into the other
    assert fired.score_gap > out["gap"] / 2 and out["after"]["a"] == out["after"]["b"]
    assert out["none"] == []  # below f = 2 gap: nothing moves


def test_cspc_from_python(tmp_path):
    import json

    result = _example("cspc_from_python").main(steps=1500, root=tmp_path)
    assert set(result.curves) == {"sac", "ppo", "cem"} and result.run_dir.parent == tmp_path
    assert result.summed_steps >= 1500 and result.summary["transfers"] == len(result.transfers)
    on_disk = [json.loads(line) for line in (result.run_dir / "events.jsonl").read_text().splitlines()]
    assert on_disk == result.events


def test_agent_from_outside():
    import chdrl

    example = _example("agent_from_outside")
    result = example.main(steps=1200)
    assert result.summary["agent_steps"]["hill"] > 0 and "hill" in result.curves  # its turns, its scores
    assert [e for e in result.transfers if e["dst"] == "hill"]  # a transfer from SAC into it
    bad = example.recipe(1200)
    bad["agents"]["hill"]["sigmaa"] = 0.1
    with pytest.raises(chdrl.RecipeError, match=r"agents\.hill\.sigmaa"):  # its keys checked like a built-in's
        chdrl.validate_recipe(bad)


def test_resume_and_report(tmp_path, monkeypatch):
    # the report at 200 bootstrap resamples, not the shipped 2000, and without its PNGs (chdrl report --no-figures):
    # tests/test_report.py tests the statistics and the figures
    from helpers import reports_without_figures

    monkeypatch.setattr("chdrl.lab.report.stats.RESAMPLES", 200)
    reports_without_figures(monkeypatch)
    out = _example("resume_and_report").main(steps=1200, out=tmp_path)
    whole, resumed, written = out["whole"], out["resumed"], out["written"]
    assert resumed.summed_steps == whole.summed_steps and resumed.curves == whole.curves  # resumed exactly
    assert resumed.transfers == whole.transfers and resumed.transfers
    assert written["README.md"].is_file() and written["table1.md"].is_file()
    index = written["README.md"].read_text()
    assert whole.run_dir.name in index and resumed.run_dir.name in index
    assert not [name for name in written if name.endswith(".png")]  # (the tables alone, as asked)


@pytest.mark.parametrize(
    "name",
    [
        "memory_in_a_torchrl_sac_loop",
        "transfer_hook_in_a_torchrl_trainer",
        "cspc_from_python",
        "agent_from_outside",
        "resume_and_report",
    ],
)
def test_each_example_says_what_it_shows(name):
    doc = _example(name).__doc__
    assert doc and "python examples/" in doc and "asserts" in doc
