"""``chdrl report`` on fixture run directories: table values computed here by hand, the equal-budget rule,
CSPC against the best single agent, rliable's IQM, PNGs are images, a cooperative run's diagnostics figure."""

import csv
import json
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from chdrl.cli import main
from chdrl.lab.report import ReportError, make_report

SAC = {
    0: [(0, 10.0), (100, 50.0), (200, 40.0)],
    1: [(0, 5.0), (100, 30.0), (200, 70.0)],
    2: [(0, 0.0), (100, 20.0), (200, 20.0)],
}
CSPC = {
    0: {
        "sac": [(0, 1.0), (120, 80.0), (240, 60.0)],
        "ppo": [(0, 2.0), (120, 10.0), (240, 90.0)],
        "cem": [(0, 3.0), (120, 30.0), (240, 50.0)],
    },
    1: {
        "sac": [(0, 1.0), (120, 40.0), (240, 100.0)],
        "ppo": [(0, 2.0), (120, 20.0), (240, 30.0)],
        "cem": [(0, 3.0), (120, 110.0), (240, 95.0)],
    },
}


def _write_run(root, name, method, seed, curves, events=(), env="Hopper-v5", finished=True, total_steps=None):
    run = root / name
    (run / "scalars").mkdir(parents=True)
    recipe = {"name": name, "method": method, "env": env, "seed": seed}
    if total_steps is not None:
        recipe["total_steps"] = total_steps
    (run / "recipe.yaml").write_text(yaml.safe_dump(recipe))
    for agent, rows in curves.items():
        (run / "scalars" / agent).mkdir()
        (run / "scalars" / agent / "eval_score.csv").write_text("".join(f"{s},{v}\n" for s, v in rows))
    (run / "events.jsonl").write_text("".join(json.dumps(e) + "\n" for e in events))
    if finished:
        _summary(run, curves)
    return run


def _summary(run, curves=None, **extra):
    """A summary.json as a run writes it (the keys the report checks), from the run's curves, with ``extra``."""
    path = run / "summary.json"
    old = json.loads(path.read_text()) if path.is_file() else {}
    if curves is None:
        curves = old["curves"]
    recipe = yaml.safe_load((run / "recipe.yaml").read_text())
    final = {a: rows[-1][1] for a, rows in curves.items()}
    elite = max(final, key=final.get)
    summary = {
        "method": recipe["method"],
        "env": recipe["env"],
        "seed": recipe["seed"],
        "summed_steps": max(s for rows in curves.values() for s, _ in rows),
        "final_score": final[elite],
        "best_score": max(v for rows in curves.values() for _, v in rows),
        "elite_agent": elite,
        "curves": {a: [list(r) for r in rows] for a, rows in curves.items()},
    }
    path.write_text(json.dumps({**summary, **extra}))


@pytest.fixture
def fewer_resamples(monkeypatch):
    """For the tests of a report's structure (tables, rules, figures), not of its statistics: 200 bootstrap
    resamples instead of the shipped 2000 (suite time: a report bootstraps every IQM, comparison and profile).
    The tests that compare a bootstrap interval with rliable's own or with a hand computation (IQM from rliable,
    hand computation) keep 2000; the comparison's asserts hold at any count (its bounds, Welch's interval and the
    probability of improvement do not depend on the resamples)."""
    monkeypatch.setattr("chdrl.lab.report.stats.RESAMPLES", 200)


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
    make_report([runs], out, figures=False)
    t1 = {r["method"]: r for r in _csv(out / "table1.csv")}
    sac_max = [50.0, 70.0, 20.0]
    assert float(t1["SAC"]["mean"]) == pytest.approx(statistics.mean(sac_max))
    assert float(t1["SAC"]["std"]) == pytest.approx(statistics.stdev(sac_max))
    # SAC ran 200 summed steps, CSPC 240: both at 200. CSPC's pool curve (the best agent's latest score at each
    # step) up to 200: seed 0 max(80, 10, 30) = 80, seed 1 max(40, 20, 110) = 110; its 240 scores are not looked at
    cspc_max = [80.0, 110.0]
    assert t1["CSPC"]["budget"] == t1["SAC"]["budget"] == "200"
    assert float(t1["CSPC"]["mean"]) == pytest.approx(95.0) and float(t1["CSPC"]["std"]) == pytest.approx(
        statistics.stdev(cspc_max)
    )
    t2 = _csv(out / "table2.csv")
    assert [(r["seed"], r["elite_agent"]) for r in t2] == [("0", "ppo"), ("1", "sac")]  # best final score
    iqm = {r["method"]: r for r in _csv(out / "iqm.csv") if r["env"] == "Hopper-v5"}
    assert float(iqm["SAC"]["iqm"]) == pytest.approx(statistics.mean(sac_max))  # 3 seeds: nothing trimmed
    assert float(iqm["SAC"]["ci_low"]) <= float(iqm["SAC"]["iqm"]) <= float(iqm["SAC"]["ci_high"])
    table = (out / "table1.md").read_text()
    assert "| method | Hopper-v5 at 200 steps |" in table and "SAC | 46.7 ± 25.2 (n=3)" in table


def test_table2_is_set_beside_the_papers(runs, tmp_path, fewer_resamples):
    """Each seed's elite agent beside the paper's Table 2 (Hopper: CEM, CEM, CEM, SAC, CEM), seeds without a run
    here marked, and each column's count of elites; an env the paper does not have gets no such table."""
    out = tmp_path / "report"
    make_report([runs], out, figures=False)
    table = (out / "table2.md").read_text()
    assert "| env | seed | paper's CSPC | CSPC |" in table
    assert "| Hopper-v5 | 0 | CEM | PPO |" in table and "| Hopper-v5 | 1 | CEM | SAC |" in table
    assert "| Hopper-v5 | 3 | SAC | - |" in table and "| Hopper-v5 | 4 | CEM | - |" in table
    assert "| Hopper-v5 | elites | CEM 4/5, SAC 1/5 | PPO 1/2, SAC 1/2 |" in table
    assert "| Hopper-v5 | 3 | SAC | - |" in (out / "README.md").read_text()
    other = tmp_path / "other"
    for seed, curves in CSPC.items():
        _write_run(other, f"cspc_{seed}", "CSPC", seed, curves, env="Pendulum-v1")
    make_report([other], tmp_path / "report_other", figures=False)
    assert "paper's CSPC" not in (tmp_path / "report_other" / "table2.md").read_text()


def test_table1_is_set_beside_the_papers_only_at_the_papers_budget(tmp_path, fewer_resamples):
    """Walker2d at 1e6 summed steps, the paper's budget: each cell beside the paper's figure for its method
    (CSPC-ref, here its first version, beside the paper's CSPC, 5317 ± 256; SAC beside 4222 ± 290), and a method
    the paper has no column for (TD3) left out. Swimmer at 1e6 (the paper ran it to 4e6) and Walker2d at 3e5 are
    set beside nothing."""
    root = tmp_path / "runs"
    for seed, value in enumerate([4000.0, 5000.0, 6000.0]):
        for method, delta in (("CSPC-ref", 0.0), ("SAC", -1000.0), ("TD3", -2000.0)):
            curve = {"sac": [(0, 0.0), (1_000_000, value + delta)]}
            _write_run(root, f"{method}_{seed}", method, seed, curve, env="Walker2d-v5", total_steps=1_000_000)
        curve = {"sac": [(0, 0.0), (1_000_000, value / 100)]}
        _write_run(root, f"swim_{seed}", "SAC", seed, curve, env="Swimmer-v5", total_steps=1_000_000)
    make_report([root], tmp_path / "report", figures=False)
    table = (tmp_path / "report" / "table1.md").read_text()
    assert "Beside the paper's Table 1" in table and "not a target" in table
    assert "| Walker2d-v5 | 1e6 | CSPC-ref v1 | 5000.0 ± 1000.0 (n=3) | CSPC 5317 ± 256 (n=5, Walker2d-v2) |" in table
    assert "| Walker2d-v5 | 1e6 | SAC | 4000.0 ± 1000.0 (n=3) | SAC 4222 ± 290 (n=5, Walker2d-v2) |" in table
    assert "| Walker2d-v5 | 1e6 | TD3 |" not in table and "| Swimmer-v5 | 1e6 |" not in table
    assert "CSPC 5317 ± 256" in (tmp_path / "report" / "README.md").read_text()
    short = tmp_path / "short"
    for seed, value in enumerate([400.0, 500.0, 600.0]):
        curve = {"sac": [(0, 0.0), (300_000, value)]}
        _write_run(short, f"sac_{seed}", "SAC", seed, curve, env="Walker2d-v5", total_steps=300_000)
    make_report([short], tmp_path / "report_short", figures=False)
    assert "paper's Table 1" not in (tmp_path / "report_short" / "table1.md").read_text()


