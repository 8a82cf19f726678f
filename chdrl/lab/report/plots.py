"""Figures as PNG (matplotlib, no display): learning curves (per method the mean over seeds and its 95% CI, as
the paper's Figure 2 sets the methods side by side, x = summed env steps, the env's common budget marked), each cooperative run's agents with its transfer events
marked and its diagnostics (``diagnostics: true``) as one figure of panels, and rliable's performance profile
across envs. Every scoring is plotted to its run's budget, as the tables count it."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import yaml  # noqa: E402

from chdrl.core.curves import capped  # noqa: E402
from chdrl.lab.report.runs import RunRecord, read_curve  # noqa: E402
from chdrl.lab.report.tables import env_budgets, group, method_matrices, steps_label  # noqa: E402


def seed_curves(members: list[RunRecord], points: int = 100):
    """Seeds' pool curves on a common grid of summed steps (linear interpolation), up to the shortest run, each to
    its run's budget (a scoring past it is in no figure): the grid and a seeds x grid array."""
    curves = [np.array(r.pool_curve_to(r.budget), dtype=float) for r in members]
    end = min(c[-1, 0] for c in curves)
    grid = np.linspace(0, end, points)
    return grid, np.stack([np.interp(grid, c[:, 0], c[:, 1]) for c in curves])


def mean_ci_band(values: np.ndarray, level: float = 0.95):
    """The mean over seeds (rows) at each grid point and its ``level`` confidence interval, Student t with n - 1
    degrees of freedom (it holds at the few seeds a study has, where a bootstrap band is too narrow); one seed: no
    band (the interval is the mean itself)."""
    from scipy.stats import t

    n, mean = len(values), values.mean(0)
    if n < 2:
        return mean, mean, mean
    half = t.ppf(0.5 + level / 2, n - 1) * values.std(0, ddof=1) / np.sqrt(n)
    return mean, mean - half, mean + half


def file_part(name: str) -> str:
    """``name`` as one file name's part: a namespaced env id (``chdrl/AntPaper-v5``) would name a sub-folder."""
    return name.replace("/", "_")


def _save(fig, axes, path: Path, xlabel: str = "summed env steps", ylabel: str | None = "average return") -> Path:
    """Label, legend and grid ``axes`` (one Axes or a list; ``ylabel=None`` keeps each one's own), write, close."""
    for ax in axes if isinstance(axes, list) else [axes]:
        ax.set_xlabel(xlabel)
        if ylabel is not None:
            ax.set_ylabel(ylabel)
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
            x, values = seed_curves(members)
            mean, lo, hi = mean_ci_band(values)
            longest = max(longest, x[-1])
            ax.plot(x, mean, label=f"{method} (n={len(members)})")
            ax.fill_between(x, lo, hi, alpha=0.2)
        if budgets[env] < longest:  # the tables look at evaluations up to here only
            ax.axvline(
                budgets[env],
                color="black",
                linestyle="--",
                linewidth=1,
                label=f"common budget {steps_label(budgets[env])}",
            )
        ax.set_title(f"{env}: mean and 95% CI over seeds (Student t)")
        written.append(_save(fig, ax, out / f"curves_{file_part(env)}.png"))
    return written


def plot_agents(run: RunRecord, out: Path) -> Path:
    """Each agent's eval curve and the transfers between them, to the run's budget (a scoring or a transfer past
    it, after a last turn that ran over, is left out, as in every table)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    colors = {}
    for agent, curve in capped(run.curves, run.budget).items():
        if not curve:
            continue
        steps, scores = zip(*curve)
        (line,) = ax.plot(steps, scores, marker=".", label=agent)
        colors[agent] = line.get_color()
    top = ax.get_xaxis_transform()  # x in data, y in axes fraction: a tick at the top edge
    transfers = [e for e in run.transfers if e["summed_step"] <= run.budget]
    for event in transfers:  # a transfer: a line and a tick in the receiver's colour at its summed step
        color = colors.get(event["dst"], "grey")
        ax.axvline(event["summed_step"], color=color, alpha=0.5, linewidth=1, linestyle="--")
        ax.plot([event["summed_step"]], [1.0], marker="v", color=color, transform=top, clip_on=False)
    if transfers:
        ax.plot([], [], color="grey", linestyle="--", marker="v", label="transfer (receiver's colour)")
    n = len(transfers)
    ax.set_title(f"{run.method} {run.env} seed {run.seed}: {n} transfer{'' if n == 1 else 's'}")
    return _save(fig, ax, out / f"agents_{run.path.name}.png")


# written only with ``diagnostics: true`` (chdrl/coop/diagnostics.py): a run with none of them gets no figure
DIAGNOSTICS = (
    "*/train_length.csv",
    "*/probe_[vq].csv",
    "memory/local_mean_return.csv",
    "memory/local_share_*.csv",
    "memory/local_batch_share.csv",
    "coop/gap_*.csv",
)


def _min_score_curve(run: RunRecord) -> list[tuple[int, float]]:
    """R_m at each scoring: the lowest of the agents' latest eval scores, once every agent has one."""
    return [(step, min(latest.values())) for step, latest in run.scorings()]


