"""Figures as PNG (matplotlib, no display): learning curves (mean +- std over seeds per method, x = summed
env steps, the env's common budget marked), each cooperative run's agents with its transfer events
marked, and rliable's performance profile across envs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from chdrl.report.runs import RunRecord  # noqa: E402
from chdrl.report.tables import env_budgets, group, method_matrices, steps_label  # noqa: E402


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
    written, budgets = [], env_budgets(runs)
    by_env: dict[str, list] = {}
    for (method, env), members in group(runs).items():
        by_env.setdefault(env, []).append((method, members))
    for env, entries in by_env.items():
        fig, ax = plt.subplots(figsize=(6, 4))
        longest = 0.0
        for method, members in entries:
            x, mean, std = mean_std_curve(members)
            longest = max(longest, x[-1])
            ax.plot(x, mean, label=f"{method} (n={len(members)})")
            ax.fill_between(x, mean - std, mean + std, alpha=0.2)
        if budgets[env] < longest:  # the tables look at evaluations up to here only
            ax.axvline(budgets[env], color="black", linestyle="--", linewidth=1,
                       label=f"common budget {steps_label(budgets[env])}")
        ax.set_title(f"{env}: mean ± std over seeds")
        written.append(_save(fig, ax, out / f"curves_{env}.png"))
    return written


def plot_agents(run: RunRecord, out: Path) -> Path:
    fig, ax = plt.subplots(figsize=(6, 4))
    colors = {}
    for agent, curve in run.curves.items():
        steps, scores = zip(*curve)
        (line,) = ax.plot(steps, scores, marker=".", label=agent)
        colors[agent] = line.get_color()
    top = ax.get_xaxis_transform()  # x in data, y in axes fraction: a tick at the top edge
    for event in run.events:  # a transfer: a line and a tick in the receiver's colour at its summed step
        color = colors.get(event["dst"], "grey")
        ax.axvline(event["summed_step"], color=color, alpha=0.5, linewidth=1, linestyle="--")
        ax.plot([event["summed_step"]], [1.0], marker="v", color=color, transform=top, clip_on=False)
    if run.events:
        ax.plot([], [], color="grey", linestyle="--", marker="v", label="transfer (receiver's colour)")
    n = len(run.events)
    ax.set_title(f"{run.method} {run.env} seed {run.seed}: {n} transfer{'' if n == 1 else 's'}")
    return _save(fig, ax, out / f"agents_{run.path.name}.png")


def plot_profiles(runs: list[RunRecord], out: Path) -> Path:
    """rliable's performance profile over every (seed, env) run of each method, normalised per env."""
    from rliable import plot_utils

    from chdrl.report import stats

    matrices = method_matrices(runs)
    taus = np.linspace(0.0, 1.0, 101)
    profiles, cis = stats.performance_profiles({m: x for m, (_, x) in matrices.items()}, taus)
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_utils.plot_performance_profiles(profiles, taus, performance_profile_cis=cis, ax=ax,
                                         xlabel="normalised max average return (τ)",
                                         ylabel="fraction of runs with score > τ", labelsize="medium",
                                         ticklabelsize="medium")
    envs = sorted({e for envs, _ in matrices.values() for e in envs})
    ax.set_title(f"performance profile over {len(envs)} env{'s' if len(envs) > 1 else ''} (95% CI)", fontsize="medium")
    ax.legend(fontsize="small")
    fig.tight_layout()
    path = out / "performance_profile.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
