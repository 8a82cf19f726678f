"""Where the test suite's time goes: CPU seconds per test, in the test process and in the child processes it waited
for (``getrusage``), beside its wall time; CPU seconds change less with the machine's load than wall time does.

As a pytest plugin (each xdist worker writes ``cpu_<pid>.json`` into ``CHDRL_SUITE_CPU_DIR``, default: the
temp dir)::

    CHDRL_SUITE_CPU_DIR=<folder> PYTHONPATH=bench .venv/bin/python -m pytest -q -n 2 --dist loadfile \\
        --no-loadscope-reorder -p suite_cpu

Then the totals and the files, largest first::

    python bench/suite_cpu.py <folder>

Children it did not wait for (Ray's daemons) are not counted; a child's CPU counts once it has been waited for.
"""

from __future__ import annotations

import json
import os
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


def summarize(folder: Path) -> str:
    """The totals and a per-file table (own CPU, children's CPU, wall), largest wall first."""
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
    total = [sum(r[i] for r in files.values()) for i in range(3)]
    lines = [
        f"{len(tests)} tests: {total[0]:.0f} s CPU in the test processes, {total[1]:.0f} s in their children, "
        f"{total[2]:.0f} s of test time",
        "| file | own CPU (s) | children CPU (s) | wall (s) |",
        "| --- | --- | --- | --- |",
    ]
    for name, (own, children, wall) in sorted(files.items(), key=lambda kv: -kv[1][2]):
        lines.append(f"| {name} | {own:.1f} | {children:.1f} | {wall:.1f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(summarize(Path(sys.argv[1] if len(sys.argv) > 1 else tempfile.gettempdir())))
