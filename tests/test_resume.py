"""Checkpoints: a run killed with SIGKILL and resumed ends exactly like an uninterrupted one."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
import yaml

from chdrl.cli import main
from chdrl.checkpoint import CheckpointError, latest_checkpoint, list_checkpoints, load_checkpoint, save_checkpoint
from chdrl.config import load_recipe

ROOT = Path(__file__).resolve().parents[1]
OVERRIDES = ["env=Pendulum-v1", "total_steps=1400", "coop.warmup_steps=600", "coop.iteration_steps=400",
             "coop.gap=-.inf", "network.hidden=[16,16]", "eval.episodes=1", "memory.global_capacity=5000",
             "memory.min_local=200", "agents.sac.random_steps=200", "agents.sac.update_after=200",
             "agents.sac.batch_size=32", "agents.sac.compile=false", "agents.ppo.rollout_steps=200", "agents.ppo.epochs=2",
             "agents.ppo.value_epochs=2", "checkpoint.every=600", "checkpoint.keep=2",
             "agents.sac.updates_per_step=0.25"]  # suite time; the fractional update credit is checkpointed too


def _cmd(*args):
    return [sys.executable, "-m", "chdrl.cli", "train", *map(str, args), "--no-progress"]


def _scalars(run: Path) -> dict[str, str]:
    return {str(p.relative_to(run)): p.read_text() for p in sorted((run / "scalars").rglob("*.csv"))
            if p.name != "wall_time_s.csv"}


@pytest.fixture(scope="module")
def recipe_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("recipe") / "cspc_tiny.yaml"
    path.write_text(yaml.safe_dump(load_recipe(ROOT / "recipes/cspc_hopper.yaml", OVERRIDES).to_dict()))
    return path


@pytest.mark.parametrize("worker", [False, True], ids=["one_process", "worker"])
def test_sigkill_and_resume_matches_uninterrupted_run(tmp_path, recipe_file, worker):
    """Also with PPO and CEM in the worker process: their state and its RNG are in the checkpoint."""
    extra = [f"coop.worker={str(worker).lower()}"]
    whole = subprocess.run(_cmd(recipe_file, *extra, "--run-dir", tmp_path / "a"), capture_output=True, text=True,
                           timeout=600)
    assert whole.returncode == 0, whole.stderr
    (run_a,) = (tmp_path / "a").iterdir()

    proc = subprocess.Popen(_cmd(recipe_file, *extra, "--run-dir", tmp_path / "b"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        runs = list((tmp_path / "b").glob("*"))
        if runs and list_checkpoints(runs[0]):
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    (run_b,) = (tmp_path / "b").iterdir()
    killed_at = int(list_checkpoints(run_b)[-1].stem.split("_")[1])
    assert 0 < killed_at < 1400

    resumed = subprocess.run(_cmd("--resume", run_b), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    sa, sb = (json.loads((r / "summary.json").read_text()) for r in (run_a, run_b))
    assert sa["summed_steps"] == sb["summed_steps"] == 1400
    assert sa["curves"] == sb["curves"]  # identical eval scores on CPU
    assert _scalars(run_a) == _scalars(run_b)  # no missing or duplicated scalar rows
    assert (run_a / "events.jsonl").read_text() == (run_b / "events.jsonl").read_text()
    assert len(list_checkpoints(run_b)) == 2  # the last K kept


def test_interrupted_write_leaves_previous_checkpoint_loadable(tmp_path, monkeypatch):
    save_checkpoint(tmp_path, 100, {"x": torch.ones(3)})

    def broken_save(obj, fh):
        fh.write(b"PK\x03\x04 half a file")
        raise KeyboardInterrupt  # the process dies mid-write

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(tmp_path, 200, {"x": torch.zeros(3)})
    assert latest_checkpoint(tmp_path).name == "checkpoint_000000000100.pt"
    torch.testing.assert_close(load_checkpoint(latest_checkpoint(tmp_path))["x"], torch.ones(3))


def test_truncated_checkpoint_is_a_one_line_error(tmp_path):
    path = save_checkpoint(tmp_path, 100, {"x": torch.ones(1000)})
    path.write_bytes(path.read_bytes()[:200])
    with pytest.raises(CheckpointError, match="corrupt or truncated") as info:
        load_checkpoint(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_resume_bad_input_exit_2(tmp_path, recipe_file, capsys):
    out = subprocess.run(_cmd("--resume", tmp_path / "nope"), capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "not found" in out.stderr and "Traceback" not in out.stderr
    (tmp_path / "empty").mkdir()
    assert main(["train", "--resume", str(tmp_path / "empty"), "--no-progress"]) == 2  # the same entry point
    assert "no checkpoint" in capsys.readouterr().err


def test_resume_refuses_a_changed_recipe(tmp_path, recipe_file, capsys):
    raw = yaml.safe_load(recipe_file.read_text())
    raw["total_steps"] = 600
    raw["checkpoint"]["every"] = 300
    raw["coop"]["worker"] = False  # (what is refused is the recipe, whoever runs the agents)
    short = tmp_path / "short.yaml"
    short.write_text(yaml.safe_dump(raw))
    assert main(["train", str(short), "--run-dir", str(tmp_path / "r"), "--no-progress"]) == 0
    (run,) = (tmp_path / "r").iterdir()
    raw["agents"]["sac"]["lr"] = 0.5
    (run / "recipe.yaml").write_text(yaml.safe_dump(raw))
    capsys.readouterr()
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "differs" in err and "agents" in err and "Traceback" not in err


def test_a_key_added_since_a_run_was_saved_is_no_difference():
    """A saved recipe (recipe.yaml, a checkpoint's) that lacks a key this chdrl has since added compares equal
    when the key is at its default: runs made before an upgrade resume, and a study still finds them finished."""
    from chdrl.config import recipe_differences

    recipe = load_recipe(ROOT / "recipes/cspc_hopper.yaml", OVERRIDES)
    saved = recipe.to_dict()
    del saved["eval"]["same_start_states"]  # as if saved before the key existed
    del saved["agents"]["sac"]["q_batch"]
    assert recipe_differences(saved, recipe) == []
    saved["agents"]["sac"]["lr"] = 0.5
    assert recipe_differences(saved, recipe) == ["agents"]
