"""``chdrl train`` end to end on a tiny budget, and its one-line errors (exit code 2)."""

import json
import subprocess
import sys

import pytest
import torch
import yaml
from forked_cli import study_runs_forked
from helpers import tiny_recipe

from chdrl.cli import main


def _chdrl(*args):
    return subprocess.run(
        [sys.executable, "-m", "chdrl.cli", *map(str, args)], capture_output=True, text=True, timeout=600
    )


def test_train_writes_run_directory(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(
        yaml.safe_dump(
            tiny_recipe(
                {"type": "sac", "random_steps": 200, "update_after": 100, "batch_size": 32}, steps=600, every=300
            )
        )
    )
    # the command's entry point in this process (test_bad_input_is_one_line_exit_2 runs the real command line)
    code = main(["train", str(recipe), "seed=3", "--run-dir", str(tmp_path / "runs"), "--no-progress"])
    out = capsys.readouterr().out
    assert code == 0 and "done: 600 summed steps" in out, out
    (run,) = (tmp_path / "runs").iterdir()
    assert f"-> {run}" in out
    assert run.name.startswith("test_sac_seed3_")
    resolved = yaml.safe_load((run / "recipe.yaml").read_text())
    assert resolved["seed"] == 3 and resolved["agents"]["sac"]["batch_size"] == 32
    rows = [line.split(",") for line in (run / "scalars" / "sac" / "eval_score.csv").read_text().split()]
    assert [int(r[0]) for r in rows] == [0, 300, 600]
    assert (run / "scalars" / "sac" / "train_return.csv").stat().st_size > 0
    assert (run / "scalars" / "sac" / "loss_qvalue.csv").stat().st_size > 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["summed_steps"] == 600 and len(summary["curve"]) == 3
    import torch  # the machine that made the numbers: a seed reproduces exactly on the same CPU kind and versions

    machine = summary["machine"]
    assert (
        machine["torch"] == torch.__version__ and machine["cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    )
    assert machine["cpu"] and machine["torchrl"][0].isdigit()


def test_bad_input_is_one_line_exit_2(tmp_path, capsys):
    # the real command line, once: a wrong path is answered before torch (or anything heavy) is imported
    probe = "import sys; from chdrl.cli import main; code = main(sys.argv[1:]); print(code, 'torch' in sys.modules)"
    for path, words in [(tmp_path / "missing.yaml", "not found"), (tmp_path, "is a folder, not a recipe file")]:
        out = subprocess.run([sys.executable, "-c", probe, "train", str(path)], capture_output=True, text=True)
        assert out.stdout.split() == ["2", "False"], out.stderr
        assert out.stderr.strip().count("\n") == 0 and words in out.stderr and "Traceback" not in out.stderr
    out = _chdrl("train", tmp_path / "missing.yaml", "--seeds", "0", "1")
    assert out.returncode == 2 and out.stderr.startswith("chdrl: error: recipe file") and "not found" in out.stderr
    recipe = tmp_path / "r.yaml"
    recipe.write_text(yaml.safe_dump(tiny_recipe({"type": "sac"})))
    cases = [
        ("agents.sac.gamma=abc", "agents.sac.gamma"),
        ("device=tpu9", "not a torch device"),
        ("agents.sac.precision=float8", "precision"),
        ("agents.sac.compile=reduce-overhead", "needs device: cuda"),
        ("agents.sac.impl=torchrl agents.sac.precision=bfloat16", "needs impl: lean"),
    ]
    if not torch.cuda.is_available():
        cases.append(("device=cuda", "set device: cpu"))
    for bad, words in cases:  # the same entry point in this process (no interpreter start per case)
        code = main(["train", str(recipe), *bad.split(), "--run-dir", str(tmp_path / "runs")])
        err = capsys.readouterr().err
        assert code == 2 and words in err, (bad, err)
        assert err.strip().count("\n") == 0 and "Traceback" not in err, err


def test_seeds_in_parallel_processes(tmp_path, capsys):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(yaml.safe_dump(tiny_recipe({"type": "cem", "sigma_init": 0.1}, steps=400, every=200)))
    # `chdrl train --seeds` in this process; each seed's run is a process of its own (the study launcher's,
    # forked from this one: tests/forked_cli.py)
    argv = ["train", str(recipe), "--seeds", "0", "1", "--jobs", "2", "--run-dir", str(tmp_path / "runs")]
    with study_runs_forked():
        assert main([*argv, "--no-progress"]) == 0, capsys.readouterr()
    runs = sorted(p for p in (tmp_path / "runs").iterdir() if (p / "recipe.yaml").is_file())
    assert [r.name for r in runs] == ["test_cem_seed0", "test_cem_seed1"]  # the study launcher's names and logs
    assert sorted(p.name for p in (tmp_path / "runs" / "logs").glob("*.log")) == [
        "test_cem_seed0.log",
        "test_cem_seed1.log",
    ]
    assert [yaml.safe_load((r / "recipe.yaml").read_text())["seed"] for r in runs] == [0, 1]
    curves = [json.loads((r / "summary.json").read_text())["curve"] for r in runs]
    assert curves[0] != curves[1]  # different seeds really differ


def test_optional_logger_missing_package_is_one_line(tmp_path, capsys):
    import importlib.util

    recipe = tmp_path / "r.yaml"
    raw = tiny_recipe({"type": "cem"}, steps=200, every=200)
    raw["loggers"] = ["tensorboard"]
    recipe.write_text(yaml.safe_dump(raw))
    code = main(["train", str(recipe), "--run-dir", str(tmp_path / "runs"), "--no-progress"])
    err = capsys.readouterr().err
    if importlib.util.find_spec("tensorboard") is None:
        assert code == 2 and "pip install 'chdrl[tensorboard]'" in err and err.strip().count("\n") == 0, err
        assert not (tmp_path / "runs").exists()  # nothing half-made
    else:
        assert code == 0, err
        assert list((tmp_path / "runs").rglob("events.out.tfevents*"))


def test_an_interrupted_run_says_how_to_continue_it_by_its_real_path(tmp_path, monkeypatch, capsys):
    """It printed a literal 'chdrl train --resume RUN_DIR'."""
    from pathlib import Path

    import chdrl.cli as cli
    import chdrl.coop

    def interrupted(recipe, run_log, **kwargs):
        kwargs["on_start"]()
        raise KeyboardInterrupt

    monkeypatch.setattr(chdrl.coop, "train", interrupted)
    root = Path(__file__).resolve().parents[1]
    code = cli.main(
        [
            "train",
            str(root / "recipes/pendulum/sac.yaml"),
            "--run-dir",
            str(tmp_path),
            "--run-name",
            "cut",
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert code == 130 and f"chdrl train --resume {tmp_path / 'cut'} " in err and "RUN_DIR" not in err


def test_a_folder_as_recipe_and_an_unknown_flag_are_named_with_the_commands_own_usage(capsys):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    assert main(["train", str(root / "recipes/pendulum")]) == 2
    err = capsys.readouterr().err
    assert "is a folder, not a recipe file" in err and "pendulum/a2c.yaml" in err and err.count("\n") == 1
    with pytest.raises(SystemExit) as info:
        main(["train", "--bogus-flag"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "usage: chdrl train" in err and "unrecognized arguments: --bogus-flag" in err