def test_own_budget_when_all_runs_reach_it(runs, tmp_path):
    """CSPC alone: its own 240 steps, so the pool curve's 240 scores count: max(60, 90, 50) = 90, 110."""
    for seed in SAC:
        shutil.rmtree(runs / f"sac_{seed}")
    make_report([runs], tmp_path / "r", figures=False)
    (row,) = _csv(tmp_path / "r" / "table1.csv")
    assert row["budget"] == "240" and float(row["mean"]) == pytest.approx(100.0)


def test_unequal_budgets_compared_at_the_common_one(tmp_path, fewer_resamples):
    """An early Hopper case: SAC stopped at 1e5, CSPC ran to 2e5 and peaked after 1e5."""
    root = tmp_path / "runs"
    _write_run(root, "sac", "SAC", 0, {"sac": [(0, 0.0), (50_000, 500.0), (100_000, 1129.0)]})
    _write_run(
        root,
        "cspc",
        "CSPC",
        0,
        {
            "sac": [(0, 0.0), (60_000, 900.0), (110_000, 2000.0), (200_000, 3075.0)],
            "ppo": [(0, 0.0), (60_000, 700.0), (110_000, 1500.0), (200_000, 2324.0)],
        },
    )
    _write_run(root, "sac_stopped", "SAC", 1, {"sac": [(0, 0.0), (30_000, 50.0)]}, finished=False)
    out = tmp_path / "report"
    make_report([root], out, figures=False)
    t1 = {r["method"]: r for r in _csv(out / "table1.csv")}
    assert t1["SAC"]["budget"] == t1["CSPC"]["budget"] == "100000"
    assert float(t1["CSPC"]["mean"]) == pytest.approx(900.0)  # its best evaluation by 1e5, not 3075 at 2e5
    assert float(t1["SAC"]["mean"]) == pytest.approx(1129.0) and t1["SAC"]["seeds"] == "1"  # unfinished: left out
    iqm = {r["method"]: r for r in _csv(out / "iqm.csv")}
    assert float(iqm["CSPC"]["iqm"]) == pytest.approx(900.0) and iqm["CSPC"]["budget"] == "100000"
    readme = (out / "README.md").read_text()
    assert "| method | Hopper-v5 at 1e5 steps |" in readme
    assert "2e5 summed steps; scored up to 1e5" in readme
    assert "Left out, unfinished" in readme and "sac_stopped" in readme
    make_report(
        [root], tmp_path / "all", include_unfinished=True, figures=False
    )  # the stopped run at its last evaluation, 3e4
    t1 = {r["method"]: r for r in _csv(tmp_path / "all" / "table1.csv")}
    assert t1["CSPC"]["budget"] == "30000" and float(t1["CSPC"]["mean"]) == pytest.approx(0.0)


def _figures_runs(root, env, cspc, singles, cooperative=None):
    """Runs whose max average return is exactly the given figure (one evaluation after the initial one);
    ``cooperative``: other cooperative methods (ablations), two agents each, like CSPC's runs."""
    for method, values in {"CSPC": cspc, **(cooperative or {})}.items():
        for seed, value in enumerate(values):
            _write_run(
                root,
                f"{method}_{env}_{seed}",
                method,
                seed,
                {"sac": [(0, 0.0), (100, value)], "ppo": [(0, 0.0), (100, value - 5.0)]},
                env=env,
            )
    for method, values in singles.items():
        for seed, value in enumerate(values):
            _write_run(
                root, f"{method}_{env}_{seed}", method, seed, {method.lower(): [(0, 0.0), (100, value)]}, env=env
            )


def test_comparison_table_sign_ci_and_probability_of_improvement(tmp_path, fewer_resamples):
    root = tmp_path / "runs"
    _figures_runs(root, "Hopper-v5", [100.0, 110.0, 120.0], {"SAC": [50.0, 60.0, 70.0], "PPO": [80.0, 90.0, 100.0]})
    _figures_runs(root, "Swimmer-v5", [10.0, 20.0, 30.0], {"SAC": [40.0, 45.0, 50.0], "CEM": [300.0, 310.0, 320.0]})
    _figures_runs(root, "Walker2d-v5", [100.0, 110.0, 120.0], {"SAC": [90.0, 110.0, 130.0]})  # same mean, wider
    out = tmp_path / "report"
    make_report([root], out, figures=False)
    rows = {r["env"]: r for r in _csv(out / "comparison.csv") if r["metric"] == "max"}
    hop, swim, walk = rows["Hopper-v5"], rows["Swimmer-v5"], rows["Walker2d-v5"]
    # the verdict is both intervals': all of both above 0, all below, else level. Hopper: the bootstrap over 3
    # seeds excludes 0, Welch's t (diff 20, se 8.16, 4 df: +-22.7) does not, so no lead is claimed
    assert (hop["verdict"], swim["verdict"], walk["verdict"]) == ("level", "behind", "level")
    assert float(hop["welch_low"]) == pytest.approx(20 - 2.7764451 * (200 / 3) ** 0.5, abs=1e-4)
    assert float(hop["welch_low"]) < 0.0 < float(hop["diff_low"])
    assert float(walk["diff_low"]) < 0.0 < float(walk["diff_high"]) and float(walk["diff"]) == pytest.approx(0.0)
    assert hop["method"] == "CSPC" and hop["best_single"] == "PPO"  # best single by mean: PPO 90 > SAC 60
    assert float(hop["diff"]) == pytest.approx(20.0)
    # resampled means lie in [100, 120] and [80, 100]: the CI of the difference in [0, 40], around +20
    assert 0.0 <= float(hop["diff_low"]) < 20.0 < float(hop["diff_high"]) <= 40.0
    # P(X > Y), ties count 1/2: 100 beats 80, 90, ties 100; 110 and 120 beat all three -> 8.5 / 9
    assert float(hop["p_improve"]) == pytest.approx(8.5 / 9)
    assert swim["best_single"] == "CEM" and float(swim["diff"]) == pytest.approx(-290.0)  # CSPC behind
    assert float(swim["diff_high"]) < 0.0 and float(swim["p_improve"]) == 0.0
    md = (out / "comparison.md").read_text()
    assert "| max average return | Hopper-v5 | 100 | CSPC 110.0 (n=3) | PPO 90.0 (n=3) | +20.0 [" in md
    assert "[-2.7, +42.7] |" in md  # Welch's interval beside the bootstrap's
    assert "| max average return | Swimmer-v5 | 100 | CSPC 20.0 (n=3) | CEM 310.0 (n=3) | -290.0 [" in md
    readme = (out / "README.md").read_text()
    assert "Cooperative (CSPC) minus the best single-agent method" in readme
    assert (
        "- **Swimmer-v5**, max average return: CSPC is behind the best single agent (CEM) at 100 summed steps: "
        "-290.0 (95% CIs: bootstrap ["
    ) in readme
    assert (
        "- **Walker2d-v5**, max average return: CSPC is level, within its CIs, with the best single agent (SAC)"
        in readme
    )
    assert not (out / "ablations.csv").exists() and "minus each ablation" not in readme  # none in this report


