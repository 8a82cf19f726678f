"""Reading run directories: the recipe's method and env, each agent's eval curve, the transfer events,
the summary (a run without ``summary.json`` is unfinished), and each run's figures up to a summed-step budget.

The code a run's parts ran on comes from its ``kind: code`` events (``events.jsonl``: one at the start, one at
every resume). A run that predates them may hold ``code_parts.json`` (:data:`CODE_PARTS`), written after it by
hand from its logs: ``{"parts": [{"from_step", "to_step", "commit", "dirty", "code", "known_from"}, ...]}``,
each part read as a ``kind: code`` event at its ``from_step``. ``commit`` is null where nothing records it; the
part is then known by ``code`` (what is known of it: parts with the same ``code`` are not known to differ)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from chdrl.core.curves import FINAL_K, capped, elite_of, final_k, from_first_iteration
from chdrl.core.curves import pool_curve as _pool_curve
from chdrl.core.errors import ChdrlError
from chdrl.core.machine import cpu_kind, same_cpu_kind
from chdrl.core.provenance import commits_of


class ReportError(ChdrlError):
    pass


@dataclass
class RunRecord:
    path: Path
    method: str
    env: str
    seed: int
    curves: dict[str, list[tuple[int, float]]]  # agent -> [(summed_step, eval score)]
    events: list[dict] = field(default_factory=list)
    summary: dict | None = None  # summary.json; None: the run did not finish
    total_steps: int | None = None  # the recipe's budget
    global_agent: str | None = None  # a cooperative recipe's ``coop.global_agent``
    recipe: dict = field(default_factory=dict)  # the run's resolved recipe.yaml
    code_parts: list[dict] = field(default_factory=list)  # code_parts.json's parts, as ``kind: code`` events

    @property
    def finished(self) -> bool:
        return self.summary is not None

    @property
    def budget(self) -> int:
        """The budget the run met: its recipe's ``total_steps`` when it finished (an agent that explores in whole
        units, a PPO rollout or a CEM episode, may end a little past it), else the summed steps it reached."""
        if self.summary is not None and "summed_steps" in self.summary:
            reached = int(self.summary["summed_steps"])
            return min(reached, self.total_steps) if self.total_steps else reached
        return max(s for c in self.curves.values() for s, _ in c)

    def pool_curve_to(self, budget: int) -> list[tuple[int, float]]:
        """The pool curve up to ``budget`` summed steps and the run's own budget: a scoring past either is not
        looked at (a cooperative run's last turn may end a whole unit past its budget; that scoring counts in no
        figure)."""
        return [(s, v) for s, v in self.pool_curve if s <= min(budget, self.budget)]

    @property
    def transfers(self) -> list[dict]:
        """The transfer events (``events.jsonl`` also holds re-injections, ``kind: reinjection``)."""
        return [e for e in self.events if e.get("kind", "transfer") == "transfer"]

    @property
    def reinjections(self) -> list[dict]:
        return [e for e in self.events if e.get("kind") == "reinjection"]

    def damage(self) -> str | None:
        """What is wrong with the run's files, or None: a non-finite score in an ``eval_score.csv``, or (a
        finished run) a scalar file that does not hold the scorings its ``summary.json`` records (cut short, a
        row changed, an agent missing); one line naming the file."""
        import math

        for agent, curve in self.curves.items():
            for step, value in curve:
                if not math.isfinite(value):
                    return (
                        f"'{self.path / 'scalars' / agent / 'eval_score.csv'}': a non-finite score ({value}) at {step}"
                    )
        if self.summary is None:
            return None
        recorded = self.summary.get("curves") or {}
        for agent in sorted(set(recorded) | set(self.curves)):
            csv = self.path / "scalars" / agent / "eval_score.csv"
            rows = self.curves.get(agent, [])
            want = [(int(s), float(v)) for s, v in recorded.get(agent, [])]
            if rows != want:
                first = next((i for i, (a, b) in enumerate(zip(rows, want)) if a != b), min(len(rows), len(want)))
                got = rows[first] if first < len(rows) else "nothing"
                return (
                    f"'{csv}': {len(rows)} scorings where summary.json records {len(want)}; the first that "
                    f"differs is row {first + 1} ({got} against {want[first] if first < len(want) else 'nothing'})"
                )
        return None

    @property
    def commits(self) -> list[str | None]:
        """The distinct commits the run's parts ran on (``kind: code`` events, and ``code_parts.json``'s parts:
        a part with no recorded commit is named by its ``code``); empty: not recorded."""
        parts = sorted(
            self.code_parts + [e for e in self.events if e.get("kind") == "code"],
            key=lambda e: e.get("summed_step") or 0,
        )
        return commits_of(parts)

    @property
    def mixed_code(self) -> bool:
        """The run's parts ran on more than one commit (or a part on a dirty tree beside a clean one)."""
        return len(self.commits) > 1

    @property
    def heldout(self) -> dict | None:
        """The run's held-out scores (``summary.json``), or None: not recorded (a run that predates them). A
        score of a policy taken past the run's budget is None too (runs made before the budget cap scored the
        policy of their last turn, which may end past it)."""
        heldout = (self.summary or {}).get("heldout")
        if not heldout or not self.total_steps:
            return heldout
        out = dict(heldout)
        past = any(s > self.total_steps for c in self.curves.values() for s, _ in c)
        if past and out.get("final_step") is None:  # the final policy was the one scored past the budget
            out["final"] = None
        if (out.get("best_step") or 0) > self.total_steps:
            out["best"] = None
        return out

    @property
    def wall_time_s(self) -> float | None:
        """The seconds the run computed, over all its parts (``summary.json``'s ``wall_time_s``), or None."""
        wall = (self.summary or {}).get("wall_time_s")
        return float(wall) if isinstance(wall, (int, float)) else None

    @property
    def machine(self) -> dict:
        """``summary.json``'s machine record (what the run ran on), or an empty one."""
        return (self.summary or {}).get("machine") or {}

    @property
    def cpu(self) -> str | None:
        """The CPU kind that finished the run (``chdrl.core.machine.cpu_kind``), or None."""
        return cpu_kind(self.machine)

    def same_cpu_kind(self, other: RunRecord) -> bool | None:
        """Whether both runs finished on one CPU kind (``chdrl.core.machine.same_cpu_kind``); None: not recorded."""
        return same_cpu_kind(self.machine, other.machine)

    def final_k_at(self, budget: int, k: int = FINAL_K) -> float:
        """The mean of the pool curve's last ``k`` scorings by ``budget``."""
        return final_k(self.pool_curve_to(budget), k)

    def max_on_grid(self, grid: list[int], budget: int) -> float:
        """The max average return read on ``grid`` only: at each grid step the pool's latest score at or before
        it (the curve as a step function), the highest of those."""
        curve, out, i, latest = self.pool_curve_to(budget), [], 0, None
        for g in sorted(grid):
            while i < len(curve) and curve[i][0] <= g:
                latest = curve[i][1]
                i += 1
            if latest is not None:
                out.append(latest)
        return max(out)

    def max_average_return_at(self, budget: int) -> float:
        """Table 1's figure at a budget: the highest evaluation score reached by ``budget`` summed steps; of the
        scorings from the first iteration on where the run's recipe says ``eval.max_from: first_iteration`` (the
        reference's MaxTestScore), as its ``summary.json``'s ``best_score``."""
        curve = self.pool_curve_to(budget)
        if (self.recipe.get("eval") or {}).get("max_from") == "first_iteration":
            curve = from_first_iteration(curve, (self.recipe.get("coop") or {}).get("warmup_steps", 0))
        return max(v for _, v in curve)

    def final_return_at(self, budget: int) -> float:
        """The pool's last evaluation score by ``budget`` summed steps (its best agent's, at that scoring)."""
        return self.pool_curve_to(budget)[-1][1]

    def lowest_score_to(self, budget: int) -> float:
        """The lowest evaluation score of any agent up to ``budget`` (the floor of the env's normalisation)."""
        return min(v for c in self.curves.values() for s, v in c if s <= budget)

    @property
    def pool_curve(self) -> list[tuple[int, float]]:
        """The best agent's latest score at each scoring step (a single agent: its own curve)."""
        return _pool_curve(self.curves)

    @property
    def max_average_return(self) -> float:
        """Table 1's figure: the highest evaluation score the run reached."""
        return max(v for _, v in self.pool_curve)

    def scorings(self) -> list[tuple[int, dict[str, float]]]:
        """Each scoring step, once every agent has a score, with each agent's latest score then."""
        latest, out = {}, []
        rows = sorted((s, a, v) for a, c in self.curves.items() for s, v in c)
        for i, (step, agent, value) in enumerate(rows):
            latest[agent] = value
            if len(latest) == len(self.curves) and (i + 1 == len(rows) or rows[i + 1][0] != step):
                out.append((step, dict(latest)))
        return out

    @property
    def elite_agent(self) -> str:
        """Table 2's figure: the agent with the best final score within the budget (a tie: the earlier final
        scoring, then the recipe's order of agents; :func:`chdrl.core.curves.elite_of`, as ``summary.json``)."""
        order = list(self.recipe.get("agents") or self.curves)
        return elite_of(capped(self.curves, self.total_steps), order)

    @property
    def cooperative(self) -> bool:
        return len(self.curves) > 1

    def warmup_key(self) -> tuple | None:
        """What decides a cooperative run's warm-up: its agents, T_g, the warm-up's turn length and its own-turn
        rule (``coop.own_turn``), its global agent's scoring; None for a single-agent run. Two runs with one key compute the same warm-up."""
        coop = self.recipe.get("coop")
        if not coop or not self.global_agent:
            return None
        turn = coop.get("warmup_turn_steps") or coop.get("iteration_steps")
        return (
            json.dumps(self.recipe.get("agents"), sort_keys=True),
            json.dumps(self.recipe.get("network"), sort_keys=True),
            self.recipe.get("env"),
            self.recipe.get("seed"),
            coop.get("warmup_steps"),
            turn,
            coop.get("own_turn", "steps"),
        )

    def warmup_rows(self, name: str) -> list[tuple[int, float]]:
        """The global agent's scalar ``name`` (``train_return``, ``eval_score``) up to the end of the warm-up."""
        path = self.path / "scalars" / self.global_agent / f"{name}.csv"
        end = (self.recipe.get("coop") or {}).get("warmup_steps", 0)
        return [(s, v) for s, v in read_curve(path) if s <= end] if path.is_file() else []

    @property
    def sampled_global(self) -> bool:
        """Whether the global agent's scores are of sampled actions (``eval.sampled_agents``)."""
        return self.global_agent in ((self.recipe.get("eval") or {}).get("sampled_agents") or [])


