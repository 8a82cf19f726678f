"""The report's tables, every method of an env compared at the same summed-step budget.

* Table 1: max average return (highest evaluation score reached), mean +- std over seeds.
* Table 2: the elite agent of each cooperative run (best final score, at the run's own end), set beside the
  paper's Table 2 for the envs it has.
* IQM: rliable's interquartile mean with a stratified bootstrap CI, per env, and over all envs of a
  method on normalised scores.
* Comparison: each cooperative method (CSPC) minus the best single-agent method of its env, on two figures:
  the max average return (Table 1's, the paper's comparison) and the final average return (the last
  evaluation by the budget: where a run ends up); bootstrap 95% CI over seeds and Welch's t interval beside it,
  the probability of improvement, and the verdict both support (ahead / behind only when both exclude 0, else
  level; 'too few seeds', and no verdict, where a side has under 3 seeds).
* Cooperation: per cooperative run, how its agents worked together: the transfers fired per pair, how often
  each agent held the pool's best score, each agent's best score, the local memory's fraction of the global
  agent's batches and each agent's mean share of the local memory (from its diagnostics, when it wrote them).
* Figures: every figure of :data:`METRICS` per method and env, the unbiased ones (held-out, final-k, common
  grid) beside the max average return, and the evaluation steps a run spent on its scorings.
* Ablations and variants: the full method (CSPC) minus each other cooperative method of its env (the ablations
  CSPC-LM, CSPC-CE, 3SAC, ...: what the part one removes is worth there; the variant CSPC-ref: what the reference
  code's keys change), with the same CI and verdict.

The budget of an env is the smallest final summed step among its runs; a run that went further is
scored on its evaluations up to that budget only. Normalised scores (IQM over envs, performance
profiles) are min-max per env: 0 is the lowest evaluation score any run of the env recorded up to the
budget (in practice an untrained policy's), 1 the best max average return any run of it reached; envs
listed in ``references.json`` are normalised by fixed references instead (a random policy's held-out
return, the paper's SAC score).

A damaged run (``--allow-damaged``) counts in no figure; every table marks the damaged runs it would have held
(:mod:`chdrl.lab.report.damaged`).
"""

from __future__ import annotations

import csv
import io
import json
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

import numpy as np

import chdrl.lab.report.damaged as dmg
import chdrl.lab.report.paper as published
import chdrl.lab.report.stats as stats
from chdrl.core.curves import capped
from chdrl.lab.report.damaged import Damaged
from chdrl.lab.report.runs import RunRecord, read_curve

NORMALISATION = (
    "by fixed references where the env has them (chdrl/lab/report/references.json): 0 = a uniformly random "
    "policy's mean return on the held-out start states, 1 = the paper's SAC score for the env (a -v2 figure "
    "at 1e6 steps, its Table 1); elsewhere min-max per env: 0 = the lowest evaluation score any run "
    "of the env recorded up to the env's budget, 1 = the best max average return any run of it reached by it"
)
REFERENCES = Path(__file__).with_name("references.json")


def references() -> dict[str, dict]:
    """The fixed references per env: ``random`` and ``still`` (measured, with the command in the file) and
    ``paper_sac``."""
    return json.loads(REFERENCES.read_text())["envs"] if REFERENCES.is_file() else {}


def references_sentence(envs) -> str:
    """The fixed references of ``envs`` on the held-out start states, as a sentence to read the figures by
    ('' when none of them has any)."""
    refs = references()
    parts = [
        f"{env} random {refs[env]['random']:.1f}, still {refs[env]['still']:.1f}"
        for env in envs
        if "still" in refs.get(env, {})
    ]
    if not parts:
        return ""
    return (
        "Two policies that learn nothing, scored on the held-out start states (chdrl/lab/report/references.json): "
        "uniformly random actions, and 'still', the middle of the action box at every step (where an env pays "
        "for staying healthy, standing still): " + "; ".join(parts) + ".\n"
    )


def group(runs: list[RunRecord]) -> dict[tuple[str, str], list[RunRecord]]:
    out = defaultdict(list)
    for run in runs:
        out[(run.method, run.env)].append(run)
    return {k: sorted(v, key=lambda r: r.seed) for k, v in sorted(out.items())}


def env_budgets(runs: list[RunRecord]) -> dict[str, int]:
    """Each env's common budget: the smallest summed-step count any of its runs reached."""
    out: dict[str, int] = {}
    for run in runs:
        out[run.env] = min(out.get(run.env, run.budget), run.budget)
    return dict(sorted(out.items()))


def steps_label(n: int) -> str:
    """300000 -> '3e5', 250000 -> '2.5e5', 110178 -> '110178', 2000 -> '2000'."""
    text = str(int(n))
    digits = text.rstrip("0")
    if n < 10_000 or len(text) - len(digits) < 3:
        return text
    mantissa = digits[0] + ("." + digits[1:] if len(digits) > 1 else "")
    return f"{mantissa}e{len(text) - 1}"


# the figures a comparison can be made on: Table 1's (the paper's), the end of the run's, and those that carry
# no selection bias: the held-out scores (chdrl/coop/heldout.py), final-k and the max on the env's common grid
METRICS = {
    "max": "max average return",
    "final": "final average return",
    "final_k": "final-k (last 3 scorings)",
    "common": "max average return on the common grid",
    "heldout_best": "held-out score of the best policy",
    "heldout_final": "held-out score of the final policy",
}
NOT_RECORDED = "not recorded"  # a held-out cell of runs that predate held-out scoring


