"""The pool curve: a cooperative run's score at each scoring step, as the paper plots CSPC."""

from __future__ import annotations


def pool_curve(curves: dict[str, list[tuple[int, float]]]) -> list[tuple[int, float]]:
    """The best agent's latest score at each scoring step (a single agent: its own curve)."""
    latest, out = {}, []
    rows = sorted((s, a, v) for a, c in curves.items() for s, v in c)
    for i, (step, agent, value) in enumerate(rows):
        latest[agent] = value
        if i + 1 == len(rows) or rows[i + 1][0] != step:
            out.append((step, max(latest.values())))
    return out
