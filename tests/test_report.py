"""``chdrl report`` on fixture run directories: table values computed here by hand, PNGs are images."""

import csv
import json
import statistics
import subprocess
import sys

import pytest
import yaml

from chdrl.report import ReportError, make_report

SAC = {0: [(0, 10.0), (100, 50.0), (200, 40.0)], 1: [(0, 5.0), (100, 30.0), (200, 70.0)],
       2: [(0, 0.0), (100, 20.0), (200, 20.0)]}
CSPC = {0: {"sac": [(0, 1.0), (120, 80.0), (240, 60.0)], "ppo": [(0, 2.0), (120, 10.0), (240, 90.0)],
            "cem": [(0, 3.0), (120, 30.0), (240, 50.0)]},
        1: {"sac": [(0, 1.0), (120, 40.0), (240, 100.0)], "ppo": [(0, 2.0), (120, 20.0), (240, 30.0)],
            "cem": [(0, 3.0), (120, 110.0), (240, 95.0)]}}


def _write_run(root, name, method, seed, curves, events=()):
    run = root / name
    (run / "scalars").mkdir(parents=True)
    (run / "recipe.yaml").write_text(yaml.safe_dump({"name": name, "method": method, "env": "Hopper-v5", "seed": seed}))
    for agent, rows in curves.items():
        (run / "scalars" / agent).mkdir()
        (run / "scalars" / agent / "eval_score.csv").write_text("".join(f"{s},{v}\n" for s, v in rows))
    (run / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    return run


@pytest.fixture
def runs(tmp_path):
    root = tmp_path / "runs"
    for seed, curve in SAC.items():
        _write_run(root, f"sac_{seed}", "SAC", seed, {"sac": curve})
    event = {"summed_step": 120, "iteration": 1, "src": "sac", "dst": "ppo", "member": None}
    for seed, curves in CSPC.items():
        _write_run(root, f"cspc_{seed}", "CSPC", seed, curves, [event])
    return root


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_tables_match_hand_computation(runs, tmp_path):
    out = tmp_path / "report"
    make_report([runs], out)
    t1 = {r["method"]: r for r in _csv(out / "table1.csv")}
    sac_max = [50.0, 70.0, 20.0]
    assert float(t1["SAC"]["mean"]) == pytest.approx(statistics.mean(sac_max))
    assert float(t1["SAC"]["std"]) == pytest.approx(statistics.stdev(sac_max))
    # CSPC: best agent's latest score at each step -> seed 0: max(80, 10, 30)=80, max(60, 90, 50)=90 -> 90
    cspc_max = [90.0, 110.0]
    assert float(t1["CSPC"]["mean"]) == pytest.approx(100.0) and float(t1["CSPC"]["std"]) == pytest.approx(
        statistics.stdev(cspc_max))
    t2 = _csv(out / "table2.csv")
    assert [(r["seed"], r["elite_agent"]) for r in t2] == [("0", "ppo"), ("1", "sac")]  # best final score
    iqm = {r["method"]: r for r in _csv(out / "iqm.csv")}
    assert float(iqm["SAC"]["iqm"]) == pytest.approx(statistics.mean(sac_max))  # 3 seeds: nothing trimmed
    assert float(iqm["SAC"]["ci_low"]) <= float(iqm["SAC"]["iqm"]) <= float(iqm["SAC"]["ci_high"])
    assert "SAC | 46.7 ± 25.2 (n=3)" in (out / "table1.md").read_text()


def test_pngs_are_images(runs, tmp_path):
    written = make_report([runs], tmp_path / "r")
    pngs = [p for n, p in written.items() if n.endswith(".png")]
    assert {p.name for p in pngs} == {"curves_Hopper-v5.png", "agents_cspc_0.png"}
    for p in pngs:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_run_without_scalars_is_a_one_line_error(tmp_path):
    run = tmp_path / "empty_run"
    run.mkdir()
    (run / "recipe.yaml").write_text("name: x\nenv: Hopper-v5\n")
    with pytest.raises(ReportError, match="eval_score.csv"):
        make_report([run], tmp_path / "out")
    out = subprocess.run([sys.executable, "-m", "chdrl.cli", "report", str(run), "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "empty_run" in out.stderr and "Traceback" not in out.stderr
    assert out.stderr.strip().count("\n") == 0
