"""Where the test suite's time goes: CPU seconds per test, in the test process and in the child processes it waited
for (``getrusage``), beside its wall time; CPU seconds change less with the machine's load than wall time does.

As a pytest plugin (each xdist worker writes ``cpu_<pid>.json`` into ``CHDRL_SUITE_CPU_DIR``, default: the
temp dir)::

    CHDRL_SUITE_CPU_DIR=<folder> PYTHONPATH=bench .venv/bin/python -m pytest -q -n 2 --dist loadfile \\
        --no-loadscope-reorder -p suite_cpu

Then the totals and the files, largest first::

    python bench/suite_cpu.py <folder>

Children it did not wait for (Ray's daemons) are not counted; a child's CPU counts once it has been waited for.

Against the per-file tables of earlier runs (a results file of ``## <name>: ...`` headings, each over a table as
printed here; another machine's, say), over the files both ran, less the files a change between them touched::

    python bench/suite_cpu.py <folder> --against bench/results/suite_pair.txt --except tests/test_a.py,tests/test_b.py
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

_RECORD: dict[str, tuple[float, float, float]] = {}


def _cpu(who: int) -> float:
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime


try:
    import pytest

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):  # noqa: ARG001 - pytest's hook signature
        """(pytest hook) the CPU and wall seconds of the test's setup, call and teardown."""
        own, children, wall = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN), time.time()
        yield
        _RECORD[item.nodeid] = (
            round(_cpu(resource.RUSAGE_SELF) - own, 2),
            round(_cpu(resource.RUSAGE_CHILDREN) - children, 2),
            round(time.time() - wall, 2),
        )

    def pytest_sessionfinish(session):  # noqa: ARG001 - pytest's hook signature
        if _RECORD:
            folder = Path(os.environ.get("CHDRL_SUITE_CPU_DIR", tempfile.gettempdir()))
            folder.mkdir(parents=True, exist_ok=True)
            (folder / f"cpu_{os.getpid()}.json").write_text(json.dumps(_RECORD))

except ImportError:  # the summary below needs no pytest
    pass


def per_file(folder: Path) -> tuple[int, dict[str, list[float]]]:
    """The number of tests recorded in ``folder``, and each test file's own CPU, children's CPU and wall seconds,
    summed over its tests."""
    tests: dict[str, list[float]] = {}
    for path in sorted(folder.glob("cpu_*.json")):
        tests.update(json.loads(path.read_text()))
    if not tests:
        raise SystemExit(f"no cpu_*.json in {folder}: run the suite with -p suite_cpu first")
    files: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0.0])
    for nodeid, values in tests.items():
        row = files[nodeid.split("::")[0]]
        for i, v in enumerate(values):
            row[i] += v
    return len(tests), dict(files)


def summarize(folder: Path) -> str:
    """The totals and a per-file table (own CPU, children's CPU, wall), largest wall first."""
    n_tests, files = per_file(folder)
    total = [sum(r[i] for r in files.values()) for i in range(3)]
    lines = [
        f"{n_tests} tests: {total[0]:.0f} s CPU in the test processes, {total[1]:.0f} s in their children, "
        f"{total[2]:.0f} s of test time",
        "| file | own CPU (s) | children CPU (s) | wall (s) |",
        "| --- | --- | --- | --- |",
    ]
    for name, (own, children, wall) in sorted(files.items(), key=lambda kv: -kv[1][2]):
        lines.append(f"| {name} | {own:.1f} | {children:.1f} | {wall:.1f} |")
    return "\n".join(lines)


_ROW = re.compile(r"^\| (\S+) \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|$")


def read_tables(text: str) -> dict[str, dict[str, list[float]]]:
    """The per-file tables of a results file, by the name after each ``## `` heading (up to its colon)."""
    tables: dict[str, dict[str, list[float]]] = {}
    current = None
    for line in text.splitlines():
        if line.startswith("## "):
            current = tables.setdefault(line[3:].split(":")[0].strip(), {})
        elif current is not None and (m := _ROW.match(line.strip())):
            current[m.group(1)] = [float(m.group(i)) for i in (2, 3, 4)]
    return tables


def compare(files: dict[str, list[float]], tables: dict[str, dict[str, list[float]]], skip: set[str]) -> str:
    """One line per earlier run: the test time and CPU, here and there, over the files every run has and ``skip``
    does not name, and there / here (above 1: there took longer)."""
    common = sorted(f for f in files if f not in skip and all(f in t for t in tables.values()))
    if not common:
        raise SystemExit("no test file in common with the earlier runs: check --against and --except")
    here_wall = sum(files[f][2] for f in common)
    here_cpu = sum(files[f][0] + files[f][1] for f in common)
    lines = []
    for name, table in tables.items():
        wall = sum(table[f][2] for f in common)
        cpu = sum(table[f][0] + table[f][1] for f in common)
        lines.append(
            f"{len(common)} files, against {name}: test time {here_wall:.1f} s here, {wall:.1f} s there "
            f"(x{wall / here_wall:.2f}); CPU {here_cpu:.1f} s here, {cpu:.1f} s there (x{cpu / here_cpu:.2f})"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("folder", nargs="?", default=tempfile.gettempdir(), help="the plugin's cpu_*.json folder")
    parser.add_argument("--against", type=Path, help="a results file of earlier runs' per-file tables")
    parser.add_argument("--except", dest="skip", default="", help="comma-separated test files left out")
    args = parser.parse_args(argv)
    if args.against is None:
        print(summarize(Path(args.folder)))
        return
    if not args.against.is_file():
        raise SystemExit(f"--against {args.against}: no such file")
    tables = read_tables(args.against.read_text())
    if not tables:
        raise SystemExit(f"--against {args.against}: no '## <name>:' heading over a per-file table")
    print(compare(per_file(Path(args.folder))[1], tables, {f for f in args.skip.split(",") if f}))


if __name__ == "__main__":
    main(sys.argv[1:])