def plot_diagnostics(run: RunRecord, out: Path) -> Path | None:
    """A cooperative run's diagnostics, one panel per group of scalars it wrote: the global agent's eval score and
    training returns, episode lengths, local memory's mean return against R_m, local memory's shares, the global
    agent's probe V and Q, and the transfer decisions' gaps (fired ones starred, the gap f as a line).
    None (no figure) when the run wrote none of the diagnostics (``diagnostics: false``)."""
    scalars = run.path / "scalars"
    if not any(any(scalars.glob(p)) for p in DIAGNOSTICS):
        return None
    coop = (yaml.safe_load((run.path / "recipe.yaml").read_text()) or {}).get("coop") or {}
    glob, agents = coop.get("global_agent"), list(run.curves)

    def series(key: str, label: str, **kw) -> list:
        """``[(label, steps, values, plot kwargs)]`` of ``scalars/<key>.csv`` (dots: a lone row shows); [] when the
        run did not write it."""
        path = scalars / f"{key}.csv"
        rows = read_curve(path) if path.is_file() else []
        return [(label, *map(np.array, zip(*rows)), {"marker": ".", **kw})] if rows else []

    panels = []  # (title, y label, series); a series with steps None is a horizontal line at its value
    if glob in run.curves:
        returns = series(f"{glob}/train_return", "train return", linestyle="none", marker=".", alpha=0.25)
        for _, x, y, _ in returns[:1]:  # and their rolling mean over (up to) 10 episodes
            k = min(10, len(y))
            returns.append((f"train return, mean of {k}", x[k - 1 :], np.convolve(y, np.ones(k) / k, "valid"), {}))
        panels.append(
            (
                f"global agent {glob}",
                "average return",
                [("eval score", *zip(*capped(run.curves, run.budget)[glob]), {"marker": "o"})] + returns,
            )
        )
    panels.append(("episode lengths", "steps", sum((series(f"{a}/train_length", a) for a in agents), [])))
    if (scalars / "memory/local_mean_return.csv").is_file():
        panels.append(
            (
                "local memory",
                "average return",
                series("memory/local_mean_return", "mean return in local")
                + [("R_m = min of the scores", *zip(*_min_score_curve(run)), {"drawstyle": "steps-post"})],
            )
        )
    panels.append(
        (
            "local memory shares",
            "share",
            sum((series(f"memory/local_share_{a}", f"{a}'s transitions") for a in agents), [])
            + series("memory/local_batch_share", "global batches from local", color="black")
            + series("memory/local_fraction", "running local fraction", color="black", linestyle="--"),
        )
    )
    if glob:
        panels.append(
            (
                f"global agent {glob} on the probe states",
                "value estimate",
                series(f"{glob}/probe_v", "V(s)") + series(f"{glob}/probe_q", "min Q(s, mu(s))"),
            )
        )
    gaps = []
    for i, csv in enumerate(sorted(scalars.glob("coop/gap_*.csv"))):
        arrow = csv.stem[len("gap_") :]
        label = next((f"{s}→{d}" for s in agents for d in agents if f"{s}_{d}" == arrow), arrow)
        line = series(f"coop/{csv.stem}", label, color=f"C{i}")
        gaps += line
        for (_, x, y, _), (_, fx, fired, _) in zip(line, series(f"coop/fired_{arrow}", "")):
            on = np.isin(x, fx[fired == 1])  # the decisions that fired, at their gap
            first = on.any() and "transfer fired" not in [g[0] for g in gaps]
            gaps.append(
                (
                    "transfer fired" if first else "_fired",
                    x[on],
                    y[on],
                    {
                        "linestyle": "none",
                        "marker": "*",
                        "markersize": 12,
                        "color": f"C{i}",
                        "markeredgecolor": "black",
                    },
                )
            )
    if gaps and isinstance(coop.get("gap"), (int, float)):  # (gap: always has no line to draw)
        gaps.append((f"gap f = {coop['gap']}", None, float(coop["gap"]), {"color": "black", "linestyle": "--"}))
    panels.append(("transfer decisions", "S_src - S_dst", gaps))
    panels = [p for p in panels if p[2]]
    if not panels:
        return None
    cols = min(2, len(panels))
    rows = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(6 * cols, 3.5 * rows), squeeze=False)
    axes = list(axes.flat)
    for ax in axes[len(panels) :]:
        ax.remove()
    for ax, (title, ylabel, drawn) in zip(axes, panels):
        for label, x, y, kw in drawn:
            ax.axhline(y, label=label, **kw) if x is None else ax.plot(x, y, label=label, **kw)
        ax.set_title(title, fontsize="medium")
        ax.set_ylabel(ylabel)
    fig.suptitle(f"{run.method} {run.env} seed {run.seed}: diagnostics")
    return _save(fig, axes[: len(panels)], out / f"diagnostics_{run.path.name}.png", ylabel=None)


def plot_profiles(runs: list[RunRecord], out: Path) -> Path:
    """rliable's performance profile over every (seed, env) run of each method, normalised per env."""
    from rliable import plot_utils

    import chdrl.lab.report.stats as stats

    matrices = method_matrices(runs)
    taus = np.linspace(0.0, 1.0, 101)
    profiles, cis = stats.performance_profiles({m: o.matrix for m, o in matrices.items()}, taus)
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_utils.plot_performance_profiles(
        profiles,
        taus,
        performance_profile_cis=cis,
        ax=ax,
        xlabel="normalised max average return (τ)",
        ylabel="fraction of runs with score > τ",
        labelsize="medium",
        ticklabelsize="medium",
    )
    envs = sorted({e for o in matrices.values() for e in o.envs})
    ax.set_title(f"performance profile over {len(envs)} env{'s' if len(envs) > 1 else ''} (95% CI)", fontsize="medium")
    ax.legend(fontsize="small")
    fig.tight_layout()
    path = out / "performance_profile.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
