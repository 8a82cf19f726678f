"""The committed reports hold no figure that uses a scoring past its run's budget, and a run made on more than one
code version is marked so and kept out of every cell.

How the budget check works, and why this way. A fresh render of every committed report (``chdrl report``) takes
minutes (the bootstraps and the plots), so the check does not render. It recomputes instead, from the committed
run files, every figure the report's tables print as a mean over seeds, with nothing of the report but its
readers (``load_run``) and the curve helpers of ``chdrl.core.curves``: each run's curves cut at the budget
(``capped``: the scorings at or before the run's ``total_steps``, and the env's common budget), its pool curve,
the max, final, final-k and common-grid figures and the held-out scores a run may count. Then it holds every
committed report's ``table1.csv``, ``figures.csv``, ``comparison.csv``, ``ablations.csv``, ``iqm.csv`` (the IQM
of each env), ``table2.csv`` (the elite agents; their final scores in a test of their own) and Table 1 of
``table1.md`` equal to those. A report rendered before the cap, or by code that lets a past-budget scoring into a
figure, differs there, and the check names the file, the row and both values. The intervals are left out: they
are bootstraps of these same per-seed figures (a wrong figure shows in its mean), and recomputing them would
cost the render's time. The check is not vacuous: it also counts the figures that would change were the
past-budget scorings let in, and fails if there were none. It reads the committed run folders in seconds.

The runs a report holds are those its README lists (the report names each run it counts, by its path from the
repository root). A report whose runs are not in the repository (their run folders were never committed) cannot be
checked; those are listed in :data:`RUNS_NOT_COMMITTED`, and any other report with a missing run fails.
"""

import csv
import json
import math
import re
from functools import cache
from itertools import takewhile
from pathlib import Path

import numpy as np
import pytest
from helpers import finished_sac_run
from scipy.stats import trim_mean

from chdrl.core.curves import capped, elite_of, final_k, from_first_iteration, pool_curve
from chdrl.lab.report import make_report
from chdrl.lab.report.runs import ReportError, find_runs, load_run, read_code_parts

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
# reports whose run folders are not in the repository (runs/ is git-ignored): they cannot be recomputed here
RUNS_NOT_COMMITTED = {"results/pendulum-3seeds"}
RUN_LINE = re.compile(r"^- `([^`]+)` \(")
METRICS = ("max", "final", "final_k", "common", "heldout_best", "heldout_final")


def committed_reports() -> list[Path]:
    """Every folder under results/ that holds a rendered report (a ``table1.csv`` beside a README)."""
    return sorted(p.parent for p in RESULTS.glob("**/table1.csv") if (p.parent / "README.md").is_file())


def listed_runs(report: Path) -> list[str]:
    """The run paths a report's README lists as counted (the lines of its run list, before any 'Left out')."""
    text = (report / "README.md").read_text()
    head = text.split("\n## ", 1)[0].split("\nLeft out", 1)[0]
    return [m.group(1) for line in head.splitlines() if (m := RUN_LINE.match(line))]


@cache
def run(path: str):
    return load_run(ROOT / path)


def run_budget(r) -> int:
    """The budget a finished run met: its summed steps, at most its recipe's ``total_steps``."""
    reached = int(r.summary["summed_steps"])
    return min(reached, r.total_steps) if r.total_steps else reached


def pool_to(r, budget: int | None) -> list[tuple[int, float]]:
    """The run's pool curve from its curves cut at ``budget`` (None: not cut, to count what the cap changes)."""
    return pool_curve(capped(r.curves, budget))


def heldout(r, which: str, cap: bool) -> float:
    """A held-out score the run may count: the best policy's only where it was taken by the budget, the final
    policy's only where the run's last scoring was (or its recorded ``final_step`` is) within it."""
    h = (r.summary or {}).get("heldout") or {}
    value = h.get(which)
    if value is None:
        return math.nan
    if cap and r.total_steps:
        if which == "best" and (h.get("best_step") or 0) > r.total_steps:
            return math.nan
        if which == "final" and past_budget(r) and h.get("final_step") is None:
            return math.nan
    return float(value)