def test_ablation_table_is_cspc_minus_each_other_cooperative_method(tmp_path, fewer_resamples):
    root = tmp_path / "runs"
    _figures_runs(
        root,
        "Walker2d-v5",
        [100.0, 110.0, 120.0],
        {"SAC": [90.0, 95.0, 100.0]},
        cooperative={"CSPC-LM": [50.0, 60.0, 70.0], "3SAC": [90.0, 110.0, 130.0]},
    )
    out = tmp_path / "report"
    make_report([root], out, figures=False)
    rows = {r["ablation"]: r for r in _csv(out / "ablations.csv") if r["metric"] == "max"}
    assert set(rows) == {"CSPC-LM", "3SAC"}  # single agents are not ablations
    lm, sac3 = rows["CSPC-LM"], rows["3SAC"]
    assert lm["method"] == sac3["method"] == "CSPC"
    assert float(lm["diff"]) == pytest.approx(50.0) and float(lm["diff_low"]) > 0.0 and lm["verdict"] == "ahead"
    assert float(lm["p_improve"]) == pytest.approx(1.0)  # every CSPC seed beats every CSPC-LM seed
    assert float(sac3["diff"]) == pytest.approx(0.0) and sac3["verdict"] == "level"
    readme = (out / "README.md").read_text()
    assert "CSPC minus each ablation or variant" in readme
    assert "| max average return | Walker2d-v5 | 100 | CSPC 110.0 (n=3) | CSPC-LM 60.0 (n=3) | +50.0 [" in readme
    # the cooperative ablations are still compared with the best single agent too
    assert {r["method"] for r in _csv(out / "comparison.csv")} == {"CSPC", "CSPC-LM", "3SAC"}


def test_under_three_seeds_on_a_side_gets_no_ci_and_no_verdict(tmp_path, fewer_resamples):
    # a bootstrap over one seed is a point: +265 "[+265, +265]" would read as a sure lead
    root = tmp_path / "runs"
    _figures_runs(root, "Hopper-v5", [110.0], {"SAC": [50.0, 60.0, 70.0]}, cooperative={"3SAC": [90.0]})
    out = tmp_path / "report"
    make_report([root], out, figures=False)
    cmp = {r["method"]: r for r in _csv(out / "comparison.csv") if r["metric"] == "max"}
    abl = [r for r in _csv(out / "ablations.csv") if r["metric"] == "max"]
    assert cmp["CSPC"]["verdict"] == cmp["3SAC"]["verdict"] == abl[0]["verdict"] == "too few seeds"
    assert float(cmp["CSPC"]["diff"]) == pytest.approx(50.0)  # the difference itself is still given
    readme = (out / "README.md").read_text()
    assert "| CSPC 110.0 (n=1) | 3SAC 90.0 (n=1) | +20.0 (no CI: too few seeds) | 1.00 | too few seeds |" in readme
    assert (
        "- **Hopper-v5**, max average return: CSPC is not compared (too few seeds on a side: under 3) with the "
        "best single agent (SAC) at 100 summed steps: +50.0 (n = 1 and 3 seeds)."
    ) in readme
    assert "[+20.0, +20.0]" not in readme and "[+50.0, +50.0]" not in readme
    assert "| CSPC | 110.0 (n=1) |" in readme and "| SAC | 60.0 ± 10.0 (n=3) |" in readme  # no std of one seed
    assert "| CSPC | Hopper-v5 | 100 | 1 | 110.0 | no CI: one seed |" in readme


