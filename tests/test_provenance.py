"""Which code a run ran: the commit and versions of every part of it, and a report that leaves a run of mixed
code out of its cells."""

import json
import subprocess
from pathlib import Path

from helpers import finished_sac_run

from chdrl.core.provenance import code_record, commits_of
from chdrl.lab.report import make_report

ROOT = Path(__file__).resolve().parents[1]


def test_the_code_record_names_this_checkout_and_the_library_versions():
    from importlib import metadata

    record = code_record()
    head = subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert record["commit"] == head and isinstance(record["dirty"], bool)
    for name in ("torch", "torchrl", "tensordict"):
        assert record[name] == metadata.version(name)


def test_commits_of_lists_each_part_once_in_order_and_marks_a_dirty_part():
    events = [
        {"kind": "code", "summed_step": 0, "commit": "a", "dirty": False},
        {"kind": "transfer", "summed_step": 10, "src": "sac", "dst": "ppo"},
        {"kind": "code", "summed_step": 20, "commit": "a", "dirty": False},
        {"kind": "code", "summed_step": 40, "commit": "a", "dirty": True},
        {"kind": "code", "summed_step": 60, "commit": "b", "dirty": False},
    ]
    assert commits_of(events) == ["a", "a+dirty", "b"]
    assert commits_of(events[:3]) == ["a"]
    assert commits_of([{"kind": "transfer"}]) == []  # a run that predates the record


def _run(root: Path, name: str, seed: int, commits: list[str]) -> Path:
    code = [{"kind": "code", "summed_step": 100 * i, "commit": c, "dirty": False} for i, c in enumerate(commits)]
    return finished_sac_run(root, name, seed, events=code)


def test_a_run_made_on_two_commits_is_named_and_left_out_of_every_cell(tmp_path, capsys):
    root = tmp_path / "runs"
    for seed in (0, 1):
        _run(root, f"sac_{seed}", seed, ["c0ffee1234567890"])
    mixed = _run(root, "sac_2", 2, ["c0ffee1234567890", "deadbeef00000000"])
    written = make_report([root], tmp_path / "report", figures=False)
    assert (
        "leaving out" in capsys.readouterr().err
        and "sac_2" in written["README.md"].read_text().split("more than one commit")[1]
    )
    (row,) = [r for r in csv_rows(written["table1.csv"]) if r["method"] == "SAC"]
    assert row["seeds"] == "2"  # seeds 0 and 1 only
    assert "commit c0ffee1234" in written["README.md"].read_text()
    assert str(mixed) not in written["README.md"].read_text().split("Left out")[0]


def test_the_run_list_names_a_commit_short_and_a_worded_code_whole(tmp_path):
    """A recorded commit is shown as 10 hex digits (``+dirty`` kept); a code version a ``code_parts.json`` names
    in words is shown whole, as the run's code, not cut to 10 characters."""
    root = tmp_path / "runs"
    for seed in (0, 1):
        _run(root, f"sac_{seed}", seed, ["c0ffee1234567890"])
    dirty = [{"kind": "code", "summed_step": 0, "commit": "c0ffee1234567890", "dirty": True}]
    finished_sac_run(root, "sac_2", 2, events=dirty)
    part = {"from_step": 0, "to_step": 200, "commit": None, "code": "the training code of c0ffee1 (with the fix)"}
    finished_sac_run(root, "sac_3", 3, code_parts=[part])
    lines = {
        line.split("`")[1].split("/")[-1]: line
        for line in make_report([root], tmp_path / "report", figures=False)["README.md"].read_text().splitlines()
        if line.startswith("- `")
    }
    assert lines["sac_0"].endswith(", commit c0ffee1234)")
    assert lines["sac_2"].endswith(", commit c0ffee1234+dirty)")
    assert lines["sac_3"].endswith(", code the training code of c0ffee1 (with the fix))")


def test_the_run_list_gives_each_finished_runs_wall_time(tmp_path):
    """The seconds a finished run computed over all its parts (summary.json's wall_time_s), before its CPU kind and
    commit; a run whose summary has none shows none."""
    root = tmp_path / "runs"
    timed = finished_sac_run(
        root, "sac_0", 0, events=[{"kind": "code", "summed_step": 0, "commit": "c0ffee1234567890"}]
    )
    summary = json.loads((timed / "summary.json").read_text())
    summary.update(wall_time_s=24280.48, machine={"cpu": "AMD EPYC", "cpu_capability": "AVX2"})
    (timed / "summary.json").write_text(json.dumps(summary))
    finished_sac_run(root, "sac_1", 1)
    lines = {
        line.split("`")[1].split("/")[-1]: line
        for line in make_report([root], tmp_path / "report", figures=False)["README.md"].read_text().splitlines()
        if line.startswith("- `")
    }
    assert lines["sac_0"].endswith(", 24280 s of wall time, AMD EPYC (AVX2), commit c0ffee1234)"), lines["sac_0"]
    assert "wall time" not in lines["sac_1"]


def csv_rows(path):
    import csv

    with open(path) as fh:
        return list(csv.DictReader(fh))