def common_grid(runs: list[RunRecord], env: str, budget: int) -> list[int]:
    """The env's common grid: the scoring steps (by ``budget``) of its most sparsely scored run. Every run of the
    env is read there (its latest score at or before each step), so every method gets as many looks."""
    of_env = [r for r in runs if r.env == env]
    sparsest = min(of_env, key=lambda r: (len(r.pool_curve_to(budget)), r.method, r.seed))
    return [s for s, _ in sparsest.pool_curve_to(budget)]


def _heldout(run: RunRecord, which: str) -> float:
    h = run.heldout
    return float(h[which]) if h and h.get(which) is not None else float("nan")


def figures(members: list[RunRecord], budget: int, metric: str = "max", grid: list[int] | None = None) -> np.ndarray:
    """Per seed, one figure by ``budget`` (``METRICS``); the held-out ones are NaN where not recorded, and
    ``common`` needs the env's ``grid``."""
    if metric == "common":
        return np.array([r.max_on_grid(grid, budget) for r in members])
    if metric in ("heldout_best", "heldout_final"):
        return np.array([_heldout(r, metric.split("_")[1]) for r in members])
    get = {"max": RunRecord.max_average_return_at, "final": RunRecord.final_return_at, "final_k": RunRecord.final_k_at}[
        metric
    ]
    return np.array([get(r, budget) for r in members])


def figures_table(runs: list[RunRecord], damaged: list[Damaged] = ()) -> list[dict]:
    """Per (method, env): the mean and std over seeds of every figure of :data:`METRICS`, and the evaluation
    steps a run spent on the scorings that decided transfers and R_m (mean over the seeds that recorded them).

    Args:
        runs: the sound runs, the only ones any figure is computed from.
        damaged: the damaged runs left out; each row names its own (:data:`chdrl.lab.report.damaged.COLUMN`).

    Returns:
        One row per (method, env).
    """
    budgets, rows = env_budgets(runs), []
    grids = {env: common_grid(runs, env, b) for env, b in budgets.items()}
    for (method, env), members in group(runs).items():
        row = {"method": method, "env": env, "budget": budgets[env], "seeds": len(members)}
        for metric in METRICS:
            values = figures(members, budgets[env], metric, grids[env])
            recorded = values[~np.isnan(values)]
            row[metric] = float(recorded.mean()) if len(recorded) else None
            row[f"{metric}_std"] = float(recorded.std(ddof=1)) if len(recorded) > 1 else None
            row[f"{metric}_n"] = len(recorded)
        steps = [
            sum(r.summary["evaluation_steps"].values())
            for r in members
            if r.summary and r.summary.get("evaluation_steps")
        ]
        row["evaluation_steps"] = float(np.mean(steps)) if steps else None
        rows.append(row)
    return dmg.marked_rows(rows, damaged, lambda r: dmg.of(damaged, r["method"], r["env"]))


def figures_markdown(rows: list[dict], damaged: list[Damaged] = ()) -> str:
    """The figures table; each cell that leaves out a damaged run says so, and a footnote names them."""
    heads = " | ".join(METRICS.values())
    lines = [f"| method | env | budget | {heads} | evaluation steps |", "| --- " * (len(METRICS) + 4) + "|"]
    for r in rows:
        cells, left_out = [], len(dmg.of(damaged, r["method"], r["env"]))
        for metric in METRICS:
            if r[metric] is None:
                cells.append(NOT_RECORDED + dmg.note(left_out))
                continue
            spread = f" ± {r[f'{metric}_std']:.1f}" if r[f"{metric}_std"] is not None else ""
            cells.append(f"{r[metric]:.1f}{spread} (n={r[f'{metric}_n']}{dmg.mark(left_out)})")
        steps = NOT_RECORDED if r["evaluation_steps"] is None else f"{r['evaluation_steps']:.0f}"
        lines.append(
            f"| {r['method']} | {r['env']} | {steps_label(r['budget'])} | "
            + " | ".join(cells)
            + f" | {steps}{dmg.note(left_out)} |"
        )
    return "\n".join(lines) + "\n" + dmg.footnote(damaged)


def _is_cooperative(members: list[RunRecord]) -> bool:
    return all(r.cooperative for r in members)


def table1(runs: list[RunRecord], damaged: list[Damaged] = ()) -> list[dict]:
    """Table 1: per (method, env), the max average return at the env's budget, mean and std over seeds.

    Args:
        runs: the sound runs, the only ones any figure is computed from.
        damaged: the damaged runs left out; each row names its own (:data:`chdrl.lab.report.damaged.COLUMN`).

    Returns:
        One row per (method, env).
    """
    budgets, rows = env_budgets(runs), []
    for (method, env), members in group(runs).items():
        values = figures(members, budgets[env])
        rows.append(
            {
                "method": method,
                "env": env,
                "budget": budgets[env],
                "seeds": len(values),
                "mean": float(values.mean()),
                "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
            }
        )
    return dmg.marked_rows(rows, damaged, lambda r: dmg.of(damaged, r["method"], r["env"]))