def per_seed(runs, budget: int, cap: bool) -> dict[str, list[float]]:
    """Each figure of each run (in ``runs``' order), from its curves cut at ``budget`` (``cap`` False: whole)."""
    pools = {id(r): pool_to(r, min(budget, run_budget(r)) if cap else None) for r in runs}
    sparsest = min(runs, key=lambda r: (len(pools[id(r)]), r.method, r.seed))
    grid = [s for s, _ in pools[id(sparsest)]]
    out = {m: [] for m in METRICS}
    for r in runs:
        pool = pools[id(r)]
        best = pool
        if (r.recipe.get("eval") or {}).get("max_from") == "first_iteration":
            best = from_first_iteration(pool, (r.recipe.get("coop") or {}).get("warmup_steps", 0))
        out["max"].append(max(v for _, v in best))
        out["final"].append(pool[-1][1])
        out["final_k"].append(final_k(pool))
        latest = [next((v for s, v in reversed(pool) if s <= g), None) for g in grid]  # the curve as steps
        out["common"].append(max(v for v in latest if v is not None))
        out["heldout_best"].append(heldout(r, "best", cap))
        out["heldout_final"].append(heldout(r, "final", cap))
    return out


def expected(report: Path, cap: bool = True) -> dict[tuple[str, str], dict]:
    """Per (method, env) of a report's runs: the per-seed figures, as the report must print them."""
    runs = [run(p) for p in listed_runs(report)]
    budgets: dict[str, int] = {}
    for r in runs:
        budgets[r.env] = min(budgets.get(r.env, run_budget(r)), run_budget(r))
    out = {}
    for env, budget in budgets.items():
        of_env = sorted((r for r in runs if r.env == env), key=lambda r: (r.method, r.seed))
        figures = per_seed(of_env, budget, cap)
        for method in sorted({r.method for r in of_env}):
            idx = [i for i, r in enumerate(of_env) if r.method == method]
            out[(method, env)] = {
                "budget": budget,
                "runs": [of_env[i] for i in idx],
                **{m: np.array([figures[m][i] for i in idx], dtype=float) for m in METRICS},
            }
    return out


def rows(path: Path) -> list[dict]:
    with path.open() as f:
        return list(csv.DictReader(f))


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-9)


def recorded(values: np.ndarray) -> np.ndarray:
    return values[~np.isnan(values)]


def std(values: np.ndarray) -> float | None:
    return float(values.std(ddof=1)) if len(values) > 1 else None


