"""``chdrl report RUN_DIR... --out DIR``: the paper's Table 1 / Table 2, IQM with bootstrap CIs, learning curves."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from chdrl.report.plots import plot_agents, plot_methods
from chdrl.report.runs import ReportError, RunRecord, find_runs, load_run
from chdrl.report.tables import iqm, iqm_markdown, table1, table1_markdown, table2, table2_markdown, to_csv


def make_report(paths, out: str | Path, command: str | None = None) -> dict[str, Path]:
    runs = find_runs(paths)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t1, t2, t3 = table1(runs), table2(runs), iqm(runs)
    files = {"table1.csv": to_csv(t1), "table1.md": table1_markdown(t1),
             "table2.csv": to_csv([{**r, "final_scores": ";".join(f"{a}={s}" for a, s in r["final_scores"].items())}
                                   for r in t2]),
             "table2.md": table2_markdown(t2), "iqm.csv": to_csv(t3), "iqm.md": iqm_markdown(t3)}
    written = {}
    for name, text in files.items():
        (out / name).write_text(text)
        written[name] = out / name
    for path in plot_methods(runs, out):
        written[path.name] = path
    coop = [r for r in runs if r.cooperative]
    if coop:
        path = plot_agents(coop[0], out)
        written[path.name] = path
    command = command or "chdrl report " + " ".join(shlex.quote(str(p)) for p in paths) + f" --out {out}"
    index = [f"# Report\n\nMade by `{command}` from {len(runs)} runs:\n"]
    index += [f"- `{r.path}` ({r.method}, {r.env}, seed {r.seed})" for r in runs]
    index += ["\n## Table 1: max average return (mean ± std over seeds)\n", table1_markdown(t1),
              "## Interquartile mean of the max average return (95% percentile-bootstrap CI)\n", iqm_markdown(t3)]
    if t2:
        index += ["## Table 2: elite agent per seed\n", table2_markdown(t2)]
    index += [f"![{p.stem}]({p.name})\n" for n, p in written.items() if n.endswith(".png")]
    (out / "README.md").write_text("\n".join(index))
    written["README.md"] = out / "README.md"
    return written


__all__ = ["make_report", "find_runs", "load_run", "RunRecord", "ReportError"]