def table2(runs: list[RunRecord], damaged: list[Damaged] = ()) -> list[dict]:
    """Table 2: each cooperative run's elite agent and every agent's final score.

    Args:
        runs: the sound runs.
        damaged: the damaged cooperative runs: each has its row, its elite agent
            :data:`chdrl.lab.report.damaged.CELL` and no final scores.

    Returns:
        One row per cooperative run, by method, env and seed.
    """
    rows = [
        {
            "method": r.method,
            "env": r.env,
            "seed": r.seed,
            "elite_agent": r.elite_agent,
            # each agent's last score within the budget (the elite is chosen on the same capped curves)
            "final_scores": {a: round(c[-1][1], 1) for a, c in capped(r.curves, r.total_steps).items() if c},
        }
        for members in group(runs).values()
        for r in members
        if r.cooperative
    ]
    if not damaged:
        return rows
    rows = [{**r, dmg.COLUMN: ""} for r in rows]
    rows += [
        {"method": d.run.method, "env": d.run.env, "seed": d.run.seed, "elite_agent": dmg.CELL, "final_scores": {}}
        | {dmg.COLUMN: str(d.run.path)}
        for d in damaged
    ]
    return sorted(rows, key=lambda r: (r["method"], r["env"], r["seed"]))  # stable: the sound rows' order kept


def normalised(runs: list[RunRecord]) -> dict[tuple[str, str], np.ndarray]:
    """Each (method, env)'s per-seed figures at the env's budget, min-max normalised per env."""
    budgets, groups, refs = env_budgets(runs), group(runs), references()
    out = {}
    for env, budget in budgets.items():
        of_env = [r for r in runs if r.env == env]
        if env in refs:
            low, high = refs[env]["random"], refs[env]["paper_sac"]
        else:
            low = min(r.lowest_score_to(budget) for r in of_env)
            high = max(r.max_average_return_at(budget) for r in of_env)
        scale = high - low if high > low else 1.0
        for (method, e), members in groups.items():
            if e == env:
                out[(method, env)] = (figures(members, budget) - low) / scale
    return out


class OverEnvs(NamedTuple):
    """A method's figures over its envs: ``matrix`` is (seeds x envs) over ``envs``; ``left_out`` maps an env
    left out to its seed count."""

    envs: list[str]
    matrix: np.ndarray
    left_out: dict[str, int]


def method_matrices(runs: list[RunRecord]) -> dict[str, OverEnvs]:
    """Per method: a (seeds x envs) matrix of normalised figures. rliable needs as many runs per env, so an env
    with more seeds than the method's smallest count contributes its lowest seeds; an env with fewer than half
    the seeds of the method's best-covered env is left out (one seed of one env would otherwise cut every env
    to one seed, and the row to no CI)."""
    by_method: dict[str, dict[str, np.ndarray]] = defaultdict(dict)
    for (method, env), values in normalised(runs).items():
        by_method[method][env] = values
    out = {}
    for method, per_env in sorted(by_method.items()):
        most = max(len(v) for v in per_env.values())
        envs = sorted(e for e, v in per_env.items() if 2 * len(v) >= most)
        n = min(len(per_env[e]) for e in envs)
        out[method] = OverEnvs(
            envs,
            np.stack([per_env[e][:n] for e in envs], axis=1),
            {e: len(v) for e, v in sorted(per_env.items()) if e not in envs},
        )
    return out


def iqm(runs: list[RunRecord], damaged: list[Damaged] = ()) -> list[dict]:
    """rliable IQM of the max average return at the env's budget, 95% stratified percentile-bootstrap CI;
    for a method on several envs also one row over all its envs on normalised scores.

    Args:
        runs: the sound runs, the only ones any figure is computed from.
        damaged: the damaged runs left out; each row names its own (:data:`chdrl.lab.report.damaged.COLUMN`):
            those of its method and env, and over envs those of its method.

    Returns:
        One row per (method, env), then one per method over its envs.
    """
    budgets, rows = env_budgets(runs), []
    for (method, env), members in group(runs).items():
        values = figures(members, budgets[env])
        point, low, high = stats.iqm_ci(values.reshape(-1, 1))
        rows.append(
            {
                "method": method,
                "env": env,
                "budget": budgets[env],
                "seeds": len(values),
                "iqm": point,
                "ci_low": low,
                "ci_high": high,
                "left_out": "",
            }
        )
    for method, (envs, matrix, left_out) in method_matrices(runs).items():
        if len(envs) > 1:
            point, low, high = stats.iqm_ci(matrix)
            rows.append(
                {
                    "method": method,
                    "env": "all envs (normalised)",
                    "budget": "",
                    "seeds": matrix.shape[0],
                    "iqm": point,
                    "ci_low": low,
                    "ci_high": high,
                    "left_out": "; ".join(f"{e} ({k} seed{'s' * (k > 1)})" for e, k in left_out.items()),
                }
            )
    return dmg.marked_rows(rows, damaged, lambda r: dmg.of(damaged, r["method"], _env_of(r)))


def _env_of(row: dict) -> str | None:
    """A row's env, None for a row over all envs (normalised scores: its ``budget`` is '')."""
    return None if row["budget"] == "" else row["env"]


def _recorded(values: np.ndarray) -> np.ndarray:
    """The seeds that recorded the figure: a held-out score is NaN for a run that predates held-out scoring, and
    such a method is compared on its other seeds (the row's seed count says how many)."""
    return values[~np.isnan(values)]