def read_curve(path: Path) -> list[tuple[int, float]]:
    rows = []
    for i, line in enumerate(path.read_text().splitlines()):
        if not line.strip():
            continue
        try:
            step, value = line.split(",")
            rows.append((int(step), float(value)))
        except ValueError:
            raise ReportError(f"'{path}' line {i + 1}: expected 'summed_step,value', got {line!r}") from None
    return rows


# what every summary.json a chdrl run writes holds, and the report reads (key: accepted types)
SUMMARY_KEYS = {
    "method": (str,),
    "env": (str,),
    "seed": (int,),
    "summed_steps": (int,),
    "best_score": (int, float),
    "final_score": (int, float),
    "elite_agent": (str,),
    "curves": (dict,),
}


def check_summary(summary, path: Path) -> None:
    """A ``summary.json`` a chdrl run wrote: a mapping with :data:`SUMMARY_KEYS` of their types; else ReportError."""
    if not isinstance(summary, dict):
        raise ReportError(f"'{path}' is not a chdrl run summary (a JSON object expected, got {type(summary).__name__})")
    missing = [k for k in SUMMARY_KEYS if k not in summary]
    if missing:
        raise ReportError(f"'{path}' is not a chdrl run summary: it lacks {', '.join(missing)}")
    wrong = [
        k for k, kinds in SUMMARY_KEYS.items() if not isinstance(summary[k], kinds) or isinstance(summary[k], bool)
    ]
    if wrong:
        raise ReportError(
            f"'{path}': {', '.join(f'{k} is a {type(summary[k]).__name__}' for k in wrong)} "
            f"(not what a chdrl run writes)"
        )


