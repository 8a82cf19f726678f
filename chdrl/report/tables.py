"""The paper's tables: Table 1 (max average return, mean +- std over seeds), Table 2 (elite agent per seed),
and the interquartile mean with a bootstrap confidence interval (scipy)."""

from __future__ import annotations

import csv
import io
from collections import defaultdict

import numpy as np
from scipy import stats

from chdrl.report.runs import RunRecord


def group(runs: list[RunRecord]) -> dict[tuple[str, str], list[RunRecord]]:
    out = defaultdict(list)
    for run in runs:
        out[(run.method, run.env)].append(run)
    return {k: sorted(v, key=lambda r: r.seed) for k, v in sorted(out.items())}


def table1(runs: list[RunRecord]) -> list[dict]:
    rows = []
    for (method, env), members in group(runs).items():
        values = np.array([r.max_average_return for r in members])
        rows.append({"method": method, "env": env, "seeds": len(values), "mean": float(values.mean()),
                     "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0})
    return rows


def table2(runs: list[RunRecord]) -> list[dict]:
    return [{"method": r.method, "env": r.env, "seed": r.seed, "elite_agent": r.elite_agent,
             "final_scores": {a: round(c[-1][1], 1) for a, c in r.curves.items()}}
            for members in group(runs).values() for r in members if r.cooperative]


def iqm(runs: list[RunRecord], confidence: float = 0.95, resamples: int = 2000, seed: int = 0) -> list[dict]:
    """IQM (25% trimmed mean) of the max average return over seeds, percentile-bootstrap CI."""
    rows = []
    for (method, env), members in group(runs).items():
        values = np.array([r.max_average_return for r in members])
        point = float(stats.trim_mean(values, 0.25))
        if len(values) > 1 and np.ptp(values) > 0:
            ci = stats.bootstrap((values,), lambda x, axis: stats.trim_mean(x, 0.25, axis=axis),
                                 confidence_level=confidence, n_resamples=resamples, method="percentile",
                                 rng=np.random.default_rng(seed)).confidence_interval
            low, high = float(ci.low), float(ci.high)
        else:
            low = high = point
        rows.append({"method": method, "env": env, "seeds": len(values), "iqm": point, "ci_low": low, "ci_high": high})
    return rows


def to_csv(rows: list[dict]) -> str:
    if not rows:
        return ""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def table1_markdown(rows: list[dict]) -> str:
    envs = sorted({r["env"] for r in rows})
    methods = sorted({r["method"] for r in rows})
    cell = {(r["method"], r["env"]): f"{r['mean']:.1f} ± {r['std']:.1f} (n={r['seeds']})" for r in rows}
    lines = ["| method | " + " | ".join(envs) + " |", "| --- |" + " --- |" * len(envs)]
    lines += [f"| {m} | " + " | ".join(cell.get((m, e), "-") for e in envs) + " |" for m in methods]
    return "\n".join(lines) + "\n"


def table2_markdown(rows: list[dict]) -> str:
    lines = ["| method | env | seed | elite agent | final scores |", "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['method']} | {r['env']} | {r['seed']} | {r['elite_agent']} | "
              + ", ".join(f"{a} {s}" for a, s in r["final_scores"].items()) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def iqm_markdown(rows: list[dict]) -> str:
    lines = ["| method | env | seeds | IQM | 95% CI |", "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['method']} | {r['env']} | {r['seeds']} | {r['iqm']:.1f} | [{r['ci_low']:.1f}, {r['ci_high']:.1f}] |"
              for r in rows]
    return "\n".join(lines) + "\n"
