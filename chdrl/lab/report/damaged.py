"""The runs a report leaves out for damaged files (``--allow-damaged``), and how each table marks them.

A damaged run (:meth:`RunRecord.damage`) counts in no figure: every number of a table is computed from the
sound runs alone, as if the damaged run had not been given. Each table that would have held it says so, so a
reader of that one file sees it: the cell that would have included it says how many damaged runs it leaves
out ("(n=2; 1 damaged left out)"), a table of one row per run (Table 2, cooperation, warm-up) has the run's
row with its figures left blank, and a footnote under the table names each damaged run of it with what is
wrong. Its CSV has one more column, :data:`COLUMN`: the damaged runs its row's figures leave out (the row of
a damaged run itself: its own path). A report with no damaged run renders as if none of this existed.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple

from chdrl.lab.report.runs import RunRecord

COLUMN = "damaged_left_out"
"""The CSV column (and row key) of the damaged runs a row leaves out, as their paths joined by ';'."""

CELL = "damaged, left out"
"""What the row of a damaged run shows in place of its figures."""


class Damaged(NamedTuple):
    """A run left out of every figure for damaged files.

    Attributes:
        run: the run as read (its method, env, seed and recipe are sound; its scores are not).
        why: what is wrong with its files, in one line naming the file.
    """

    run: RunRecord
    why: str


def agents(run: RunRecord) -> set[str]:
    """The agents of a run: those with a scalar file and those its ``summary.json`` records (a damaged run may
    have lost an agent's file)."""
    return set(run.curves) | set((run.summary or {}).get("curves") or {})


def cooperative(run: RunRecord) -> bool:
    """Whether a run is of a pool of agents, read from its agents alone (not from its scores)."""
    return len(agents(run)) > 1


def of(damaged: Iterable[Damaged], method: str | None = None, env: str | None = None) -> list[Damaged]:
    """The damaged runs of ``method`` and ``env`` (None: any)."""
    return [d for d in damaged if (method is None or d.run.method == method) and (env is None or d.run.env == env)]


def paths(damaged: Iterable[Damaged]) -> str:
    """The CSV cell of :data:`COLUMN`: the runs' paths joined by ';' ('' for none)."""
    return ";".join(str(d.run.path) for d in damaged)


def mark(count: int) -> str:
    """What a cell adds inside its seed count's brackets for the ``count`` damaged runs it leaves out: "(n=2" +
    "; 1 damaged left out" + ")" ('' for none)."""
    return f"; {count} damaged left out" if count else ""


def note(count: int) -> str:
    """What a cell with no seed count adds for the ``count`` damaged runs it leaves out ('' for none)."""
    return f" ({count} damaged left out)" if count else ""


def of_pools(damaged: list[Damaged]) -> list[Damaged]:
    """The damaged cooperative runs: those of a table of one row per cooperative run (Table 2)."""
    return [d for d in damaged if cooperative(d.run)]


def marked_rows(rows: list[dict], damaged: list[Damaged], left_out) -> list[dict]:
    """``rows`` with :data:`COLUMN` added to each (``left_out(row)``: the damaged runs its figures leave out);
    ``rows`` unchanged where the table has no damaged run."""
    if not damaged:
        return rows
    return [{**r, COLUMN: paths(left_out(r))} for r in rows]


def footnote(damaged: list[Damaged]) -> str:
    """The lines under a table that name each of its damaged runs and what is wrong ('' for none)."""
    if not damaged:
        return ""
    lines = [
        f"\nLeft out, damaged (--allow-damaged): {len(damaged)} run{'s' * (len(damaged) > 1)} of this table, "
        "in none of its figures:\n"
    ]
    lines += [f"- `{d.run.path}` ({d.run.method}, {d.run.env}, seed {d.run.seed}): {d.why}" for d in damaged]
    return "\n".join(lines) + "\n"


def _kinds(runs: list[RunRecord], damaged: list[Damaged], env: str) -> tuple[set[str], set[str]]:
    """The cooperative and the single-agent methods of ``env`` among the sound and the damaged runs."""
    members: dict[str, list[bool]] = {}
    for run in [*runs, *(d.run for d in damaged)]:
        if run.env == env:
            members.setdefault(run.method, []).append(cooperative(run))
    coop = {m for m, kinds in members.items() if all(kinds)}
    single = {m for m, kinds in members.items() if not any(kinds)}
    return coop, single


def of_comparison(runs: list[RunRecord], damaged: list[Damaged]) -> list[Damaged]:
    """The damaged runs of the comparison with the best single agent: those of an env that has, sound or
    damaged, both a cooperative and a single-agent method (any of its methods may be the best single one)."""
    envs = {d.run.env for d in damaged}
    compared = {e for e in envs if all(_kinds(runs, damaged, e))}
    return [d for d in damaged if d.run.env in compared]


def of_ablations(runs: list[RunRecord], damaged: list[Damaged], reference: str = "CSPC") -> list[Damaged]:
    """The damaged cooperative runs of an env that has, sound or damaged, ``reference`` and another cooperative
    method."""
    out = []
    for d in damaged:
        coop, _ = _kinds(runs, damaged, d.run.env)
        if cooperative(d.run) and reference in coop and len(coop) > 1:
            out.append(d)
    return out


def of_cooperation(runs: list[RunRecord], damaged: list[Damaged]) -> list[Damaged]:
    """The damaged runs of the cooperation table: the cooperative ones (a row each), and the single-agent ones
    a cooperative run's "its agent alone" cell would have read (same env, the global agent's one agent)."""
    pools = [r for r in [*runs, *(d.run for d in damaged)] if cooperative(r) and r.global_agent]
    return [
        d
        for d in damaged
        if cooperative(d.run) or any(d.run.env == p.env and agents(d.run) == {p.global_agent} for p in pools)
    ]


def alone_left_out(damaged: list[Damaged], run: RunRecord) -> list[Damaged]:
    """The damaged single-agent runs a cooperative run's "its agent alone" figure leaves out."""
    if run.global_agent is None:
        return []
    return [d for d in damaged if d.run.env == run.env and agents(d.run) == {run.global_agent}]


def of_warmup(runs: list[RunRecord], damaged: list[Damaged]) -> list[Damaged]:
    """The damaged runs whose warm-up is one code path with another run's (sound or damaged): a pair of the
    warm-up agreement check."""
    keys = [r.warmup_key() for r in [*runs, *(d.run for d in damaged)]]
    return [d for d in damaged if d.run.warmup_key() is not None and keys.count(d.run.warmup_key()) > 1]