REFERENCE_METHOD = "CSPC-ref"


def method_label(recipe: dict, path: Path) -> str:
    """The method a run reports under: its recipe's ``method`` (else its name). A CSPC-ref run made with the
    reference's cooperation keys only (``recipes/reference_v1/``: its SAC turns step by step, no
    ``coop.own_turn: episodes``) is "CSPC-ref v1", so no cell pools it with CSPC-ref's later keys."""
    method = recipe.get("method") or recipe.get("name", path.name)
    if method == REFERENCE_METHOD and (recipe.get("coop") or {}).get("own_turn", "steps") != "episodes":
        return f"{REFERENCE_METHOD} v1"
    return method


CODE_PARTS = "code_parts.json"  # the code of a run's parts, for a run that predates its ``kind: code`` events


def read_code_parts(path: Path) -> list[dict]:
    """A run's ``code_parts.json`` as ``kind: code`` events (none: no such file); a file that does not hold a list
    of parts, each with its steps and a ``commit`` or ``code``, is a ReportError."""
    file = path / CODE_PARTS
    if not file.is_file():
        return []
    try:
        raw = json.loads(file.read_text())
    except json.JSONDecodeError as exc:
        raise ReportError(f"'{file}' is not valid JSON ({exc.msg}, line {exc.lineno})") from None
    parts = raw.get("parts") if isinstance(raw, dict) else None
    if not isinstance(parts, list) or not parts:
        raise ReportError(f"'{file}': expected {{\"parts\": [...]}}, one entry per part of the run")
    events = []
    for i, part in enumerate(parts):
        steps_ok = isinstance(part, dict) and all(isinstance(part.get(k), int) for k in ("from_step", "to_step"))
        if not steps_ok or not (part.get("commit") or part.get("code")):
            raise ReportError(
                f"'{file}' part {i + 1}: expected integer from_step and to_step and a commit or a code, got {part!r}"
            )
        events.append(
            {
                "kind": "code",
                "summed_step": part["from_step"],
                "to_step": part["to_step"],
                "commit": part.get("commit") or part["code"],
                "dirty": part.get("dirty"),
                "source": CODE_PARTS,
            }
        )
    return events


