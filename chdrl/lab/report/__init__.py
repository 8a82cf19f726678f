"""``chdrl report RUN_DIR... --out DIR``: the paper's Table 1 / Table 2, CSPC against the best single agent
(with the verdict its CI supports), CSPC against its ablations where a report holds them, how each cooperative
run's agents worked together, rliable's IQM and performance profile, learning curves, each cooperative run's
agents and diagnostics; every env's methods at one summed-step budget.

Only finished runs (with a ``summary.json``) are reported unless ``include_unfinished``; unfinished ones
are listed as left out, so the report of a study folder can be rendered at any time on what is done.
An included unfinished run (e.g. one stopped by hand) counts with the summed steps of its last evaluation.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

import chdrl.lab.report.damaged as dmg
import chdrl.lab.report.stats as stats
from chdrl.lab.report.damaged import Damaged
from chdrl.lab.report.plots import plot_agents, plot_diagnostics, plot_methods, plot_profiles
from chdrl.lab.report.runs import ReportError, RunRecord, find_runs, load_run
from chdrl.lab.report.tables import (
    NORMALISATION,
    VERDICTS,
    ablations,
    ablations_markdown,
    comparison,
    comparison_markdown,
    cooperation,
    cooperation_csv_rows,
    cooperation_markdown,
    env_budgets,
    figures_markdown,
    figures_table,
    iqm,
    iqm_markdown,
    references_sentence,
    steps_label,
    table1,
    table1_markdown,
    table2,
    table2_markdown,
    to_csv,
    verdict_sentences,
    warmup_agreement,
    warmup_markdown,
)


def _run_line(run: RunRecord, budgets: dict[str, int]) -> str:
    line = f"- `{run.path}` ({run.method}, {run.env}, seed {run.seed}, {steps_label(run.budget)} summed steps"
    if not run.finished:
        line += ", unfinished"
    if run.wall_time_s is not None:
        line += f", {run.wall_time_s:.0f} s of wall time"
    if run.cpu:
        line += f", {run.cpu}"
    if run.commits:
        worded = any(c and not _is_hash(c.removesuffix("+dirty")) for c in run.commits)
        line += (", code " if worded else ", commit ") + " then ".join(_short(c) for c in run.commits)
    if run.budget > budgets[run.env]:
        line += f"; scored up to {steps_label(budgets[run.env])}"
    return line + ")"


def cpu_kinds(runs: list[RunRecord]) -> str:
    """Per env, the CPU kinds its runs were finished on, with how many runs each ('not recorded': no machine)."""
    out = []
    for env in sorted({r.env for r in runs}):
        counts: dict[str, int] = {}
        for r in runs:
            if r.env == env:
                counts[r.cpu or "not recorded"] = counts.get(r.cpu or "not recorded", 0) + 1
        out.append(f"{env}: " + ", ".join(f"{k} {n} run{'s' if n > 1 else ''}" for k, n in sorted(counts.items())))
    return "; ".join(out)


def _is_hash(code: str) -> bool:
    return bool(code) and all(ch in "0123456789abcdef" for ch in code)


def _short(code: str | None) -> str:
    """A commit as a short hash (and ``+dirty``, a part made on a dirty tree); a code version named in words (a
    run's ``code_parts.json``) whole."""
    if code is None:
        return "unknown"
    base = code.removesuffix("+dirty")
    return (base[:10] if _is_hash(base) else base) + code[len(base) :]


def _draw_figures(runs: list[RunRecord], out: Path) -> dict[str, Path]:
    """Every PNG of the report, by file name: the learning curves per env, each cooperative run's agents and
    diagnostics, the performance profile."""
    drawn = {path.name: path for path in plot_methods(runs, out)}
    for run in runs:
        if run.cooperative:
            for path in (plot_agents(run, out), plot_diagnostics(run, out)):  # no diagnostics: None
                if path is not None:
                    drawn[path.name] = path
    path = plot_profiles(runs, out)
    drawn[path.name] = path
    return drawn


def make_report(
    paths,
    out: str | Path,
    command: str | None = None,
    include_unfinished: bool = False,
    allow_damaged: bool = False,
    figures: bool = True,
) -> dict[str, Path]:
    """Render the report of the runs in ``paths`` into ``out``; returns the files written by name.

    Args:
        paths: run directories, or folders holding them.
        out: the report's folder (made if needed).
        command: the command line to print in the report (default: the equivalent ``chdrl report``).
        include_unfinished: report runs without a ``summary.json`` too, at their last scoring.
        allow_damaged: render even when a run's files are damaged (:meth:`RunRecord.damage`); such a run is
            left out of every figure and listed as damaged, and every table that would have held it marks it
            (:mod:`chdrl.lab.report.damaged`). Without it a damaged run is a ReportError.
        figures: draw the PNG figures (learning curves, each cooperative run's agents and diagnostics, the
            performance profile); False writes the tables and the README only, and the README says so
            (drawing is most of a small report's time).

    Returns:
        ``{file name: path}`` of every file written.
    """
    skipped: list[str] = []
    found = find_runs(paths, on_skip=skipped.append)
    damaged = [(r, r.damage()) for r in found]
    damaged = [(r, why) for r, why in damaged if why]
    for run, why in damaged:
        print(f"chdrl report: damaged run '{run.path}': {why}", file=sys.stderr)
    if damaged and not allow_damaged:
        raise ReportError(
            f"{len(damaged)} run(s) with damaged files (listed above; first: {damaged[0][1]}); "
            f"restore them from git or the run, or render without them: --allow-damaged"
        )
    found = [r for r in found if all(r is not x for x, _ in damaged)]
    if not found and skipped:  # nothing readable: the reason, in one line
        raise ReportError(
            skipped[0] if len(skipped) == 1 else f"no run could be read ({len(skipped)} runs): {skipped[0]}; ..."
        )
    for message in skipped:  # the rest still renders
        print(f"chdrl report: skipping a run: {message}", file=sys.stderr)
    runs = [r for r in found if r.finished or include_unfinished]
    unfinished = [r for r in found if r not in runs]
    # a run whose parts ran on different code computes neither version's curve: it is left out of every cell
    mixed = [r for r in runs if r.mixed_code]
    runs = [r for r in runs if not r.mixed_code]
    for r in mixed:
        print(
            f"chdrl report: leaving out '{r.path}': its parts ran on {len(r.commits)} commits "
            f"({', '.join(_short(c) for c in r.commits)}); make it again on one",
            file=sys.stderr,
        )
    if not runs:
        raise ReportError(
            f"no finished run (with a summary.json) in {', '.join(map(str, paths))}: "
            f"{len(unfinished)} unfinished"
            + (f", {len(mixed)} made on more than one commit" if mixed else "")
            + (f", {len(damaged)} damaged (--allow-damaged)" if damaged else "")
            + "; finish or resume them first"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    budgets = env_budgets(runs)
    # the damaged runs that would have counted, had they been sound; each table marks those it would have held
    left_out = [Damaged(r, why) for r, why in damaged if (r.finished or include_unfinished) and not r.mixed_code]
    of = {
        "all": left_out,
        "table2": dmg.of_pools(left_out),
        "comparison": dmg.of_comparison(runs, left_out),
        "ablations": dmg.of_ablations(runs, left_out),
        "cooperation": dmg.of_cooperation(runs, left_out),
        "warmup": dmg.of_warmup(runs, left_out),
    }
    t1, t2, t3 = table1(runs, of["all"]), table2(runs, of["table2"]), iqm(runs, of["all"])
    cmp, abl = comparison(runs, damaged=of["comparison"]), ablations(runs, damaged=of["ablations"])
    figs, warm = figures_table(runs, of["all"]), warmup_agreement(runs, of["warmup"])
    files = {
        "table1.csv": to_csv(t1),
        "table1.md": table1_markdown(t1, of["all"]),
        "figures.csv": to_csv(figs),
        "figures.md": figures_markdown(figs, of["all"]),
        "table2.csv": to_csv(
            [{**r, "final_scores": ";".join(f"{a}={s}" for a, s in r["final_scores"].items())} for r in t2]
        ),
        "table2.md": table2_markdown(t2, of["table2"]),
        "iqm.csv": to_csv(t3),
        "iqm.md": iqm_markdown(t3, of["all"]),
        "comparison.csv": to_csv(cmp),
        "comparison.md": comparison_markdown(cmp, of["comparison"]),
    }
    if warm:
        files.update({"warmup.csv": to_csv(warm), "warmup.md": warmup_markdown(warm, of["warmup"])})
    if abl:
        files.update({"ablations.csv": to_csv(abl), "ablations.md": ablations_markdown(abl, of["ablations"])})
    coop = cooperation(runs, of["cooperation"])
    if coop:
        files.update(
            {
                "cooperation.csv": to_csv(cooperation_csv_rows(coop)),
                "cooperation.md": cooperation_markdown(coop, of["cooperation"]),
            }
        )
    written = {}
    for name, text in files.items():
        (out / name).write_text(text)
        written[name] = out / name
    if figures:
        written.update(_draw_figures(runs, out))
    command = command or "chdrl report " + " ".join(shlex.quote(str(p)) for p in paths) + f" --out {out}"
    ci = f"{stats.CONFIDENCE:.0%} CI, percentile bootstrap over seeds with {stats.RESAMPLES} resamples (rliable)"
    index = [f"# Report\n\nMade by `{command}` from {len(runs)} runs:\n"]
    index += [_run_line(r, budgets) for r in runs]
    if unfinished:
        index += ["\nLeft out, unfinished (no summary.json): " + ", ".join(f"`{r.path}`" for r in unfinished)]
    if mixed:
        index += [
            "\nLeft out, made on more than one commit (events.jsonl's `kind: code` records, or the run's `code_parts.json`): "
            + ", ".join(f"`{r.path}`" for r in mixed)
        ]
    if damaged:
        index += ["\nLeft out, damaged (--allow-damaged): " + "; ".join(f"`{r.path}`: {why}" for r, why in damaged)]
    index += [
        "\n## Budgets\n",
        "Every method of an env is compared at one summed-step budget, the smallest final summed step "
        "among that env's runs; a run that went further is scored on its evaluations up to the budget only: "
        + ", ".join(f"{env} {steps_label(b)}" for env, b in budgets.items())
        + ".\n",
        "CPU kinds (a seed reproduces bit for bit only on one kind; compare a seed's methods on runs of "
        "one kind): " + cpu_kinds(runs) + ".\n",
        "## Table 1: max average return at the env's budget (mean ± std over seeds)\n",
        table1_markdown(t1, of["all"]),
        "## Every figure, beside the max average return (mean ± std over seeds)\n",
        "The max average return is the highest of all scorings, and for a pool of the highest over its agents, "
        "on the start states that also decide the transfers: it flatters a pool that is scored more often and "
        "by more agents. The figures after it carry no such selection: the max read on the env's common grid "
        "(the scoring steps of its most sparsely scored run, each run's latest score at or before each), "
        "final-k (the mean of the last 3 scorings), and the held-out scores (chdrl/coop/heldout.py: the final "
        "policy of the reported agent, and the policy its best in-run score selected, each scored "
        "deterministically on held-out start states at the run's end; 'not recorded' for runs that predate "
        "them). Evaluation steps: the env steps a run spent on its scorings (not counted in its budget).\n",
        figures_markdown(figs, of["all"]),
        references_sentence(budgets),
    ]
    if cmp:
        index += [
            "## Cooperative (CSPC) minus the best single-agent method, at the env's budget\n",
            f"On every figure: the max average return (Table 1's, the paper's comparison), the final "
            f"average return (the last evaluation by the budget: where a run ends up), and the figures with no "
            f"selection bias (final-k, the max on the common grid, the held-out scores; a held-out comparison "
            f"only where every run of both methods recorded it). Best single agent: the "
            f"single-agent method with the highest mean of that figure. "
            f"Difference of means and probability of improvement P(method > single) (Mann-Whitney form), "
            f"{ci}. {VERDICTS}\n",
            comparison_markdown(cmp, of["comparison"]),
            verdict_sentences(cmp, of["comparison"]),
        ]
    if abl:
        index += [
            "## CSPC minus each ablation or variant, at the env's budget\n",
            "Each other cooperative method of the env against CSPC: for an ablation (CSPC-LM, CSPC-CE, 3SAC, "
            "...) the difference is what the part it removes is worth; for a variant (CSPC-ref: the reference "
            "code's cooperation keys) what its keys change. The column says 'ablation' for both.\n",
            f"Difference of means and P(CSPC > the other) on each figure, {ci}. {VERDICTS}\n",
            ablations_markdown(abl, of["ablations"]),
        ]
    index += [
        f"## Interquartile mean of the max average return at the env's budget ({ci}, stratified over envs)\n",
        iqm_markdown(t3, of["all"]),
        f"Normalised scores (the 'all envs' rows, the performance profile): {NORMALISATION}.\n",
    ]
    if warm:
        index += [
            "## Warm-up agreement\n",
            "A seed's warm-up is the same code path for every cooperative method with the same agents and "
            "warm-up keys, so on one CPU kind their global agent's warm-up must agree exactly: its training "
            "returns always, its scores where both score it alike.\n",
            warmup_markdown(warm, of["warmup"]),
        ]
    if t2:
        index += [
            "## Table 2: elite agent per seed (best final score at the run's end)\n",
            table2_markdown(t2, of["table2"]),
        ]
    if coop:
        index += [
            "## How each cooperative run's agents worked together\n",
            "Transfers fired per pair (src->dst); how many scorings each agent led (held the pool's best "
            "score); each agent's best score; the local memory's fraction of the global agent's batches at the "
            "run's end; each agent's share of the local memory's transitions, mean over the scorings "
            "(`diagnostics: true`); the global agent's own env steps (its training episodes' lengths summed) "
            "and the mean max average return of that agent run alone on the env by as many steps: what it reaches "
            "with its share of the budget and no cooperation. Over the whole run, not cut at the env's "
            "budget.\n",
            cooperation_markdown(coop, of["cooperation"]),
        ]
    index += [f"![{p.stem}]({p.name})\n" for n, p in written.items() if n.endswith(".png")]
    if not figures:
        index += ["Figures not drawn (`--no-figures`): the tables above are the whole report.\n"]
    (out / "README.md").write_text("\n".join(index))
    written["README.md"] = out / "README.md"
    return written


__all__ = ["make_report", "find_runs", "load_run", "RunRecord", "ReportError"]