def comparison(runs: list[RunRecord], metrics=tuple(METRICS), damaged: list[Damaged] = ()) -> list[dict]:
    """Per env and metric, each cooperative method minus the best single-agent method by that metric's mean
    (``max``: Table 1's max average return, the paper's comparison; ``final``: the last evaluation by the budget).

    Args:
        runs: the sound runs, the only ones any figure is computed from.
        metrics: the figures compared (keys of :data:`METRICS`).
        damaged: the damaged runs left out; each row names those of its two methods on its env
            (:data:`chdrl.lab.report.damaged.COLUMN`).

    Returns:
        One row per (metric, env, cooperative method).
    """
    budgets, groups, rows = env_budgets(runs), group(runs), []
    for metric in metrics:
        for env, budget in budgets.items():
            grid = common_grid(runs, env, budget)
            entries = {
                m: _recorded(figures(members, budget, metric, grid)) for (m, e), members in groups.items() if e == env
            }
            entries = {m: v for m, v in entries.items() if len(v)}
            coop = [m for (m, e), members in groups.items() if e == env and _is_cooperative(members) and m in entries]
            single = [
                m
                for (m, e), members in groups.items()
                if e == env and not any(r.cooperative for r in members) and m in entries
            ]
            if not coop or not single:
                continue
            best = max(single, key=lambda m: entries[m].mean())
            for method in coop:
                rows.append(
                    _difference(
                        entries[method],
                        entries[best],
                        metric=metric,
                        env=env,
                        budget=budget,
                        method=method,
                        best_single=best,
                        single_seeds=len(entries[best]),
                        single_mean=float(entries[best].mean()),
                    )
                )
    return dmg.marked_rows(
        rows, damaged, lambda r: dmg.of(damaged, r["method"], r["env"]) + dmg.of(damaged, r["best_single"], r["env"])
    )


def _difference(x: np.ndarray, y: np.ndarray, **fields) -> dict:
    """A comparison row: ``fields`` (who against whom, where), x's seeds and mean, mean(x) - mean(y) and
    P(X > Y) with their CIs, and the verdict the difference's CI supports."""
    keys = list(fields)
    head = keys[: keys.index("method") + 1]  # x's seeds and mean follow its name (the CSVs' column order)
    row = {
        **{k: fields[k] for k in head},
        "seeds": len(x),
        "mean": float(x.mean()),
        **{k: fields[k] for k in keys[len(head) :]},
        **stats.improvement(x, y),
    }
    return {
        **row,
        "verdict": verdict(
            (row["diff_low"], row["diff_high"]), (row["welch_low"], row["welch_high"]), seeds=(len(x), len(y))
        ),
    }


MIN_SEEDS = 3  # below it neither interval says much (a bootstrap over 1-2 seeds resamples them alone)
TOO_FEW = "too few seeds"
VERDICTS = (
    "Verdict: 'ahead' or 'behind' only when both intervals, the percentile bootstrap's and Welch's t, lie "
    "wholly on one side of 0, else 'level'; 'too few seeds' (no verdict) where a side has under 3 seeds."
)


def verdict(bootstrap: tuple[float, float], welch: tuple[float, float], seeds: tuple[int, int]) -> str:
    """What a difference's intervals support: 'ahead' (both wholly above 0), 'behind' (both below), else
    'level'; 'too few seeds' where a side has fewer than ``MIN_SEEDS`` seeds (no verdict)."""
    if min(seeds) < MIN_SEEDS:
        return TOO_FEW
    if bootstrap[0] > 0 and welch[0] > 0:
        return "ahead"
    if bootstrap[1] < 0 and welch[1] < 0:
        return "behind"
    return "level"


def ablations(
    runs: list[RunRecord], reference: str = "CSPC", metrics=tuple(METRICS), damaged: list[Damaged] = ()
) -> list[dict]:
    """Per env with ``reference`` and other cooperative methods, and per metric: ``reference`` minus each of them.

    Args:
        runs: the sound runs, the only ones any figure is computed from.
        reference: the full method.
        metrics: the figures compared (keys of :data:`METRICS`).
        damaged: the damaged runs left out; each row names those of its two methods on its env
            (:data:`chdrl.lab.report.damaged.COLUMN`).

    Returns:
        One row per (metric, env, other cooperative method).
    """
    budgets, groups, rows = env_budgets(runs), group(runs), []
    for metric in metrics:
        for env, budget in budgets.items():
            if (reference, env) not in groups:
                continue
            grid = common_grid(runs, env, budget)
            full = _recorded(figures(groups[(reference, env)], budget, metric, grid))
            if not len(full):
                continue
            for (method, e), members in groups.items():
                if e != env or method == reference or not _is_cooperative(members):
                    continue
                ablated = _recorded(figures(members, budget, metric, grid))
                if not len(ablated):
                    continue
                rows.append(
                    _difference(
                        full,
                        ablated,
                        metric=metric,
                        env=env,
                        budget=budget,
                        method=reference,
                        ablation=method,
                        ablation_seeds=len(ablated),
                        ablation_mean=float(ablated.mean()),
                    )
                )
    return dmg.marked_rows(
        rows, damaged, lambda r: dmg.of(damaged, r["method"], r["env"]) + dmg.of(damaged, r["ablation"], r["env"])
    )


def _last(path) -> float | None:
    rows = read_curve(path) if path.is_file() else []
    return rows[-1][1] if rows else None


def _mean(path) -> float | None:
    rows = read_curve(path) if path.is_file() else []
    return float(np.mean([v for _, v in rows])) if rows else None


