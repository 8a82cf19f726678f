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