def check(report: Path, want: dict) -> list[str]:
    """Every way the report's committed tables differ from ``want`` (empty: none)."""
    bad = []
    name = report.relative_to(ROOT)

    def differ(file, key, got, should):
        bad.append(f"{name}/{file} {key}: {got} where the capped curves give {should}")

    for r in rows(report / "table1.csv"):
        w = want[(r["method"], r["env"])]["max"]
        if not close(float(r["mean"]), w.mean()):
            differ("table1.csv", (r["method"], r["env"], "mean"), r["mean"], w.mean())
        if len(w) > 1 and not close(float(r["std"]), w.std(ddof=1)):
            differ("table1.csv", (r["method"], r["env"], "std"), r["std"], w.std(ddof=1))
    md = (report / "table1.md").read_text()
    for (method, env), w in want.items():
        line = next((x for x in md.splitlines() if x.startswith(f"| {method} |")), "")
        if f"{w['max'].mean():.1f}" not in line:
            differ("table1.md", (method, env), line, f"{w['max'].mean():.1f}")
    if (report / "figures.csv").is_file():
        for r in rows(report / "figures.csv"):
            for metric in METRICS:
                w = recorded(want[(r["method"], r["env"])][metric])
                if not r[metric]:
                    if len(w):
                        differ("figures.csv", (r["method"], r["env"], metric), "not recorded", w.mean())
                    continue
                if not len(w) or not close(float(r[metric]), w.mean()):
                    differ("figures.csv", (r["method"], r["env"], metric), r[metric], w.mean() if len(w) else "none")
                elif int(r[f"{metric}_n"]) != len(w):
                    differ("figures.csv", (r["method"], r["env"], f"{metric}_n"), r[f"{metric}_n"], len(w))
                elif std(w) is not None and not close(float(r[f"{metric}_std"]), std(w)):
                    differ("figures.csv", (r["method"], r["env"], f"{metric}_std"), r[f"{metric}_std"], std(w))
    for file, other, other_mean, other_seeds in (
        ("comparison.csv", "best_single", "single_mean", "single_seeds"),
        ("ablations.csv", "ablation", "ablation_mean", "ablation_seeds"),
    ):
        if not (report / file).is_file() or not (report / file).read_text().strip():
            continue
        for r in rows(report / file):
            x = recorded(want[(r["method"], r["env"])][r["metric"]])
            y = recorded(want[(r[other], r["env"])][r["metric"]])
            key = (r["metric"], r["method"], r[other], r["env"])
            if not close(float(r["mean"]), x.mean()) or int(r["seeds"]) != len(x):
                differ(file, key + ("mean",), (r["mean"], r["seeds"]), (x.mean(), len(x)))
            if not close(float(r[other_mean]), y.mean()) or int(r[other_seeds]) != len(y):
                differ(file, key + (other_mean,), (r[other_mean], r[other_seeds]), (y.mean(), len(y)))
            if not math.isclose(float(r["diff"]), x.mean() - y.mean(), rel_tol=1e-9, abs_tol=1e-6):
                differ(file, key + ("diff",), r["diff"], x.mean() - y.mean())
    for r in rows(report / "iqm.csv"):
        if not r["budget"]:  # the rows over envs are on normalised scores
            continue
        w = want[(r["method"], r["env"])]["max"]
        if not close(float(r["iqm"]), float(trim_mean(w, 0.25))):
            differ("iqm.csv", (r["method"], r["env"]), r["iqm"], float(trim_mean(w, 0.25)))
    for r in rows(report / "table2.csv") if (report / "table2.csv").read_text().strip() else []:
        (member,) = [m for m in want[(r["method"], r["env"])]["runs"] if m.seed == int(r["seed"])]
        cut = capped(member.curves, member.total_steps)
        elite = elite_of(cut, list(member.recipe.get("agents") or cut))  # a tie: the earlier scoring, the recipe
        if r["elite_agent"] != elite:
            differ("table2.csv", (r["method"], r["env"], r["seed"], "elite"), r["elite_agent"], elite)
    return bad


def check_table2(report: Path, want: dict) -> list[str]:
    """Every way the final scores of the report's committed Table 2 differ from each run's curves cut at its budget
    (empty: none)."""
    bad = []
    name = report.relative_to(ROOT)

    def differ(file, key, got, should):
        bad.append(f"{name}/{file} {key}: {got} where the capped curves give {should}")

    if (report / "table2.csv").is_file() and (report / "table2.csv").read_text().strip():
        for r in rows(report / "table2.csv"):
            (member,) = [m for m in want[(r["method"], r["env"])]["runs"] if m.seed == int(r["seed"])]
            cut = capped(member.curves, member.total_steps)
            finals = ";".join(f"{a}={round(c[-1][1], 1)}" for a, c in cut.items())
            if r["final_scores"] != finals:
                differ("table2.csv", (r["method"], r["env"], r["seed"], "final scores"), r["final_scores"], finals)
    return bad


CHECKED = [p for p in committed_reports() if str(p.relative_to(ROOT)) not in RUNS_NOT_COMMITTED]


