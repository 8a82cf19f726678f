"""Each benchmark runs on a tiny budget (a smoke test: benchmarks time nothing in CI)."""

import contextlib
import importlib.util
import io
import runpy
import sys
from pathlib import Path

import pytest
import torch

BENCH = Path(__file__).resolve().parents[1] / "bench"


def _run(script, *args):
    """``python bench/<script> <args>``'s stdout, the script run as ``__main__`` with that argv in this process
    (suite time: no interpreter start and torch import per script; a script that measures in child processes
    still starts them). It must end without an error exit; this process's torch thread count is put back."""
    threads, argv, out = torch.get_num_threads(), sys.argv, io.StringIO()
    sys.argv = [str(BENCH / script), *args]
    try:
        with contextlib.redirect_stdout(out):
            runpy.run_path(str(BENCH / script), run_name="__main__")
    except SystemExit as exc:
        assert exc.code in (None, 0), f"{script} exited {exc.code}; its output:\n{out.getvalue()[-2000:]}"
    finally:
        sys.argv = argv
        torch.set_num_threads(threads)
    return out.getvalue()


def test_env_benchmark_smoke():
    out = _run("bench_env.py", "--env", "Pendulum-v1", "--steps", "50", "--rounds", "1")
    assert "GymWrapper step" in out and "chdrl make_env" in out and "x raw" in out


def test_memory_benchmark_smoke():
    assert "ratio" in _run("bench_memory.py", "--quick").lower()


@pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None, reason="the SB3 comparison needs the 'bench' extra"
)
def test_sac_benchmark_smoke():
    # --quick's warm-up, 20 timed steps instead of its 100 (each of SB3's is ~0.2 s on a loaded 2-core machine);
    # (suite time) measured in this process: a fresh interpreter per measurement, the figures' default, would
    # pay torch's and SB3's import twice for 40 timed steps
    tiny = ["--warmup", "300", "--steps", "20", "--rounds", "1", "--in-process"]
    out = _run("bench_sac.py", *tiny, "--config", "shipped-paper:recipe=recipes/sac_hopper.yaml,compile=false")
    assert "median shipped-paper" in out and "ratio chdrl/sb3" in out and "not comparable" in out


def test_cspc_benchmark_smoke():
    out = _run("bench_cspc.py", "--quick")
    assert "ratio cspc_worker/sac" in out and "ratio cspc_one_process/sac" in out


def test_update_benchmark_smoke():
    sb3 = [] if importlib.util.find_spec("stable_baselines3") is not None else ["--no-sb3"]
    out = _run("bench_update.py", "--quick", "--modes", "torchrl,lean,lean+bf16", *sb3)
    assert "median              torchrl" in out and "median            lean+bf16" in out


def test_loop_profile_smoke():
    # batch 32: updates start once the memory holds a batch, so a 100-step warm-up reaches the 15th update
    out = _run(
        "profile_sac_loop.py",
        "--warmup",
        "100",
        "--start",
        "5",
        "--stop",
        "15",
        "--rows",
        "5",
        "--set",
        "batch_size=32",
    )
    assert "per env step + update" in out and "us/step" in out


def test_heldout_from_checkpoint_scores_what_the_run_scored_at_its_end(tmp_path):
    """bench/heldout_from_checkpoint.py reads SAC's mean policy from a run's last checkpoint and scores it on the
    held-out start states: for a SAC run, whose held-out final policy is that policy, the run's own figure."""
    from helpers import run_recipe, tiny_recipe

    from chdrl.config import validate_recipe
    from chdrl.core.checkpoint import list_checkpoints

    recipe = validate_recipe(
        tiny_recipe(
            {"type": "sac", "random_steps": 200, "update_after": 200, "batch_size": 32, "compile": False},
            steps=600,
            checkpoint={"every": 600},
        )
    )
    summary, _, run = run_recipe(tmp_path, recipe)
    out = _run("heldout_from_checkpoint.py", str(list_checkpoints(run)[-1]), "--episodes", "1")
    row = out.strip().splitlines()[-1].split(" | ")
    assert row[1] == "600" and float(row[3]) == round(summary["heldout"]["final"], 1), out


