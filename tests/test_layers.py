"""The package's architecture, enforced: the import-linter contracts in pyproject.toml (layers, no cycles, the
transfer hook without the agents)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_imports_keep_the_layers_and_make_no_cycle():
    """No module imports from a layer above its own, imports inside functions included, no package's modules
    import each other in a cycle, and ``chdrl.coop.transfer`` (a TorchRL user's hook) imports no chdrl agent,
    directly or through another module (`lint-imports`, configured under [tool.importlinter])."""
    out = subprocess.run(
        [str(Path(sys.executable).parent / "lint-imports"), "--no-cache"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-2000:]
    assert "Contracts: 3 kept, 0 broken." in out.stdout


def test_a_study_ray_task_imports_no_torch_before_its_run(tmp_path):
    """A study's Ray task looks for its run's checkpoints and starts the run as a process of its own
    (``chdrl.lab.study_ray.train_task``, called here as a Ray worker calls it, its run a no-op): what it imports
    to do that leaves torch out of the Ray worker, which would otherwise hold it for as long as the run lasts."""
    run, run_ = tmp_path / "run", [sys.executable, "-c", "pass"]
    code = (
        "import sys; from chdrl.lab.study_ray import train_task; "
        f"assert train_task({run_!r}, {run_!r}, {str(run)!r}, None, {str(tmp_path / 'log')!r}, "
        f"{str(tmp_path / 'pids')!r}, 1) == 0; "
        "print(sorted(m for m in ('torch', 'torchrl', 'tensordict', 'numpy') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", out.stdout + out.stderr
    assert "(ray task, fresh)" in (tmp_path / "log").read_text()