def load_run(path: str | Path) -> RunRecord:
    path = Path(path)
    recipe_file = path / "recipe.yaml"
    if not recipe_file.is_file():
        raise ReportError(f"'{recipe_file}' not found: '{path}' is not a chdrl run directory")
    try:
        recipe = yaml.safe_load(recipe_file.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ReportError(f"'{recipe_file}' is not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(recipe, dict):
        raise ReportError(f"'{recipe_file}' is not a chdrl recipe (a YAML mapping expected)")
    curves = {}
    scalars = path / "scalars"
    for csv in sorted(scalars.glob("*/eval_score.csv")) if scalars.is_dir() else []:
        rows = read_curve(csv)
        if rows:
            curves[csv.parent.name] = rows
    if not curves:
        raise ReportError(f"'{scalars}/<agent>/eval_score.csv': no evaluation scalars in run '{path}'")
    events_file = path / "events.jsonl"
    events = []
    for i, line in enumerate(events_file.read_text(errors="replace").splitlines() if events_file.is_file() else []):
        if not line.strip():
            continue
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError as exc:
            raise ReportError(
                f"'{events_file}' line {i + 1} is not JSON ({exc.msg} at column {exc.colno}): the "
                f"file is damaged or cut short"
            ) from None
    summary_file = path / "summary.json"
    try:
        summary = json.loads(summary_file.read_text()) if summary_file.is_file() else None
    except json.JSONDecodeError as exc:
        raise ReportError(f"'{summary_file}' is not valid JSON ({exc.msg}, line {exc.lineno})") from None
    if summary is not None:
        check_summary(summary, summary_file)
    return RunRecord(
        path=path,
        method=method_label(recipe, path),
        env=recipe.get("env", "?"),
        seed=int(recipe.get("seed", 0)),
        curves=curves,
        events=events,
        summary=summary,
        total_steps=recipe.get("total_steps"),
        global_agent=(recipe.get("coop") or {}).get("global_agent"),
        recipe=recipe,
        code_parts=read_code_parts(path),
    )


def find_runs(paths, on_skip=None) -> list[RunRecord]:
    """Run directories given directly, or found one level below a given folder. A run that cannot be read (a
    damaged summary.json or scalar file) is left out with one line through ``on_skip`` (default: stderr)."""
    import sys

    def skip(message: str) -> None:
        if on_skip is not None:
            on_skip(message)
        else:
            print(f"chdrl report: skipping a run: {message}", file=sys.stderr)

    runs = []
    for p in map(Path, paths):
        if not p.exists():
            raise ReportError(f"'{p}' not found")
        if (p / "recipe.yaml").is_file():
            candidates = [p]
        else:
            candidates = sorted(d for d in p.iterdir() if (d / "recipe.yaml").is_file())
            if not candidates:
                raise ReportError(f"'{p}' holds no run directory (no recipe.yaml in it or below it)")
        for d in candidates:
            try:
                runs.append(load_run(d))
            except ReportError as exc:
                skip(str(exc))
    return runs