def test_iqm_comes_from_rliable(tmp_path):
    from rliable import library as rly
    from rliable import metrics

    root = tmp_path / "runs"
    values = [1.0, 2.0, 3.0, 4.0, 100.0]
    for seed, value in enumerate(values):
        _write_run(root, f"sac_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, value)]})
        _write_run(root, f"sacw_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, 2 * value)]}, env="Walker2d-v5")
    make_report([root], tmp_path / "r", figures=False)
    rows = {r["env"]: r for r in _csv(tmp_path / "r" / "iqm.csv")}
    assert float(rows["Hopper-v5"]["iqm"]) == pytest.approx(3.0)  # 25% trimmed from each end: mean(2, 3, 4)
    np.random.seed(0)  # what chdrl.lab.report.stats does around rliable's bootstrap
    point, ci = rly.get_interval_estimates(
        {"x": np.array(values).reshape(-1, 1)}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=2000
    )
    assert float(rows["Hopper-v5"]["ci_low"]) == pytest.approx(ci["x"][0, 0])
    assert float(rows["Hopper-v5"]["ci_high"]) == pytest.approx(ci["x"][1, 0])
    # over both envs, normalised by the fixed references (0 = a random policy's held-out return, 1 = the
    # paper's SAC score; chdrl/lab/report/references.json)
    from chdrl.lab.report.tables import references

    refs = references()
    norm = [
        (np.array(values) * k - refs[env]["random"]) / (refs[env]["paper_sac"] - refs[env]["random"])
        for env, k in (("Hopper-v5", 1), ("Walker2d-v5", 2))
    ]
    overall = rows["all envs (normalised)"]
    assert float(overall["iqm"]) == pytest.approx(metrics.aggregate_iqm(np.stack(norm, axis=1)))
    assert float(overall["ci_low"]) <= float(overall["iqm"]) <= float(overall["ci_high"])


def test_an_env_with_under_half_a_methods_seeds_is_left_out_of_its_row_over_envs(tmp_path, fewer_resamples):
    """One CSPC seed on Walker2d beside three on Hopper would cut CSPC's over-env IQM to one seed: Walker2d is
    left out of that row, which says so; SAC, with three seeds on each, keeps both envs."""
    root = tmp_path / "runs"
    for seed in (0, 1, 2):
        _write_run(root, f"sac_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, 100.0 + seed)]})
        _write_run(root, f"sacw_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, 50.0 + seed)]}, env="Walker2d-v5")
        _write_run(root, f"cspc_{seed}", "CSPC", seed, {"sac": [(0, 0.0), (100, 200.0 + seed)]})
    _write_run(root, "cspcw_0", "CSPC", 0, {"sac": [(0, 0.0), (100, 60.0)]}, env="Walker2d-v5")
    make_report([root], tmp_path / "r", figures=False)
    rows = {(r["method"], r["env"]): r for r in _csv(tmp_path / "r" / "iqm.csv")}
    assert ("CSPC", "all envs (normalised)") not in rows  # it would be over Hopper alone: no row over envs
    sac = rows[("SAC", "all envs (normalised)")]
    assert sac["seeds"] == "3" and sac["left_out"] == ""
    _write_run(root, "cspcw_1", "CSPC", 1, {"sac": [(0, 0.0), (100, 61.0)]}, env="Walker2d-v5")
    _write_run(root, "cspca_0", "CSPC", 0, {"sac": [(0, 0.0), (100, 900.0)]}, env="Ant-v5")
    make_report([root], tmp_path / "r2", figures=False)
    rows = {(r["method"], r["env"]): r for r in _csv(tmp_path / "r2" / "iqm.csv")}
    cspc = rows[("CSPC", "all envs (normalised)")]
    assert cspc["seeds"] == "2" and cspc["left_out"] == "Ant-v5 (1 seed)"
    assert "CSPC's row over envs leaves out Ant-v5 (1 seed)" in (tmp_path / "r2" / "iqm.md").read_text()


def test_the_report_names_the_fixed_references_of_its_envs_only(tmp_path, fewer_resamples):
    """Beside the figures, the two policies that learn nothing (random, still) on each env of the report, as
    references.json holds them; an env without references adds nothing."""
    from chdrl.lab.report.tables import references

    root = tmp_path / "runs"
    for seed in (0, 1):
        _write_run(root, f"sac_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, 10.0 + seed)]}, env="Ant-v5")
        _write_run(root, f"sacp_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, 5.0 + seed)]}, env="Pendulum-v1")
    make_report([root], tmp_path / "r", figures=False)
    readme = (tmp_path / "r" / "README.md").read_text()
    ant = references()["Ant-v5"]
    assert f"Ant-v5 random {ant['random']:.1f}, still {ant['still']:.1f}." in readme
    assert "Pendulum-v1 random" not in readme


def test_probability_of_improvement_equals_rliables():
    """Our pair count is rliable's Mann-Whitney probability to the last bit: on continuous scores, on scores
    with ties (rounded to a coarse grid), with equal samples (rliable's 0.5 case), over several tasks, and
    with different run counts for x and y (the bootstrap's resamples repeat seeds, so ties are the rule)."""
    from rliable import metrics

    from chdrl.lab.report.stats import probability_of_improvement

    rng = np.random.default_rng(0)
    cases = []
    for n_x, n_y, tasks in [(3, 3, 1), (5, 3, 1), (3, 10, 2), (4, 4, 3)]:
        x, y = rng.normal(size=(n_x, tasks)), rng.normal(0.3, size=(n_y, tasks))
        cases += [(x, y), (np.round(x), np.round(y)), (x, x.copy()), (np.round(x[:, :1]) * 0, y[:, :1] * 0)]
    for x, y in cases:
        assert probability_of_improvement(x, y) == metrics.probability_of_improvement(x, y)


def test_a_namespaced_env_gets_its_curves_in_the_report_folder(tmp_path, fewer_resamples):
    """An env id with a namespace (``chdrl/AntPaper-v5``) names its curves file with ``_`` for ``/``, in the
    report's own folder, not a sub-folder that does not exist."""
    root = tmp_path / "runs"
    for seed in (0, 1):
        _write_run(root, f"sac_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, 10.0 + seed)]}, env="chdrl/AntPaper-v5")
    written = make_report([root], tmp_path / "r")
    assert (tmp_path / "r" / "curves_chdrl_AntPaper-v5.png").is_file()
    assert "![curves_chdrl_AntPaper-v5](curves_chdrl_AntPaper-v5.png)" in written["README.md"].read_text()


def test_pngs_are_images(runs, tmp_path, fewer_resamples):
    written = make_report([runs], tmp_path / "r")
    pngs = [p for n, p in written.items() if n.endswith(".png")]
    assert {p.name for p in pngs} == {
        "curves_Hopper-v5.png",
        "agents_cspc_0.png",
        "agents_cspc_1.png",
        "performance_profile.png",
    }
    for p in pngs:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    # --no-figures: every table file the same, byte for byte, no PNG; the README says so instead of linking them
    assert main(["report", str(runs), "--out", str(tmp_path / "tables"), "--no-figures"]) == 0
    tables = sorted(p.name for p in (tmp_path / "tables").iterdir())
    assert tables == sorted(n for n in written if not n.endswith(".png"))
    for name in tables:
        if name != "README.md":
            assert (tmp_path / "tables" / name).read_bytes() == written[name].read_bytes(), name

    def body(path):  # the README less its command line, its figure links, the no-figures note, blank lines
        lines = path.read_text().splitlines()
        return [x for x in lines if x and not x.startswith(("Made by", "![", "Figures not drawn"))]

    assert body(tmp_path / "tables" / "README.md") == body(written["README.md"])
    readme = (tmp_path / "tables" / "README.md").read_text()
    assert "Figures not drawn (`--no-figures`)" in readme and ".png" not in readme


def test_agents_plot_marks_each_transfer(runs, tmp_path, monkeypatch):
    import matplotlib.axes

    from chdrl.lab.report.plots import plot_agents
    from chdrl.lab.report.runs import load_run

    lines = []
    real = matplotlib.axes.Axes.axvline
    monkeypatch.setattr(matplotlib.axes.Axes, "axvline", lambda ax, x, **kw: lines.append(x) or real(ax, x, **kw))
    plot_agents(load_run(runs / "cspc_0"), tmp_path)
    assert lines == [120]  # events.jsonl's one transfer, at its summed step


def test_plots_stop_at_each_runs_budget(tmp_path, monkeypatch):
    """A scoring or a transfer past a run's budget (its last turn ran over) is plotted nowhere: not in the agents'
    curves, the transfer marks, nor the methods' mean curve."""
    import matplotlib.axes

    from chdrl.lab.report.plots import mean_ci_band, plot_agents, seed_curves
    from chdrl.lab.report.runs import load_run

    curves = {"sac": [(0, 1.0), (100, 5.0), (200, 6.0), (240, 90.0)], "ppo": [(0, 2.0), (100, 3.0), (240, 80.0)]}
    events = [{"kind": "transfer", "summed_step": s, "src": "sac", "dst": "ppo"} for s in (150, 230)]
    run = load_run(_write_run(tmp_path / "runs", "cspc_0", "CSPC", 0, curves, events, total_steps=200))
    xs, marks = [], []
    real_plot, real_vline = matplotlib.axes.Axes.plot, matplotlib.axes.Axes.axvline
    monkeypatch.setattr(
        matplotlib.axes.Axes, "plot", lambda ax, x, *a, **kw: xs.extend(x) or real_plot(ax, x, *a, **kw)
    )
    monkeypatch.setattr(matplotlib.axes.Axes, "axvline", lambda ax, x, **kw: marks.append(x) or real_vline(ax, x, **kw))
    plot_agents(run, tmp_path)
    assert max(xs) == 200 and marks == [150]
    grid, values = seed_curves([run])
    mean, lo, hi = mean_ci_band(values)
    assert grid[-1] == 200 and mean.max() == 6.0  # the pool curve to 200: sac's 6.0 its best
    assert (lo == mean).all() and (hi == mean).all()  # one seed: no band


def test_the_curves_band_is_the_95_ci_of_the_mean_over_seeds():
    """Three seeds at 1, 2 and 6 everywhere: mean 3, sample std sqrt(7), half-width t(0.975, 2) sqrt(7 / 3) =
    6.572 (a band of +-std, 2.65, would read as a much tighter claim)."""
    from chdrl.lab.report.plots import mean_ci_band

    mean, lo, hi = mean_ci_band(np.array([[1.0, 1.0], [2.0, 2.0], [6.0, 6.0]]))
    assert mean.tolist() == [3.0, 3.0]
    assert np.allclose(hi - mean, 6.5723, atol=1e-4) and np.allclose(mean - lo, hi - mean)


def _write_scalars(run, rows: dict):
    for key, values in rows.items():
        (run / "scalars" / key).parent.mkdir(exist_ok=True)
        (run / "scalars" / f"{key}.csv").write_text("".join(f"{s},{v}\n" for s, v in values))


def test_diagnostics_figure_of_a_cooperative_run(runs, tmp_path, monkeypatch, fewer_resamples):
    """cspc_0 wrote the diagnostics (by hand here): one figure of six panels, linked in the README; cspc_1 wrote
    only what a run writes with ``diagnostics: false`` (eval scores, train returns, local fraction): no figure."""
    from matplotlib.figure import Figure

    run = runs / "cspc_0"
    recipe = yaml.safe_load((run / "recipe.yaml").read_text())
    (run / "recipe.yaml").write_text(yaml.safe_dump({**recipe, "coop": {"global_agent": "sac", "gap": 100}}))
    _write_scalars(
        run,
        {
            **{f"{a}/train_length": [(60, 20), (110, 35)] for a in CSPC[0]},
            "sac/train_return": [(60, 1.0), (110, 3.0), (200, 2.0)],
            "sac/probe_v": [(0, 0.0), (120, 5.0)],
            "sac/probe_q": [(0, 0.1), (120, 4.0)],
            "memory/local_mean_return": [(120, 40.0), (240, 70.0)],
            **{f"memory/local_share_{a}": [(120, 1 / 3), (240, 1 / 3)] for a in CSPC[0]},
            "memory/local_batch_share": [(240, 0.3)],
            "memory/local_fraction": [(120, 0.1), (240, 0.2)],
            "coop/gap_sac_ppo": [(0, -1.0), (120, 70.0), (240, 150.0)],
            "coop/fired_sac_ppo": [(0, 0.0), (120, 0.0), (240, 1.0)],
            "coop/gap_ppo_cem": [(0, 1.0), (120, -20.0)],
            "coop/fired_ppo_cem": [(0, 0.0), (120, 0.0)],
        },
    )
    _write_scalars(runs / "cspc_1", {"sac/train_return": [(60, 1.0)], "memory/local_fraction": [(120, 0.1)]})
    figures, real = {}, Figure.savefig

    def savefig(fig, path, **kw):  # each figure's panels: title -> [(label, x, y)] of its lines
        figures[Path(path).name] = {
            ax.get_title(): [
                (line.get_label(), list(line.get_xdata()), list(line.get_ydata())) for line in ax.get_lines()
            ]
            for ax in fig.axes
        }
        real(fig, path, **kw)

    monkeypatch.setattr(Figure, "savefig", savefig)
    written = make_report([runs], tmp_path / "r")
    assert "diagnostics_cspc_0.png" in written and "diagnostics_cspc_1.png" not in written
    assert written["diagnostics_cspc_0.png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "![diagnostics_cspc_0](diagnostics_cspc_0.png)" in (tmp_path / "r" / "README.md").read_text()
    panels = figures["diagnostics_cspc_0.png"]
    assert list(panels) == [
        "global agent sac",
        "episode lengths",
        "local memory",
        "local memory shares",
        "global agent sac on the probe states",
        "transfer decisions",
    ]
    r_m = dict((line, (x, y)) for line, x, y in panels["local memory"])["R_m = min of the scores"]
    assert r_m == ([0, 120, 240], [1.0, 10.0, 50.0])  # the lowest of the three agents' scores at each scoring
    transfers = {line: (x, y) for line, x, y in panels["transfer decisions"]}
    assert transfers["sac→ppo"] == ([0, 120, 240], [-1.0, 70.0, 150.0])
    assert transfers["transfer fired"] == ([240], [150.0]) and transfers["gap f = 100"][1] == [100.0, 100.0]


def test_run_without_scalars_is_a_one_line_error(tmp_path, fewer_resamples):
    run = tmp_path / "empty_run"
    run.mkdir()
    (run / "recipe.yaml").write_text("name: x\nenv: Hopper-v5\n")
    with pytest.raises(ReportError, match="eval_score.csv"):
        make_report([run], tmp_path / "out", figures=False)
    out = subprocess.run(
        [sys.executable, "-m", "chdrl.cli", "report", str(run), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "empty_run" in out.stderr and "Traceback" not in out.stderr
    assert out.stderr.strip().count("\n") == 0


def test_the_budget_is_a_cap_a_scoring_past_it_counts_in_no_figure(tmp_path, fewer_resamples):
    """CSPC's PPO rollouts and CEM generations are whole units, so a 3e5 run may end at 300239: its end-of-run
    scoring there is past its budget and counts in no figure (the max, the final return, held-out scores of a
    policy taken past it); its last scoring within 3e5 is what it reached."""
    root = tmp_path / "runs"
    _write_run(root, "sac", "SAC", 0, {"sac": [(0, 0.0), (300_000, 1000.0)]}, total_steps=300_000)
    _write_run(
        root,
        "cspc",
        "CSPC",
        0,
        {
            "sac": [(0, 0.0), (280_120, 900.0), (300_239, 1500.0)],
            "ppo": [(0, 0.0), (280_120, 800.0), (300_239, 1200.0)],
        },
        total_steps=300_000,
    )
    _write_run(
        root, "long", "SAC-long", 0, {"sac": [(0, 0.0), (300_000, 700.0), (300_500, 5000.0)]}, total_steps=400_000
    )  # a larger budget: scored only up to the common 3e5
    make_report([root], tmp_path / "report", figures=False)
    t1 = {r["method"]: r for r in _csv(tmp_path / "report" / "table1.csv")}
    assert t1["SAC"]["budget"] == t1["CSPC"]["budget"] == "300000"
    assert float(t1["CSPC"]["mean"]) == pytest.approx(900.0)
    assert float(t1["SAC-long"]["mean"]) == pytest.approx(700.0)
    figs = {r["method"]: r for r in _csv(tmp_path / "report" / "figures.csv")}
    assert float(figs["CSPC"]["final"]) == pytest.approx(900.0)


def test_cooperation_table_counts_transfers_leads_and_local_memory(runs, tmp_path, fewer_resamples):
    memory = runs / "cspc_0" / "scalars" / "memory"
    memory.mkdir()
    (memory / "local_fraction.csv").write_text("120,0.1\n240,0.25\n")
    (memory / "local_share_sac.csv").write_text("120,0.2\n240,0.4\n")
    recipe = runs / "cspc_0" / "recipe.yaml"
    recipe.write_text(yaml.safe_dump({**yaml.safe_load(recipe.read_text()), "coop": {"global_agent": "sac"}}))
    (runs / "cspc_0" / "scalars" / "sac" / "train_length.csv").write_text("30,30\n90,60\n150,10\n")
    _write_run(runs, "sac_late", "SAC", 3, {"sac": [(150, 999.0)]})  # not scored by 100 steps: left out
    out = tmp_path / "report"
    make_report([runs], out, figures=False)
    rows = {r["seed"]: r for r in _csv(out / "cooperation.csv")}
    # SAC's own steps inside CSPC seed 0: 30 + 60 + 10 = 100; SAC alone's best by 100 steps: 50, 30, 20
    assert rows["0"]["global_own_steps"] == "100" and rows["0"]["alone_runs"] == "3"
    assert float(rows["0"]["alone_by_own_steps"]) == pytest.approx((50 + 30 + 20) / 3)
    assert rows["1"]["global_own_steps"] == rows["1"]["alone_by_own_steps"] == ""  # no global agent named
    assert set(rows) == {"0", "1"}  # cooperative runs only
    assert rows["0"]["transfers"] == "1" and rows["0"]["fired"] == "sac->ppo=1"
    # scorings at 0, 120, 240: seed 0 led by cem (3), sac (80), ppo (90); seed 1 by cem (3), cem (110), sac (100)
    assert rows["0"]["leads"] == "cem=1;ppo=1;sac=1" and rows["1"]["leads"] == "cem=2;ppo=0;sac=1"
    assert float(rows["0"]["local_fraction"]) == pytest.approx(0.25)  # the run's last row
    assert "sac=0.3" in rows["0"]["local_shares"] and rows["1"]["local_fraction"] == ""  # mean; not written: empty
    md = (out / "cooperation.md").read_text()
    assert "| CSPC | Hopper-v5 | 0 | 1: sac->ppo 1 | " in md and "| 0.250 | sac 0.30 | sac 100 | 33.3 (n=3) |" in md
    assert (
        "| cem 2, sac 1, ppo 0 |" in md
        and "How each cooperative run's agents worked together" in (out / "README.md").read_text()
    )


def test_comparison_on_the_final_return_too(runs, tmp_path, fewer_resamples):
    """The final figure is the pool's last evaluation by the env's budget (200 here: SAC's runs end there)."""
    out = tmp_path / "report"
    make_report([runs], out, figures=False)
    rows = {r["metric"]: r for r in _csv(out / "comparison.csv")}
    assert set(rows) == {"max", "final", "final_k", "common"}  # no held-out comparison: not recorded here
    # SAC: best 50, 70, 20 but last 40, 70, 20; CSPC by 200: pool's best at 120 is 80 (seed 0) and 110 (seed 1)
    assert float(rows["max"]["single_mean"]) == pytest.approx((50 + 70 + 20) / 3)
    assert float(rows["final"]["single_mean"]) == pytest.approx((40 + 70 + 20) / 3)
    assert float(rows["final"]["mean"]) == float(rows["max"]["mean"]) == pytest.approx(95.0)
    assert float(rows["final"]["diff"]) == pytest.approx(95.0 - 130 / 3)
    assert (
        "| final average return | Hopper-v5 | 200 | CSPC 95.0 (n=2) | SAC 43.3 (n=3) |"
        in (out / "comparison.md").read_text()
    )


def test_figures_beside_the_max_average_return(tmp_path, fewer_resamples):
    """Final-k, the max on the env's common grid, the held-out scores (or 'not recorded'), evaluation steps."""
    root = tmp_path / "runs"
    # CSPC scored often (a peak at 150 that the sparse grid 0, 100, 200 does not look at); SAC every 100
    for seed in (0, 1):
        _write_run(
            root,
            f"cspc_{seed}",
            "CSPC",
            seed,
            {
                "sac": [(0, 0.0), (50, 10.0), (100, 20.0), (150, 90.0), (200, 30.0 + seed)],
                "ppo": [(0, 0.0), (100, 5.0), (200, 6.0)],
            },
        )
        _summary(
            root / f"cspc_{seed}",
            summed_steps=200,
            heldout={"final": 25.0 + seed, "best": 40.0 + seed},
            evaluation_steps={"sac": 1000, "ppo": 500},
        )
        _write_run(root, f"sac_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, 50.0), (200, 40.0)]})
    out = tmp_path / "r"
    make_report([root], out, figures=False)
    rows = {r["method"]: r for r in _csv(out / "figures.csv")}
    cspc, sac = rows["CSPC"], rows["SAC"]
    assert float(cspc["max"]) == 90.0 and float(cspc["common"]) == pytest.approx(30.5)  # max(0, 20, 30.x)
    assert float(cspc["final_k"]) == pytest.approx(((20 + 90 + 30) + (20 + 90 + 31)) / 6)
    assert float(cspc["heldout_best"]) == 40.5 and float(cspc["heldout_final"]) == 25.5
    assert float(cspc["evaluation_steps"]) == 1500
    assert sac["heldout_best"] == "" and float(sac["common"]) == 50.0
    text = (out / "figures.md").read_text()
    assert "not recorded" in text and "held-out score of the best policy" in text
    assert {r["metric"] for r in _csv(out / "comparison.csv")} == {"max", "final", "final_k", "common"}


def test_held_out_comparison_uses_the_seeds_that_recorded_it(tmp_path, fewer_resamples):
    """A method whose first seeds predate held-out scoring is compared on the held-out score by its later seeds
    alone, with their count; a method with no held-out seed at all stays out of the held-out rows."""
    root = tmp_path / "runs"
    for seed in (0, 1, 2):
        _write_run(
            root, f"cspc_{seed}", "CSPC", seed, {"sac": [(0, 0.0), (100, 60.0 + seed)], "ppo": [(0, 0.0), (100, 5.0)]}
        )
        _summary(root / f"cspc_{seed}", heldout={"final": 50.0 + seed, "best": 55.0 + seed})
        _write_run(root, f"sac_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, 40.0 + seed)]})
        if seed > 0:  # seed 0 predates held-out scoring
            _summary(root / f"sac_{seed}", heldout={"final": 30.0 + seed, "best": 35.0 + seed})
        _write_run(root, f"cem_{seed}", "CEM", seed, {"cem": [(0, 0.0), (100, 10.0)]})  # none recorded
    make_report([root], tmp_path / "r", figures=False)
    rows = {r["metric"]: r for r in _csv(tmp_path / "r" / "comparison.csv")}
    final = rows["heldout_final"]
    assert final["best_single"] == "SAC" and final["single_seeds"] == "2" and final["seeds"] == "3"
    assert float(final["single_mean"]) == pytest.approx(31.5)
    assert float(final["diff"]) == pytest.approx(51.0 - 31.5)
    assert rows["max"]["single_seeds"] == "3"


def _warm_run(root, name, method, train_returns, sampled=False, cpu="AMD EPYC", **machine):
    run = _write_run(
        root, name, method, 0, {"sac": [(0, 1.0), (100, 2.0), (300, 5.0)], "ppo": [(0, 0.0), (100, 1.0), (300, 3.0)]}
    )
    recipe = yaml.safe_load((run / "recipe.yaml").read_text())
    recipe.update(
        {
            "agents": {"sac": {"type": "sac"}, "ppo": {"type": "ppo"}},
            "coop": {"global_agent": "sac", "warmup_steps": 100, "iteration_steps": 100},
            "eval": {"sampled_agents": ["sac"] if sampled else []},
        }
    )
    (run / "recipe.yaml").write_text(yaml.safe_dump(recipe))
    (run / "scalars/sac/train_return.csv").write_text("".join(f"{s},{v}\n" for s, v in train_returns))
    _summary(run, summed_steps=300, **({"machine": {"cpu": cpu, **machine}} if cpu else {}))


def test_warmup_agreement_check(tmp_path, fewer_resamples):
    """A seed's warm-up is one code path for CSPC and CSPC-ref: the report says whether a pair agrees."""
    root = tmp_path / "runs"
    _warm_run(root, "cspc", "CSPC", [(40, 1.0), (90, 2.0), (200, 7.0)])
    _warm_run(root, "ref", "CSPC-ref", [(40, 1.0), (90, 2.0), (200, 9.0)], sampled=True)  # differs after T_g only
    _warm_run(root, "bad", "CSPC-x", [(40, 1.0), (90, 2.5)])
    make_report([root], tmp_path / "r", figures=False)
    rows = {(r["run_a"].split()[0], r["run_b"].split()[0]): r for r in _csv(tmp_path / "r" / "warmup.csv")}
    # (a CSPC-ref run with the cooperation keys only reports as "CSPC-ref v1": recipes/reference_v1/)
    assert rows[("CSPC", "CSPC-ref")]["run_b"].startswith("CSPC-ref v1 (")
    assert rows[("CSPC", "CSPC-ref")]["agree"] == "True"
    assert rows[("CSPC", "CSPC-ref")]["scores"].startswith("differ by design")
    assert rows[("CSPC", "CSPC-x")]["agree"] == "False" and rows[("CSPC", "CSPC-x")]["train_returns"] == "DIFFER"
    assert "DO NOT AGREE" in (tmp_path / "r" / "README.md").read_text()


@pytest.mark.parametrize(
    "bad",
    ["{}", "not json {", '{"method": "SAC", "env": "Hopper-v5", "seed": "zero"}'],
    ids=["empty", "not_json", "wrong_types"],
)
def test_a_bad_run_is_skipped_with_one_line_and_the_rest_renders(tmp_path, capsys, fewer_resamples, bad):
    root = tmp_path / "runs"
    for seed in (0, 1):
        _write_run(root, f"sac_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, 50.0 + seed)]})
    broken = _write_run(root, "sac_2", "SAC", 2, {"sac": [(0, 0.0), (100, 99.0)]})
    (broken / "summary.json").write_text(bad)
    # `chdrl report` through its entry point in this process (test_run_without_scalars_is_a_one_line_error runs
    # the real command line)
    code, err = main(["report", str(root), "--out", str(tmp_path / "r"), "--no-figures"]), capsys.readouterr().err
    assert code == 0, err
    skips = [line for line in err.splitlines() if "skipping" in line]
    assert len(skips) == 1 and "sac_2" in skips[0] and "Traceback" not in err
    (row,) = _csv(tmp_path / "r" / "table1.csv")
    assert row["seeds"] == "2" and float(row["mean"]) == 50.5  # the two sound runs


def test_two_seeds_are_too_few_for_a_verdict_and_three_with_a_clear_gap_are_not(tmp_path, fewer_resamples):
    """n = 2 on a side: 'too few seeds', however far apart (the Walker2d held-out cell of n = 2 read 'ahead');
    n = 3 each with every seed of one above every seed of the other by far: both intervals exclude 0."""
    root = tmp_path / "runs"
    _figures_runs(root, "Hopper-v5", [500.0, 510.0], {"SAC": [50.0, 60.0, 70.0]})
    _figures_runs(root, "Walker2d-v5", [500.0, 510.0, 520.0], {"SAC": [50.0, 60.0, 70.0]})
    make_report([root], tmp_path / "report", figures=False)
    rows = {r["env"]: r for r in _csv(tmp_path / "report" / "comparison.csv") if r["metric"] == "max"}
    assert rows["Hopper-v5"]["verdict"] == "too few seeds" and rows["Hopper-v5"]["seeds"] == "2"
    walk = rows["Walker2d-v5"]
    assert walk["verdict"] == "ahead" and float(walk["welch_low"]) > 0 and float(walk["diff_low"]) > 0


def test_welch_interval_is_scipys_welch_t():
    from scipy import stats as st

    from chdrl.lab.report.stats import welch_ci

    x, y = [3.0, 7.0, 8.0, 12.0], [1.0, 2.0, 6.0]
    low, high = welch_ci(x, y)
    res = st.ttest_ind(x, y, equal_var=False).confidence_interval(0.95)
    assert (low, high) == pytest.approx((res.low, res.high))
    assert welch_ci([1.0, 1.0], [0.0, 0.0]) == (1.0, 1.0)  # no spread: the point


@pytest.mark.parametrize(
    "last_row,words",
    [
        ("200,-7", "the first that differs is row 3"),
        ("200,nan", "non-finite"),
        ("", "2 scorings where summary.json records 3"),
    ],
)
def test_a_damaged_scalar_file_is_named_and_the_report_refuses_unless_allowed(
    runs, tmp_path, capsys, last_row, words, fewer_resamples
):
    """A truncated last row ('-7' for -796.7) read as Table 1's -7.0, a 'nan' row named CEM elite: both with rc 0."""
    csv = runs / "sac_0" / "scalars" / "sac" / "eval_score.csv"
    rows = csv.read_text().splitlines()
    csv.write_text("\n".join(rows[:-1] + ([last_row] if last_row else [])) + "\n")
    with pytest.raises(ReportError, match="damaged files.*--allow-damaged") as info:
        make_report([runs], tmp_path / "report", figures=False)
    err = capsys.readouterr().err
    assert f"damaged run '{runs / 'sac_0'}'" in err and words in err and str(csv) in err
    assert "\n" not in str(info.value)
    code, err = main(["report", str(runs), "--out", str(tmp_path / "o")]), capsys.readouterr().err
    assert code == 2 and "Traceback" not in err, err
    assert err.strip().splitlines()[-1].startswith("chdrl: error: 1 run(s) with damaged files"), err
    written = make_report([runs], tmp_path / "allowed", allow_damaged=True, figures=False)
    readme = written["README.md"].read_text()
    assert "Left out, damaged (--allow-damaged): `" in readme and words in readme
    (sac,) = [r for r in _csv(written["table1.csv"]) if r["method"] == "SAC"]
    assert sac["seeds"] == "2"  # seeds 1 and 2 only


def _pools_with_warmups(root):
    """Runs that fill every table a report writes: SAC alone (seeds 0-2), and CSPC and its ablation CSPC-LM
    (seeds 0-1) with SAC as global agent, one warm-up code path per seed (a warm-up pair each) and SAC's own
    env steps recorded (the cooperation table's "its agent alone" cell)."""
    for seed, value in enumerate([50.0, 70.0, 20.0]):
        _write_run(root, f"sac_{seed}", "SAC", seed, {"sac": [(0, 0.0), (100, value), (200, value - 10.0)]})
    for method, name in (("CSPC", "cspc"), ("CSPC-LM", "lm")):
        for seed in (0, 1):
            curves = {
                "sac": [(0, 1.0), (100, 60.0 + 10 * seed), (200, 80.0 + seed)],
                "ppo": [(0, 0.0), (100, 30.0), (200, 90.0 - seed)],
            }
            run = _write_run(
                root, f"{name}_{seed}", method, seed, curves, [{"summed_step": 100, "src": "sac", "dst": "ppo"}]
            )
            recipe = yaml.safe_load((run / "recipe.yaml").read_text())
            recipe.update(
                {
                    "agents": {"sac": {"type": "sac"}, "ppo": {"type": "ppo"}},
                    "coop": {"global_agent": "sac", "warmup_steps": 100, "iteration_steps": 100},
                }
            )
            (run / "recipe.yaml").write_text(yaml.safe_dump(recipe))
            (run / "scalars/sac/train_return.csv").write_text("40,1.0\n90,2.0\n")
            (run / "scalars/sac/train_length.csv").write_text("40,40\n90,60\n")


def _cut_last_row(run, agent, row):
    csv = run / "scalars" / agent / "eval_score.csv"
    csv.write_text("\n".join(csv.read_text().splitlines()[:-1] + [row]) + "\n")
    return csv


def test_a_damaged_run_is_marked_in_every_table_it_would_have_been_in(tmp_path, capsys, fewer_resamples):
    """With --allow-damaged, a run with a cut row (SAC seed 0: '200,4' for 40.0) and one with a NaN row (CSPC seed
    1) count in no figure, and every table file names each damaged run of its own: a cell that leaves one out
    says so, a table of a row per run has the run's row with no figures, a footnote names run and reason, and
    each CSV has a damaged_left_out column. Every figure is the report's without those runs."""
    root = tmp_path / "runs"
    _pools_with_warmups(root)
    cut = _cut_last_row(root / "sac_0", "sac", "200,4")
    nan = _cut_last_row(root / "cspc_1", "ppo", "200,nan")
    with pytest.raises(ReportError, match="2 run\\(s\\) with damaged files"):
        make_report([root], tmp_path / "refused", figures=False)
    code, err = main(["report", str(root), "--out", str(tmp_path / "o")]), capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and not (tmp_path / "o").exists()
    written = make_report([root], tmp_path / "r", allow_damaged=True, figures=False)
    sac, cspc = (
        f"`{root / 'sac_0'}` (SAC, Hopper-v5, seed 0): '{cut}'",
        f"`{root / 'cspc_1'}` (CSPC, Hopper-v5, seed 1): '{nan}'",
    )
    tables = {n: p.read_text() for n, p in written.items() if n.endswith(".md") and n != "README.md"}
    assert set(tables) == {
        f"{t}.md" for t in ("table1", "figures", "table2", "iqm", "comparison", "warmup", "ablations", "cooperation")
    }
    # whose damaged runs each table names: SAC alone's is in the tables of every method, and the cooperation
    # table's (its "SAC alone by then" cell); CSPC's is in every table
    has_sac = {"table1.md", "figures.md", "iqm.md", "comparison.md", "cooperation.md"}
    for name, text in tables.items():
        footnote = text[text.index("Left out, damaged (--allow-damaged): ") :]
        count = 2 if name in has_sac else 1
        assert footnote.startswith(
            f"Left out, damaged (--allow-damaged): {count} run{'s' * (count > 1)} of this table"
        ), name
        assert cspc in footnote and "a non-finite score (nan) at 200" in footnote, name
        assert (sac in footnote) == (name in has_sac), name
        if name in has_sac:
            assert "the first that differs is row 3 ((200, 4.0) against (200, 40.0))" in footnote, name
    # the cells that would have held them
    t1 = tables["table1.md"]
    assert "| SAC | 45.0 (n=2; 1 damaged left out) |" in t1 and "| CSPC | 90.0 (n=1; 1 damaged left out) |" in t1
    assert "| CSPC-LM | 89.5 (n=2) |" in t1  # no damaged run of its own
    assert "| SAC | Hopper-v5 | 200 | 45.0 ± 35.4 (n=2; 1 damaged left out) |" in tables["figures.md"]
    assert "| CSPC | Hopper-v5 | 200 | 1 (1 damaged left out) | 90.0 | no CI: one seed |" in tables["iqm.md"]
    cmp = tables["comparison.md"]
    assert (
        "| max average return | Hopper-v5 | 200 | CSPC 90.0 (n=1; 1 damaged left out) | "
        "SAC 45.0 (n=2; 1 damaged left out) |"
    ) in cmp
    assert "| max average return | Hopper-v5 | 200 | CSPC-LM 89.5 (n=2) | SAC 45.0 (n=2; 1 damaged left out) |" in cmp
    assert "| CSPC 90.0 (n=1; 1 damaged left out) | CSPC-LM 89.5 (n=2) |" in tables["ablations.md"]
    t2 = tables["table2.md"]
    assert "| CSPC | Hopper-v5 | 1 | damaged, left out | - |" in t2 and "| CSPC | Hopper-v5 | 0 | ppo | " in t2
    assert "| Hopper-v5 | 1 | CEM | damaged, left out | PPO |" in t2  # beside the paper's: CSPC, CSPC-LM
    assert "| Hopper-v5 | elites | CEM 4/5, SAC 1/5 | PPO 1/1 | PPO 2/2 |" in t2  # a damaged seed is no elite
    coop = tables["cooperation.md"]
    assert "| CSPC | Hopper-v5 | 1 | damaged, left out | - | - | - | - | - | - |" in coop
    assert "| sac 100 | 45.0 (n=2; 1 damaged left out) |" in coop  # SAC alone by 100 steps: seeds 1 and 2
    warm = tables["warmup.md"]
    assert (
        "| Hopper-v5 | 0 | CSPC (cspc_0) | CSPC-LM (lm_0) | not recorded | equal (2 episodes) | equal | agree |" in warm
    )
    assert (
        "| Hopper-v5 | 1 | CSPC (cspc_1) | CSPC-LM (lm_1) | not recorded | damaged, left out | damaged, left out "
        "| not checked: damaged, left out |"
    ) in warm
    # the README: each table as its file has it, the runs listed once more, a verdict sentence counts them too
    readme = written["README.md"].read_text()
    assert all(text in readme for text in tables.values())
    assert "Left out, damaged (--allow-damaged): `" in readme and "(n = 1 and 2 seeds; 2 damaged left out)." in readme
    # every CSV names them in its damaged_left_out column; its figures are those of the report without them
    for dead in ("sac_0", "cspc_1"):
        shutil.move(root / dead, tmp_path / dead)
    sound = make_report([root], tmp_path / "sound", figures=False)
    for name in [n for n in written if n.endswith(".csv")]:
        rows = _csv(written[name])
        assert rows and all("damaged_left_out" in r for r in rows), name
        assert str(root / "cspc_1") in ";".join(r["damaged_left_out"] for r in rows), name
        kept = [
            {k: v for k, v in r.items() if k != "damaged_left_out"}
            for r in rows
            if "damaged, left out" not in r.values()
        ]
        assert kept == _csv(sound[name]), name
    text = "".join(p.read_text() for n, p in sound.items() if not n.endswith(".png"))
    assert not any(mark in text for mark in ("damaged left out", "damaged, left out", "damaged_left_out", "Left out"))


def test_a_cut_events_file_names_its_run_and_line_and_the_rest_renders(runs, tmp_path, capsys, fewer_resamples):
    events = runs / "cspc_0" / "events.jsonl"
    events.write_text(events.read_text() + '{"summed_step": 240, "src": "sa')
    written = make_report([runs], tmp_path / "report", figures=False)
    err = capsys.readouterr().err
    assert f"'{events}' line 2 is not JSON" in err and "cut short" in err
    (cspc,) = [r for r in _csv(written["table1.csv"]) if r["method"] == "CSPC"]
    assert cspc["seeds"] == "1"


def test_warmup_agreement_says_not_recorded_where_a_cpu_kind_was_never_recorded(tmp_path, fewer_resamples):
    root = tmp_path / "runs"
    _warm_run(root, "cspc", "CSPC", [(40, 1.0), (90, 2.0)], cpu=None)
    _warm_run(root, "ref", "CSPC-ref", [(40, 1.0), (90, 2.0)], sampled=True, cpu=None)
    make_report([root], tmp_path / "r", figures=False)
    (row,) = [line for line in (tmp_path / "r" / "warmup.md").read_text().splitlines() if line.startswith("| Hopper")]
    assert "| not recorded |" in row and "| no |" not in row


def test_cpu_kinds_tell_generations_apart_where_both_runs_recorded_them(tmp_path, fewer_resamples):
    """Two AMD EPYC generations with the same kernels (the suite's slow kind and a Zen 3) are one model name: the
    family and model number tell them apart, compared where both runs recorded them (earlier runs did not)."""
    from chdrl.core.machine import cpu_kind, machine_info, same_cpu_kind

    zen3 = {"cpu": "AMD EPYC", "cpu_family": "25", "cpu_model_number": "1", "cpu_capability": "AVX2"}
    older = zen3 | {"cpu_family": "23", "cpu_model_number": "49"}
    unrecorded = {"cpu": "AMD EPYC", "cpu_capability": "AVX2"}
    assert cpu_kind(zen3) == "AMD EPYC family 25 model 1 (AVX2)" and cpu_kind(unrecorded) == "AMD EPYC (AVX2)"
    assert same_cpu_kind(zen3, older) is False and same_cpu_kind(zen3, dict(zen3)) is True
    assert same_cpu_kind(zen3, unrecorded) is True and same_cpu_kind(zen3, {}) is None
    assert same_cpu_kind(zen3, unrecorded | {"cpu_capability": "AVX512"}) is False
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file() and "cpu family" in cpuinfo.read_text():
        fields = (line.split(":", 1) for line in cpuinfo.read_text().splitlines() if ":" in line)
        lines = {key.strip(): value.strip() for key, value in fields}
        here = machine_info()
        assert (here["cpu_family"], here["cpu_model_number"]) == (lines["cpu family"], lines["model"])
    root = tmp_path / "runs"  # the report's warm-up agreement: same seed, same name, two generations
    _warm_run(root, "cspc", "CSPC", [(40, 1.0), (90, 2.0)], **{k: v for k, v in zen3.items() if k != "cpu"})
    _warm_run(
        root, "ref", "CSPC-ref", [(40, 1.0), (90, 2.0)], sampled=True, **{k: v for k, v in older.items() if k != "cpu"}
    )
    make_report([root], tmp_path / "r", figures=False)
    (row,) = [line for line in (tmp_path / "r" / "warmup.md").read_text().splitlines() if line.startswith("| Hopper")]
    assert "| no |" in row and "AMD EPYC family 25 model 1 (AVX2)" in (tmp_path / "r" / "README.md").read_text()