def test_every_committed_report_is_checked_or_named_as_having_no_committed_runs():
    """A report is either recomputed below (all its runs are in the repository) or listed in RUNS_NOT_COMMITTED;
    the study's own reports are among the checked ones."""
    names = {str(p.relative_to(ROOT)) for p in committed_reports()}
    assert RUNS_NOT_COMMITTED <= names, f"gone, drop them from RUNS_NOT_COMMITTED: {RUNS_NOT_COMMITTED - names}"
    for report in CHECKED:
        listed = listed_runs(report)
        assert listed, f"{report}: its README lists no run"
        missing = [p for p in listed if not (ROOT / p / "summary.json").is_file()]
        assert not missing, f"{report}: runs not in the repository: {missing}"
    assert {"results/study-mujoco/report", "results/study-mujoco/hopper/report"} <= {
        str(p.relative_to(ROOT)) for p in CHECKED
    }


@pytest.mark.parametrize("report", CHECKED, ids=lambda p: str(p.relative_to(RESULTS)))
def test_no_figure_of_a_committed_report_uses_a_scoring_past_its_runs_budget(report):
    bad = check(report, expected(report))
    assert not bad, "\n".join(bad)


def test_no_final_score_of_a_committed_table2_is_past_its_runs_budget():
    bad = [line for report in CHECKED for line in check_table2(report, expected(report))]
    assert not bad, "\n".join(bad)


def test_the_budget_check_would_see_an_uncapped_report():
    """Were the scorings past the budget counted, some committed figures would change (so a report rendered that
    way fails the check above): the committed cooperative runs that end past 3e5 are scored there."""
    changed = []
    for report in CHECKED:
        capped_figures, whole = expected(report), expected(report, cap=False)
        for key, w in capped_figures.items():
            for metric in ("max", "final", "final_k"):
                if not np.allclose(w[metric], whole[key][metric], equal_nan=True):
                    changed.append((report.name, key, metric))
    assert changed
    past = [r for r in map(run, {p for report in CHECKED for p in listed_runs(report)}) if past_budget(r)]
    assert past  # runs with a scoring past their budget


def past_budget(r) -> bool:
    return any(s > r.total_steps for c in r.curves.values() for s, _ in c)


# --- a run made on more than one code version, known from its logs (code_parts.json) -------------------------


def _tiny_run(root: Path, name: str, seed: int, parts: list[dict] | None) -> Path:
    return finished_sac_run(root, name, seed, code_parts=parts)


def _part(start: int, end: int, code: str | None = None, commit: str | None = None) -> dict:
    return {"from_step": start, "to_step": end, "commit": commit, "dirty": None, "code": code, "known_from": "a log"}


def test_code_parts_json_is_read_as_the_runs_code_events(tmp_path):
    """Each part counts as a ``kind: code`` event: a part with no recorded commit is known by its ``code``, parts
    with the same ``code`` are one version, a recorded commit is the commit; no file: nothing recorded."""
    two = _tiny_run(
        tmp_path, "two", 0, [_part(0, 100, "old code"), _part(100, 150, "old code"), _part(150, 200, "new")]
    )
    one = _tiny_run(tmp_path, "one", 1, [_part(0, 100, "old code"), _part(100, 200, "old code")])
    commit = _tiny_run(tmp_path, "commit", 2, [_part(0, 100, commit="c0ffee12"), _part(100, 200, "the fix")])
    bare = _tiny_run(tmp_path, "bare", 3, None)
    assert load_run(two).commits == ["old code", "new"] and load_run(two).mixed_code
    assert load_run(one).commits == ["old code"] and not load_run(one).mixed_code
    assert load_run(commit).commits == ["c0ffee12", "the fix"] and load_run(commit).mixed_code
    assert load_run(bare).commits == [] and not load_run(bare).mixed_code
    for broken in ("{", json.dumps({"parts": []}), json.dumps({"parts": [{"from_step": 0, "code": "x"}]})):
        (bare / "code_parts.json").write_text(broken)
        with pytest.raises(ReportError, match="code_parts.json"):
            read_code_parts(bare)