def test_suite_cpu_plugin_records_each_tests_cpu_and_sums_it_per_file(tmp_path):
    """bench/suite_cpu.py as a pytest plugin in a pytest of its own (two tests, one of which burns CPU in a child
    it waits for), then its summary of the records."""
    import os
    import subprocess

    (tmp_path / "test_tiny.py").write_text(
        "import subprocess, sys\n"
        "def test_child():\n"
        "    subprocess.run([sys.executable, '-c', 'sum(range(3_000_000))'], check=True)\n"
        "def test_quick():\n"
        "    pass\n"
    )
    env = {**os.environ, "PYTHONPATH": str(BENCH), "CHDRL_SUITE_CPU_DIR": str(tmp_path / "cpu")}
    done = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "suite_cpu", "-p", "no:cacheprovider", "test_tiny.py"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    out = _run("suite_cpu.py", str(tmp_path / "cpu"))
    assert out.startswith("2 tests: ") and "| test_tiny.py |" in out, out
    own, children, wall = (float(x) for x in out.split("| test_tiny.py |")[1].split("|")[:3])
    assert children > 0 and wall >= children * 0.5 and own >= 0, out


def test_suite_cpu_compares_the_files_both_runs_have_less_the_changed_ones(tmp_path):
    """bench/suite_cpu.py --against: over the files an earlier run's table shares with this run's records, less
    --except, the earlier run's test time and CPU over this one's (a run twice as slow reads x2.00)."""
    import json

    records = {
        "tests/test_a.py::t": [1.0, 1.0, 3.0],
        "tests/test_b.py::t": [2.0, 0.0, 2.0],
        "tests/test_c.py::t": [9, 9, 9],
    }
    (tmp_path / "cpu").mkdir()
    (tmp_path / "cpu" / "cpu_1.json").write_text(json.dumps(records))
    earlier = (
        "# another machine\n## abc1234: 3 passed\n| file | own CPU (s) | children CPU (s) | wall (s) |\n"
        "| --- | --- | --- | --- |\n| tests/test_a.py | 4.0 | 0.0 | 6.0 |\n| tests/test_b.py | 4.0 | 0.0 | 4.0 |\n"
        "| tests/test_c.py | 1.0 | 0.0 | 1.0 |\n"
    )
    (tmp_path / "earlier.txt").write_text(earlier)
    out = _run(
        "suite_cpu.py", str(tmp_path / "cpu"), "--against", str(tmp_path / "earlier.txt"), "--except", "tests/test_c.py"
    )
    assert out.strip() == (
        "2 files, against abc1234: test time 5.0 s here, 10.0 s there (x2.00); CPU 4.0 s here, 8.0 s there (x2.00)"
    ), out


def test_run_costs_scales_each_kinds_median_to_the_budget(tmp_path):
    """bench/run_costs.py: core-hours per run, by env, method and CPU kind (the family and model number where the
    runs recorded them), and the median cost per summed step scaled linearly to --to."""
    import json

    zen3 = {"cpu": "AMD EPYC", "cpu_family": "25", "cpu_model_number": "1", "cpu_capability": "AVX2"}
    for i, hours in enumerate([1.0, 2.0, 4.0]):
        (tmp_path / f"run{i}").mkdir()
        summary = {"env": "Hopper-v5", "method": "SAC", "wall_time_s": hours * 3600, "summed_steps": 300_000}
        (tmp_path / f"run{i}" / "summary.json").write_text(json.dumps(summary | {"machine": zen3}))
    (tmp_path / "old").mkdir()  # a run that recorded no machine is a kind of its own
    (tmp_path / "old" / "summary.json").write_text(json.dumps(summary | {"wall_time_s": 1800}))
    rows = [line for line in _run("run_costs.py", str(tmp_path), "--to", "900000").splitlines() if "Hopper" in line]
    assert rows == [
        "| Hopper-v5 | SAC | AMD EPYC family 25 model 1 (AVX2) | 3 | 1.00 / 2.00 / 4.00 | 6.0 |",
        "| Hopper-v5 | SAC | not recorded | 1 | 0.50 / 0.50 / 0.50 | 1.5 |",
    ], rows
