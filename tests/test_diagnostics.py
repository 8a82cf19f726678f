"""Diagnostics (``diagnostics: true``): a tiny CSPC run writes each of them, the probe batch is fixed by the seed,
and switching them off changes nothing the run computes."""

from pathlib import Path

import pytest
import torch
from helpers import FEWER_UPDATES, ROOT
from helpers import run_recipe as _run
from helpers import tiny_coop_recipe as _tiny

from chdrl.coop.diagnostics import probe_states


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for flag in ("true", "false"):
        recipe = _tiny(
            ROOT / "recipes/cspc_hopper.yaml",
            ["coop.gap=0", f"diagnostics={flag}", FEWER_UPDATES],
            steps=1200,
            warmup=400,
            T=200,
        )  # warm-up 0-400, iteration 1 400-1000, iteration 2 cut at the budget
        out[flag] = _run(tmp_path_factory.mktemp(flag), recipe)
    return out


def _rows(run: Path, key: str) -> list[tuple[int, float]]:
    return [
        (int(s), float(v))
        for s, v in (line.split(",") for line in (run / "scalars" / f"{key}.csv").read_text().split())
    ]


def test_a_cspc_run_writes_every_diagnostic(runs):
    _, events, run = runs["true"]
    for agent in ("sac", "ppo", "cem"):
        lengths = _rows(run, f"{agent}/train_length")
        assert lengths and all(0 < n <= 200 for _, n in lengths)
    scored = {s for s, _ in _rows(run, "sac/eval_score")}
    for key in ("memory/local_mean_return", "sac/probe_v", "sac/probe_q", "memory/local_batch_share"):
        rows = _rows(run, key)
        assert rows and {s for s, _ in rows} <= scored, key
    shares = {a: dict(_rows(run, f"memory/local_share_{a}")) for a in ("sac", "ppo", "cem")}
    last = max(shares["sac"])
    assert sum(shares[a][last] for a in shares) == pytest.approx(1.0)
    assert all(0.0 <= v <= 1.0 for _, v in _rows(run, "memory/local_batch_share"))
    # every arrow at every decision (the warm-up's end and iteration 1), fired or not; f = 0 here
    for src, dst in (("sac", "ppo"), ("sac", "cem"), ("ppo", "cem")):
        gaps, fired = _rows(run, f"coop/gap_{src}_{dst}"), _rows(run, f"coop/fired_{src}_{dst}")
        assert [s for s, _ in gaps] == [400, 1000] == [s for s, _ in fired]
        for (step, gap), (_, f) in zip(gaps, fired):
            assert f == float(gap > 0)
            assert f == float(any(e["summed_step"] == step and e["src"] == src and e["dst"] == dst for e in events))


def test_local_shares_track_the_memorys_fifo():
    """The episode-level FIFO bookkeeping holds exactly the local memory's capacity once it is full."""
    from chdrl.coop.diagnostics import Diagnostics

    class _Log:
        def scalar(self, *a):
            pass

    d = Diagnostics(pool=None, memory=None, run_log=_Log(), probe=None, local_capacity=500)
    for i, (agent, n) in enumerate([("sac", 200), ("ppo", 200), ("cem", 200), ("sac", 50)]):
        d.on_episode(agent, n, float(i), True, 0)
    assert d.local_len == 500 and [e[:2] for e in d.local] == [["sac", 50], ["ppo", 200], ["cem", 200], ["sac", 50]]


def test_the_probe_batch_is_fixed_by_the_seed():
    a, b, c = (
        probe_states("Pendulum-v1", 0, n=64),
        probe_states("Pendulum-v1", 0, n=64),
        probe_states("Pendulum-v1", 1, n=64),
    )
    assert a.shape == (64, 3) and torch.equal(a, b) and not torch.equal(a, c)
    before = torch.get_rng_state()
    probe_states("Pendulum-v1", 0, n=8)
    assert torch.equal(before, torch.get_rng_state())  # the run's torch stream is untouched


def test_diagnostics_change_nothing_the_run_computes(runs):
    on, _, run_on = runs["true"]
    off, _, run_off = runs["false"]
    assert on["curves"] == off["curves"] and on["transfers"] == off["transfers"]
    assert not (run_off / "scalars/sac/probe_q.csv").exists()