def test_a_run_of_two_code_versions_in_code_parts_json_is_left_out_of_every_cell(tmp_path, capsys):
    root = tmp_path / "runs"
    for seed in (0, 1, 2):
        _tiny_run(root, f"sac_{seed}", seed, None)
    _tiny_run(root, "sac_3", 3, [_part(0, 100, "without the fix"), _part(100, 200, "with the fix")])
    written = make_report([root], tmp_path / "report", figures=False)
    readme = written["README.md"].read_text()
    assert "sac_3" in capsys.readouterr().err and "sac_3" in readme.split("more than one commit")[1]
    assert "sac_3" not in readme.split("Left out")[0]
    (row,) = rows(written["table1.csv"])
    assert row["seeds"] == "3" and close(float(row["mean"]), np.mean([20.0, 21.0, 22.0]))


def test_the_committed_walker2d_runs_are_each_on_one_code_version():
    """cspc_reference_walker2d_seed3 was made again on one commit (its earlier run had parts on code before and
    after the end-of-turn budget fix; git keeps it): every Walker2d run the reports count is on one code version,
    and the reports that hold Walker2d count all of its CSPC-ref v1 seeds."""
    path = "results/study-mujoco/walker2d/cspc_reference_walker2d_seed3"
    again = run(path)
    assert not again.mixed_code and len(again.commits) == 1 and not (ROOT / path / "code_parts.json").exists()
    assert not any(r.mixed_code for r in find_runs([ROOT / "results/study-mujoco/walker2d"]))
    for report in (RESULTS / f"study-mujoco/{r}/report" for r in ("walker2d", "ablations/walker2d", ".")):
        assert path in listed_runs(report), report


def test_every_committed_run_that_records_its_code_ran_on_one_clean_commit():
    """A run that records its code (``summary.json``'s ``code``, from the commit record on) is committed only when
    all of it ran on one commit with no uncommitted change: one ``code_parts`` entry, ``dirty`` false, the events'
    commits that one. The re-runs held in ``results/study-mujoco/incoming/`` (no report reads them yet) also have
    the held-out score they were made for."""
    recorded = [p.parent for p in RESULTS.glob("**/summary.json") if "code" in json.loads(p.read_text())]
    assert recorded
    for path in recorded:
        r = load_run(path)
        code = r.summary["code"]
        assert code["dirty"] is False and len(r.summary["code_parts"]) == 1, path
        assert r.commits == [code["commit"]] and not r.mixed_code, (path, r.commits)
    held = sorted(p.parent for p in (RESULTS / "study-mujoco/incoming").glob("*/*/summary.json"))
    for path in held:
        assert path in recorded and run(str(path.relative_to(ROOT))).summary.get("heldout"), path


# --- the figures the docs quote are the committed reports' ----------------------------------------------------

NUMBER = r"[+-]?\d+(?:\.\d+)?"
# a difference with its two 95% intervals, as the docs quote it: "-96.7 (bootstrap CI [-380.0, +186.7], Welch
# [-623.5, +430.1])", "-35.7 [-311.7, +195.1] [-529.8, +458.5]", "+24.1 ([+0.1, +67.3], Welch [-69.3, +117.5])",
# "-258.4, bootstrap [-418.0, -101.7], Welch [-548.5, +31.8]", "-440.9 on Ant ([-1156.6, +254.9], [-1864.8, +982.9])",
# "+836.8 on the final return (bootstrap [+98.5, +1732.3], Welch [-887.8, +2561.3])"
QUOTED_DIFF = re.compile(
    rf"({NUMBER}),?(?: on (?:[A-Z][\w-]*|the [a-z-]+(?: [a-z-]+)?))? \(?(?:bootstrap )?(?:CI )?\[({NUMBER}), ({NUMBER})\],? (?:Welch(?: t)? )?(?:CI )?"
    rf"\[({NUMBER}), ({NUMBER})\]"
)
DIFF_COLUMNS = ("diff", "diff_low", "diff_high", "welch_low", "welch_high")