def _sum(path) -> int | None:
    rows = read_curve(path) if path.is_file() else []
    return int(sum(v for _, v in rows)) if rows else None


def own_steps_alone(runs: list[RunRecord], run: RunRecord) -> tuple[int | None, float | None, int]:
    """The global agent's own env steps in a cooperative run (the sum of its training episodes' lengths) and the
    mean max average return of its agent run alone on the same env by that many steps (the single-agent runs whose
    one agent has the global agent's name), with how many such runs: what the global agent would have reached
    with its own share of the budget and no cooperation. None (and 0 runs) where a figure is missing."""
    if run.global_agent is None:
        return None, None, 0
    steps = _sum(run.path / "scalars" / run.global_agent / "train_length.csv")
    if steps is None:
        return None, None, 0
    alone = [
        r
        for r in runs
        if not r.cooperative and r.env == run.env and list(r.curves) == [run.global_agent] and r.pool_curve_to(steps)
    ]  # its agent alone, scored by then
    if not alone:
        return steps, None, 0
    return steps, float(np.mean([r.max_average_return_at(steps) for r in alone])), len(alone)


def cooperation(runs: list[RunRecord], damaged: list[Damaged] = ()) -> list[dict]:
    """Each cooperative run's cooperation in figures (scalars a run did not write: None).

    Args:
        runs: the sound runs, the only ones any figure is computed from.
        damaged: the damaged runs of the table (:func:`chdrl.lab.report.damaged.of_cooperation`): a cooperative
            one has its row, its transfers :data:`chdrl.lab.report.damaged.CELL` and no other figure; a sound
            row names the damaged single-agent runs its "its agent alone" figure leaves out.

    Returns:
        One row per cooperative run, by method, env and seed.
    """
    rows = []
    for run in sorted((r for r in runs if r.cooperative), key=lambda r: (r.method, r.env, r.seed)):
        fired: dict[str, int] = {}
        for e in run.transfers:
            pair = f"{e['src']}->{e['dst']}"
            fired[pair] = fired.get(pair, 0) + 1
        leads = dict.fromkeys(run.curves, 0)  # who holds the pool's best score at each scoring within the budget
        for step, latest in run.scorings():
            if run.total_steps is None or step <= run.total_steps:
                leads[max(latest, key=latest.get)] += 1
        within = capped(run.curves, run.total_steps)
        memory = run.path / "scalars" / "memory"
        steps, alone, n_alone = own_steps_alone(runs, run)
        rows.append(
            {
                "method": run.method,
                "env": run.env,
                "seed": run.seed,
                "transfers": len(run.transfers),
                "reinjections": len(run.reinjections),
                "fired": fired,
                "leads": leads,
                "best_scores": {a: max(v for _, v in c) for a, c in within.items() if c},
                "local_fraction": _last(memory / "local_fraction.csv"),
                "local_shares": {a: _mean(memory / f"local_share_{a}.csv") for a in run.curves},
                "global_agent": run.global_agent,
                "global_own_steps": steps,
                "alone_by_own_steps": alone,
                "alone_runs": n_alone,
            }
            | (
                {dmg.COLUMN: dmg.paths(dmg.alone_left_out(damaged, run) if steps is not None else [])}
                if damaged
                else {}
            )
        )
    blank = dict.fromkeys(rows[0] if rows else ()) | {k: {} for k in ("fired", "leads", "best_scores", "local_shares")}
    for d in dmg.of_pools(damaged):  # the sound rows' columns, in their order; no figure
        rows.append(
            blank
            | {"method": d.run.method, "env": d.run.env, "seed": d.run.seed, "transfers": dmg.CELL}
            | {dmg.COLUMN: str(d.run.path)}
        )
    return sorted(rows, key=lambda r: (r["method"], r["env"], r["seed"]))  # stable: the sound rows' order kept


def cooperation_csv_rows(rows: list[dict]) -> list[dict]:
    """The cooperation rows flattened for a CSV (dicts as 'key=value;...')."""

    def flat(d):
        return ";".join(f"{k}={'' if v is None else round(v, 4) if isinstance(v, float) else v}" for k, v in d.items())

    return [{**r, **{k: flat(r[k]) for k in ("fired", "leads", "best_scores", "local_shares")}} for r in rows]


