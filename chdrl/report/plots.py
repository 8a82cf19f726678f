"""Learning curves as PNG (matplotlib, no display): mean +- std over seeds per method, and one CSPC
run's agents with its transfer events marked."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from chdrl.report.runs import RunRecord  # noqa: E402
from chdrl.report.tables import group  # noqa: E402


def mean_std_curve(members: list[RunRecord], points: int = 100):
    """Seeds' pool curves on a common grid of summed steps (linear interpolation), up to the shortest run."""
    curves = [np.array(r.pool_curve, dtype=float) for r in members]
    end = min(c[-1, 0] for c in curves)
    grid = np.linspace(0, end, points)
    values = np.stack([np.interp(grid, c[:, 0], c[:, 1]) for c in curves])
    return grid, values.mean(0), values.std(0)


def _save(fig, ax, path: Path, xlabel: str = "summed env steps") -> Path:
    ax.set_xlabel(xlabel)
    ax.set_ylabel("average return")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def plot_methods(runs: list[RunRecord], out: Path) -> list[Path]:
    written = []
    by_env: dict[str, list] = {}
    for (method, env), members in group(runs).items():
        by_env.setdefault(env, []).append((method, members))
    for env, entries in by_env.items():
        fig, ax = plt.subplots(figsize=(6, 4))
        for method, members in entries:
            x, mean, std = mean_std_curve(members)
            ax.plot(x, mean, label=f"{method} (n={len(members)})")
            ax.fill_between(x, mean - std, mean + std, alpha=0.2)
        ax.set_title(env)
        written.append(_save(fig, ax, out / f"curves_{env}.png"))
    return written


def plot_agents(run: RunRecord, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 4))
    colors = {}
    for agent, curve in run.curves.items():
        steps, scores = zip(*curve)
        (line,) = ax.plot(steps, scores, marker=".", label=agent)
        colors[agent] = line.get_color()
    for event in run.events:  # a transfer: a mark on the receiver's colour at the summed step it happened
        ax.axvline(event["summed_step"], color=colors.get(event["dst"], "grey"), alpha=0.25, linewidth=1)
    ax.set_title(f"{run.method} {run.env} seed {run.seed}: {len(run.events)} transfers")
    return _save(fig, ax, out / f"agents_{run.path.name}.png")