def result_docs() -> list[Path]:
    """The docs that state results in prose: the front README, the docs site's pages and every README under
    results/ but a rendered report's own."""
    readmes = [p for p in RESULTS.glob("**/README.md") if p.parent.name != "report"]
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted(readmes)]


def prose(doc: Path) -> str:
    """The doc's text with every run of whitespace one space, so that a figure the doc wraps across lines is read
    as one."""
    return " ".join(doc.read_text().split())


def off_report_diffs() -> list[tuple[float, ...]]:
    """The differences the study README computes outside any report, by the report's own function on the runs'
    ``summary.json`` scores (every run of them ends at its budget): C3SAC minus 3SAC on Swimmer and on Walker2d,
    best and final; SAC alone on the paper's Ant (``chdrl/AntPaper-v5``) minus SAC alone on Ant-v5's defaults,
    best, final and the held-out best and final."""
    from chdrl.lab.report.stats import improvement

    def summaries(folder: str, run: str) -> list[dict]:
        return [
            json.loads((RESULTS / f"study-mujoco/{folder}/{run}_seed{s}/summary.json").read_text()) for s in range(3)
        ]

    def diff(a: list[float], b: list[float]) -> tuple[float, ...]:
        d = improvement(a, b)
        return tuple(d[c] for c in DIFF_COLUMNS)

    out = []
    for env in ("swimmer", "walker2d"):
        c3sac, sac3 = summaries(f"ablations/{env}", f"c3sac_{env}"), summaries(f"ablations/{env}", f"3sac_{env}")
        for key in ("best_score", "final_score"):
            out.append(diff([s[key] for s in c3sac], [s[key] for s in sac3]))
    paper, v5 = summaries("ant_paperobs", "sac_ant_paperobs"), summaries("ant", "sac_ant")
    for get in (
        lambda s: s["best_score"],
        lambda s: s["final_score"],
        lambda s: s["heldout"]["best"],
        lambda s: s["heldout"]["final"],
    ):
        out.append(diff([get(s) for s in paper], [get(s) for s in v5]))
    return out


def test_every_difference_the_docs_quote_with_its_intervals_is_a_committed_reports():
    """A difference quoted with its bootstrap and Welch intervals in the docs (the study README's verdicts, the
    paper-budget verdict, docs/results.md, README.md) is, to the 0.1 printed, a row of a committed report's
    ``comparison.csv`` or ``ablations.csv`` (or one of the few the study README computes outside a report,
    recomputed here). A report rendered again after new runs leaves a stale quote failing here, by file and
    figures."""
    known = off_report_diffs()
    for table in ("comparison.csv", "ablations.csv"):
        for path in RESULTS.glob(f"**/report/{table}"):
            known += [tuple(float(r[c]) for c in DIFF_COLUMNS) for r in rows(path) if r["welch_low"]]
    quoted, stale = 0, []
    for doc in result_docs():
        for q in QUOTED_DIFF.findall(prose(doc)):
            quoted += 1
            figures = tuple(map(float, q))
            if not any(all(abs(a - b) <= 0.05 + 1e-9 for a, b in zip(figures, k)) for k in known):
                stale.append(f"{doc.relative_to(ROOT)}: {q[0]} [{q[1]}, {q[2]}] [{q[3]}, {q[4]}]")
    assert quoted > 50  # the pattern still reads the docs' form
    assert not stale, "quoted in the docs but in no committed report:\n" + "\n".join(stale)


QUOTED_MEAN_STD = re.compile(r"(?<![\d.])(-?\d+(?:\.\d+)?) ± (\d+(?:\.\d+)?)")