def cooperation_markdown(rows: list[dict], damaged: list[Damaged] = ()) -> str:
    """The cooperation table: a damaged run's row says it is left out, a footnote names the damaged runs."""
    lines = [
        "| method | env | seed | transfers fired | scorings led | best scores | local fraction "
        "| mean share of local memory | global agent's own env steps | its agent alone by then |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        if r["transfers"] == dmg.CELL:
            lines.append(f"| {r['method']} | {r['env']} | {r['seed']} | {dmg.CELL} |" + " - |" * 6)
            continue
        fired = ", ".join(f"{k} {v}" for k, v in sorted(r["fired"].items())) or "none"
        leads = ", ".join(f"{a} {n}" for a, n in sorted(r["leads"].items(), key=lambda kv: -kv[1]))
        best = ", ".join(f"{a} {v:.1f}" for a, v in sorted(r["best_scores"].items()))
        frac = "-" if r["local_fraction"] is None else f"{r['local_fraction']:.3f}"
        shares = ", ".join(f"{a} {v:.2f}" for a, v in sorted(r["local_shares"].items()) if v is not None) or "-"
        own = "-" if r["global_own_steps"] is None else f"{r['global_agent']} {r['global_own_steps']}"
        left_out = len([p for p in (r.get(dmg.COLUMN) or "").split(";") if p])  # damaged runs of its agent alone
        alone = (
            "-" + dmg.note(left_out)
            if r["alone_by_own_steps"] is None
            else f"{r['alone_by_own_steps']:.1f} (n={r['alone_runs']}{dmg.mark(left_out)})"
        )
        if r.get("reinjections"):
            fired += f"; re-injections {r['reinjections']}"
        lines.append(
            f"| {r['method']} | {r['env']} | {r['seed']} | {r['transfers']}: {fired} | {leads} | {best} "
            f"| {frac} | {shares} | {own} | {alone} |"
        )
    return "\n".join(lines) + "\n" + dmg.footnote(damaged)


def warmup_agreement(runs: list[RunRecord], damaged: list[Damaged] = ()) -> list[dict]:
    """Each pair of cooperative runs of one env and seed whose warm-ups are the same code path (same agents,
    T_g and warm-up turns): do the global agent's warm-up training returns agree exactly, and its warm-up scores
    (where both score it alike)? Runs made on different CPU kinds are listed as such: they need not agree.

    Args:
        runs: the sound runs.
        damaged: the damaged runs of the check (:func:`chdrl.lab.report.damaged.of_warmup`): a pair with one
            has its row, not checked (its returns and scores :data:`chdrl.lab.report.damaged.CELL`, no verdict).

    Returns:
        One row per pair, by env, seed and method.
    """
    rows = []
    bad = {id(d.run) for d in damaged}
    coop = sorted(
        (r for r in [*runs, *(d.run for d in damaged)] if r.warmup_key() is not None),
        key=lambda r: (r.env, r.seed, r.method),
    )
    for i, a in enumerate(coop):
        for b in coop[i + 1 :]:
            if a.warmup_key() != b.warmup_key():
                continue
            pair = {
                "env": a.env,
                "seed": a.seed,
                "run_a": f"{a.method} ({a.path.name})",
                "run_b": f"{b.method} ({b.path.name})",
                "same_cpu": a.same_cpu_kind(b),  # None: not recorded
            }
            if id(a) in bad or id(b) in bad:  # its files are not read: no figure of a damaged run
                rows.append(
                    pair
                    | {
                        "train_returns": dmg.CELL,
                        "scores": dmg.CELL,
                        "agree": None,
                        dmg.COLUMN: dmg.paths(d for d in damaged if d.run is a or d.run is b),
                    }
                )
                continue
            train_a, train_b = a.warmup_rows("train_return"), b.warmup_rows("train_return")
            scores = (
                "differ by design (one scores sampled actions)"
                if a.sampled_global != b.sampled_global
                else "equal"
                if a.warmup_rows("eval_score") == b.warmup_rows("eval_score")
                else "DIFFER"
            )
            train = (
                f"equal ({len(train_a)} episodes)"
                if train_a == train_b and train_a
                else "not recorded"
                if not train_a or not train_b
                else "DIFFER"
            )
            rows.append(
                pair
                | {
                    "train_returns": train,
                    "scores": scores,
                    "agree": "DIFFER" not in (train, scores),
                }
                | ({dmg.COLUMN: ""} if damaged else {})
            )
    return rows


def warmup_markdown(rows: list[dict], damaged: list[Damaged] = ()) -> str:
    """The warm-up agreement check: a pair with a damaged run says it is not checked, a footnote names them."""
    lines = [
        "| env | seed | run | run | same CPU kind | warm-up training returns | warm-up scores | verdict |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        same = {None: "not recorded", True: "yes", False: "no"}[r["same_cpu"]]
        why = {None: " (a CPU kind not recorded: need not agree)", True: "", False: " (different CPU kinds: expected)"}
        verdict = (
            f"not checked: {dmg.CELL}"
            if r["agree"] is None
            else "agree"
            if r["agree"]
            else "DO NOT AGREE" + why[r["same_cpu"]]
        )
        lines.append(
            f"| {r['env']} | {r['seed']} | {r['run_a']} | {r['run_b']} | {same} "
            f"| {r['train_returns']} | {r['scores']} | {verdict} |"
        )
    return "\n".join(lines) + "\n" + dmg.footnote(damaged)


def to_csv(rows: list[dict]) -> str:
    if not rows:
        return ""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(dict.fromkeys(k for r in rows for k in r)))  # rows[0]'s, then any
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _table1_cell(row: dict, damaged: list[Damaged] = ()) -> str:
    """A Table 1 cell: mean ± std (no std below :data:`MIN_SEEDS` seeds) and n, with the damaged runs it leaves out."""
    left_out = dmg.mark(len(dmg.of(damaged, row["method"], row["env"])))
    spread = f" ± {row['std']:.1f}" if row["seeds"] >= MIN_SEEDS else ""
    return f"{row['mean']:.1f}{spread} (n={row['seeds']}{left_out})"


def table1_markdown(rows: list[dict], damaged: list[Damaged] = ()) -> str:
    """Table 1, a method per line and an env per column; a cell that leaves out a damaged run says so (a method
    whose every run of an env is damaged: '-' and that), and a footnote names the damaged runs."""
    budgets = {r["env"]: r["budget"] for r in rows}
    envs = sorted(budgets)
    methods = sorted({r["method"] for r in rows} | {d.run.method for d in damaged if d.run.env in budgets})
    cell = {(r["method"], r["env"]): _table1_cell(r, damaged) for r in rows}
    for d in damaged:
        key = (d.run.method, d.run.env)
        if key not in cell and d.run.env in budgets:
            cell[key] = "-" + dmg.note(len(dmg.of(damaged, *key)))
    lines = [
        "| method | " + " | ".join(f"{e} at {steps_label(budgets[e])} steps" for e in envs) + " |",
        "| --- |" + " --- |" * len(envs),
    ]
    lines += [f"| {m} | " + " | ".join(cell.get((m, e), "-") for e in envs) + " |" for m in methods]
    beside = table1_beside_paper_markdown(rows)
    return "\n".join(lines) + "\n" + ("\n" + beside if beside else "") + dmg.footnote(damaged)


def table1_beside_paper_markdown(rows: list[dict]) -> str:
    """Each Table 1 cell of an env the paper has, run here to the paper's budget, beside the paper's figure for
    the same method (:data:`chdrl.lab.report.paper.TABLE1`); '' where no env of ``rows`` is at the paper's budget
    (a shorter study is not set beside the paper's figures)."""
    rows = [r for r in rows if r.get("budget") == published.BUDGET.get(r["env"]) and r["method"] in published.COLUMN]
    if not rows:
        return ""
    lines = [
        "Beside the paper's Table 1 (mean ± std over its 5 seeds, on the mujoco-py -v2 task at the same budget). "
        "A -v2 task is not its -v5 task (-v5 runs on the mujoco bindings, with fixes to the models; Ant- and "
        "Humanoid-v2 under MuJoCo >= 2.0 have no contact forces in the observation and no contact cost), so the "
        "paper's figure is a scale, not a target:\n",
        "| env | budget (summed steps) | method | here | the paper's |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in sorted(rows, key=lambda r: (r["env"], r["method"])):
        column = published.COLUMN[r["method"]]
        mean, std = published.TABLE1[r["env"]][column]
        here = _table1_cell(r)
        task = r["env"].replace("-v5", "-v2")
        lines.append(
            f"| {r['env']} | {steps_label(r['budget'])} | {r['method']} | {here} | {column} {mean} ± {std} (n=5, {task}) |"
        )
    return "\n".join(lines) + "\n"


def table2_markdown(rows: list[dict], damaged: list[Damaged] = ()) -> str:
    """Table 2 and, for the envs the paper has, the elite agents beside the paper's; a damaged run's row and
    cell say it is left out, and a footnote names the damaged runs."""

    def scores(r):  # a damaged run's row: none
        return "-" if r["elite_agent"] == dmg.CELL else ", ".join(f"{a} {s}" for a, s in r["final_scores"].items())

    lines = ["| method | env | seed | elite agent | final scores |", "| --- | --- | --- | --- | --- |"]
    lines += [f"| {r['method']} | {r['env']} | {r['seed']} | {r['elite_agent']} | {scores(r)} |" for r in rows]
    beside = table2_beside_paper_markdown(rows)
    return "\n".join(lines) + "\n" + ("\n" + beside if beside else "") + dmg.footnote(damaged)


def table2_beside_paper(rows: list[dict]) -> list[dict]:
    """Per env of the paper's Table 2 and seed: the paper's elite agent and each cooperative method's here
    (``None`` where a method has no run of that seed, :data:`chdrl.lab.report.damaged.CELL` where its only run of
    it is damaged)."""
    out = []
    methods = sorted({r["method"] for r in rows})

    def bad(r):
        return r["elite_agent"] == dmg.CELL

    for env in sorted({r["env"] for r in rows} & set(published.TABLE2)):
        elite = {(r["method"], r["seed"]): r["elite_agent"].upper() for r in rows if r["env"] == env and not bad(r)}
        for r in rows:  # a damaged run's seed, where no sound run has it
            if r["env"] == env and bad(r):
                elite.setdefault((r["method"], r["seed"]), dmg.CELL)
        seeds = sorted({s for _, s in elite} | set(range(len(published.TABLE2[env]))))
        for seed in seeds:
            paper = published.TABLE2[env][seed] if seed < len(published.TABLE2[env]) else None
            out.append({"env": env, "seed": seed, "paper": paper, **{m: elite.get((m, seed)) for m in methods}})
    return out


def _elite_counts(names: list[str | None]) -> str:
    names = [n for n in names if n and n != dmg.CELL]  # a damaged run's seed: no elite
    counts = {n: names.count(n) for n in sorted(set(names))}
    return ", ".join(f"{n} {k}/{len(names)}" for n, k in counts.items()) or "-"


def table2_beside_paper_markdown(rows: list[dict]) -> str:
    beside = table2_beside_paper(rows)
    if not beside:
        return ""
    methods = [k for k in beside[0] if k not in ("env", "seed", "paper")]
    lines = [
        "Beside the paper's Table 2 (CSPC's elite agent per seed, -v2 tasks at 1e6 summed steps; '-': no run of "
        "that seed here):\n",
        "| env | seed | paper's CSPC | " + " | ".join(methods) + " |",
        "| --- | --- | --- |" + " --- |" * len(methods),
    ]
    for env in dict.fromkeys(r["env"] for r in beside):
        of_env = [r for r in beside if r["env"] == env]
        lines += [
            f"| {env} | {r['seed']} | {r['paper'] or '-'} | " + " | ".join(r[m] or "-" for m in methods) + " |"
            for r in of_env
        ]
        lines.append(
            f"| {env} | elites | {_elite_counts([r['paper'] for r in of_env])} | "
            + " | ".join(_elite_counts([r[m] for r in of_env]) for m in methods)
            + " |"
        )
    return "\n".join(lines) + "\n"


def iqm_markdown(rows: list[dict], damaged: list[Damaged] = ()) -> str:
    """The IQM table; a row that leaves out a damaged run says so by its seed count, a footnote names them."""
    lines = ["| method | env | budget (summed steps) | seeds | IQM | 95% CI |", "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        overall = r["budget"] == ""  # over all envs, on normalised scores
        budget, d = ("each env's", 3) if overall else (steps_label(r["budget"]), 1)
        ci = f"[{r['ci_low']:.{d}f}, {r['ci_high']:.{d}f}]" if r["seeds"] >= 2 else "no CI: one seed"
        seeds = f"{r['seeds']}{dmg.note(len(dmg.of(damaged, r['method'], _env_of(r))))}"
        lines.append(f"| {r['method']} | {r['env']} | {budget} | {seeds} | {r['iqm']:.{d}f} | {ci} |")
    notes = [
        f"{r['method']}'s row over envs leaves out {r['left_out']}: under half the seeds of its best-covered env."
        for r in rows
        if r.get("left_out")
    ]
    return "\n".join(lines) + "\n" + "".join(f"\n{n}\n" for n in notes) + dmg.footnote(damaged)


def _difference_markdown(
    rows: list[dict], other: tuple[str, str, str], header: str, damaged: list[Damaged] = ()
) -> str:
    """``other``: the row keys of the compared-against method's name, mean and seed count; ``damaged``: the
    table's damaged runs (each side's seed count says how many of its own it leaves out, a footnote names them)."""
    name, mean, seeds = other

    def left_out(method, env):
        return dmg.mark(len(dmg.of(damaged, method, env)))

    lines = [
        f"| figure | env | budget (summed steps) | method | {header} | difference [bootstrap 95% CI] "
        "[Welch t 95% CI] | P(improvement) (95% CI) | verdict |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    lines += [
        f"| {METRICS[r['metric']]} | {r['env']} | {steps_label(r['budget'])} | "
        f"{r['method']} {r['mean']:.1f} (n={r['seeds']}{left_out(r['method'], r['env'])}) | "
        f"{r[name]} {r[mean]:.1f} (n={r[seeds]}{left_out(r[name], r['env'])}) | {_with_ci(r)} | {r['verdict']} |"
        for r in rows
    ]
    return "\n".join(lines) + "\n" + dmg.footnote(damaged)


def _with_ci(r: dict) -> str:
    """A row's difference and P(improvement) cells: with their CIs (bootstrap, then Welch t), or without where too
    few seeds leave no verdict."""
    if r["verdict"] == TOO_FEW:
        return f"{r['diff']:+.1f} (no CI: too few seeds) | {r['p_improve']:.2f}"
    return (
        f"{r['diff']:+.1f} [{r['diff_low']:+.1f}, {r['diff_high']:+.1f}] "
        f"[{r['welch_low']:+.1f}, {r['welch_high']:+.1f}] | "
        f"{r['p_improve']:.2f} [{r['p_low']:.2f}, {r['p_high']:.2f}]"
    )


def comparison_markdown(rows: list[dict], damaged: list[Damaged] = ()) -> str:
    """The comparison with the best single agent (``damaged``: its damaged runs, marked and named)."""
    return _difference_markdown(rows, ("best_single", "single_mean", "single_seeds"), "best single agent", damaged)


def ablations_markdown(rows: list[dict], damaged: list[Damaged] = ()) -> str:
    """The comparison with each ablation or variant (``damaged``: its damaged runs, marked and named)."""
    return _difference_markdown(rows, ("ablation", "ablation_mean", "ablation_seeds"), "ablation", damaged)


def verdict_sentences(rows: list[dict], damaged: list[Damaged] = ()) -> str:
    """One plain sentence per comparison row: is the cooperative method ahead of the best single agent?
    (``damaged``: the comparison's damaged runs; a sentence says how many of its two methods' it leaves out.)"""
    said = {
        "ahead": "is ahead of",
        "behind": "is behind",
        "level": "is level, within its CIs, with",
        TOO_FEW: "is not compared (too few seeds on a side: under 3) with",
    }

    def why(r):
        ci = (
            ""
            if r["verdict"] == TOO_FEW
            else (
                f"95% CIs: bootstrap [{r['diff_low']:+.1f}, {r['diff_high']:+.1f}], "
                f"Welch t [{r['welch_low']:+.1f}, {r['welch_high']:+.1f}]; "
            )
        )
        left_out = len(dmg.of(damaged, r["method"], r["env"]) + dmg.of(damaged, r["best_single"], r["env"]))
        return f"({ci}n = {r['seeds']} and {r['single_seeds']} seeds{dmg.mark(left_out)})"

    return (
        "\n".join(
            f"- **{r['env']}**, {METRICS[r['metric']]}: {r['method']} {said[r['verdict']]} the best "
            f"single agent ({r['best_single']}) at {steps_label(r['budget'])} summed steps: {r['diff']:+.1f} "
            f"{why(r)}."
            for r in rows
        )
        + "\n"
    )
