"""The pool curve: a cooperative run's score at each scoring step, as the paper plots CSPC; its final-k."""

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


FINAL_K = 3  # final-k: the mean of the curve's last this many scorings


def final_k(curve: list[tuple[int, float]], k: int = FINAL_K) -> float:
    """The mean of the last ``k`` scores of a curve: where a run ends up, less noisy than its last scoring."""
    tail = [v for _, v in curve[-k:]]
    return sum(tail) / len(tail)