def test_every_mean_and_std_the_docs_quote_is_a_committed_reports_or_the_papers():
    """A "mean ± std" in the docs is, to its printed digits, a (mean, std) of a committed report (``table1.csv``,
    or a figure and its std in ``figures.csv``) or one of the paper's Table 1 (``chdrl.lab.report.paper``)."""
    from chdrl.lab.report.paper import TABLE1

    known = [pair for cells in TABLE1.values() for pair in cells.values()]
    for path in RESULTS.glob("**/table1.csv"):
        known += [(float(r["mean"]), float(r["std"])) for r in rows(path) if r["std"]]
    for path in RESULTS.glob("**/figures.csv"):
        known += [(float(r[m]), float(r[f"{m}_std"])) for r in rows(path) for m in METRICS if r[f"{m}_std"]]
    quoted, stale = 0, []
    for doc in result_docs():
        for mean, std in QUOTED_MEAN_STD.findall(prose(doc)):
            quoted += 1
            digits = len(mean.partition(".")[2])
            tol = 0.5 * 10**-digits + 1e-9
            if not any(abs(float(mean) - a) <= tol and abs(float(std) - b) <= tol for a, b in known):
                stale.append(f"{doc.relative_to(ROOT)}: {mean} ± {std}")
    assert quoted > 50  # the pattern still reads the docs' form
    assert not stale, "quoted in the docs but in no committed report nor the paper:\n" + "\n".join(stale)


PER_RUN_HEADER = "| run | final / best | final-k | held-out final / best | elite |"


def per_run_tables() -> list[tuple[Path, list[dict[str, str]]]]:
    """Each per-run table of the results READMEs (written by hand from the runs' ``summary.json``): its README
    and its rows, keyed by column."""
    out = []
    for doc in result_docs():
        lines = doc.read_text().splitlines()
        for i, line in enumerate(lines):
            if line.startswith(PER_RUN_HEADER):
                head = [c.strip() for c in line.strip("|").split("|")]
                body = list(takewhile(lambda r: r.startswith("|"), lines[i + 2 :]))
                out.append((doc, [dict(zip(head, (c.strip() for c in r.strip("|").split("|")))) for r in body]))
    return out


def test_every_per_run_table_in_the_docs_is_its_runs_summary():
    """The per-run tables of the results READMEs (final and best, final-k, the held-out scores and the best
    policy's step, the elite, transfers, re-injections, local share, wall time, CPU and commit) say what each
    run's ``summary.json`` says, to the digits printed."""
    tables = per_run_tables()
    assert tables and all(rows_ for _, rows_ in tables)
    for doc, table in tables:
        for row in table:
            name = row["run"].strip("`")
            (folder,) = [p.parent for p in doc.parent.glob(f"**/{name}/summary.json")]
            s = json.loads((folder / "summary.json").read_text())
            h, where = s["heldout"], f"{doc.relative_to(ROOT)}: {name}"
            assert row["final / best"] == f"{s['final_score']:.1f} / {s['best_score']:.1f}", where
            assert row["final-k"] == f"{s['final_k']:.1f}", where
            assert row["held-out final / best"] == f"{h['final']:.1f} / {h['best']:.1f} (best at {h['best_step']})"
            pool = len(s["final_scores"]) > 1  # a pool of agents; one agent alone has no elite or transfers
            assert row["elite"] == (s["elite_agent"] if pool else "-"), where
            assert row["transfers"] == (str(s["transfers"]) if pool else "-"), where
            assert row["re-injections"] == (str(s["reinjections"]) if pool else "-"), where
            assert row["local share"] == (f"{s['local_fraction']:.0%}" if pool else "-"), where
            assert row["wall time (s)"] == str(round(s["wall_time_s"])), where
            m = s["machine"]
            assert row["CPU"].startswith(m["cpu"]) and f"; {m['cpu_capability']})" in row["CPU"], where
            if "cpu_family" in m:
                assert f"family {m['cpu_family']}, model {m['cpu_model_number']};" in row["CPU"], where
            assert s["code"]["commit"].startswith(row["commit"]), where
