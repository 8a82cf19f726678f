"""The package as a stranger gets it: an sdist and a wheel that ``twine check`` passes, and the wheel installed
into a fresh venv (no network: its dependencies are this venv's site-packages) runs ``chdrl --version`` and a
tiny training from its own files, not from this checkout."""

import json
import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_builds_passes_twine_and_trains_from_a_fresh_venv(tmp_path, tiny_sac):
    dist = tmp_path / "dist"
    # --no-isolation: the build backend (setuptools >= 77, a test extra) from this venv, no download
    subprocess.run(
        [sys.executable, "-m", "build", "--sdist", "--wheel", "--no-isolation", "--outdir", str(dist), str(ROOT)],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    )
    built = sorted(dist.iterdir(), key=lambda p: p.suffix)
    assert [p.suffix for p in built] == [".gz", ".whl"], built
    check = subprocess.run(
        [sys.executable, "-m", "twine", "check", "--strict", *map(str, built)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert check.returncode == 0, check.stdout + check.stderr
    wheel = built[1]
    names = zipfile.ZipFile(wheel).namelist()
    assert "chdrl/lab/report/references.json" in names  # the report's package data
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert not any(n.startswith(("tests/", "bench/", "results/")) for n in names)

    venv = tmp_path / "venv"
    # the installed wheel alone: no PYTHONPATH of the caller's (a checkout on it would shadow the wheel)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    site = Path(
        subprocess.run(
            [str(venv / "bin/python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    # the dependencies: this venv's site-packages, after the new venv's own (its .pth files are not read, so
    # this checkout's editable chdrl is not on the path; docs/development.md)
    (site / "chdrl_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(venv / "bin/python"),
            "install",
            "--no-deps",
            "--no-index",
            "--quiet",
            str(wheel),
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    where = subprocess.run(
        [str(venv / "bin/python"), "-c", "import chdrl; print(chdrl.__file__)"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=True,
        env=env,
    ).stdout.strip()
    assert where.startswith(str(site)), where
    version = subprocess.run(
        [str(venv / "bin/chdrl"), "--version"], capture_output=True, text=True, timeout=60, env=env
    )
    assert version.returncode == 0 and version.stdout.strip() == "chdrl 0.1.0"
    run = subprocess.run(
        [
            str(venv / "bin/chdrl"),
            "train",
            str(ROOT / "recipes/pendulum/sac.yaml"),
            *tiny_sac,
            "--run-dir",
            str(tmp_path / "runs"),
            "--no-progress",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    (summary,) = (tmp_path / "runs").glob("*/summary.json")
    summary = json.loads(summary.read_text())
    assert summary["summed_steps"] == 400 and len(summary["curves"]["sac"]) == 3
    assert summary["code"]["commit"] is None and summary["code"]["chdrl"] == "0.1.0"  # the wheel: no checkout
