"""Checkpoints: a run killed with SIGKILL, or stopped by SIGTERM / SIGINT (a checkpoint, then exit 143 / 130), and
resumed ends exactly like an uninterrupted one."""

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


@pytest.fixture(scope="module")
def uninterrupted(recipe_file, tmp_path_factory):
    """``uninterrupted(worker)``: the run never stopped, made once per layout (PPO and CEM in this process or in
    the worker) and shared by the SIGKILL and the signal tests (suite time)."""
    made = {}

    def run(worker: bool) -> Path:
        if worker not in made:
            folder = tmp_path_factory.mktemp(f"whole_worker_{worker}")
            out = subprocess.run(_cmd(recipe_file, f"coop.worker={str(worker).lower()}", "--run-dir", folder),
                                 capture_output=True, text=True, timeout=600)
            assert out.returncode == 0, out.stderr
            (made[worker],) = folder.iterdir()
        return made[worker]

    return run


@pytest.mark.parametrize("worker", [False, True], ids=["one_process", "worker"])
def test_sigkill_and_resume_matches_uninterrupted_run(tmp_path, recipe_file, uninterrupted, worker):
    """Also with PPO and CEM in the worker process: their state and its RNG are in the checkpoint."""
    extra = [f"coop.worker={str(worker).lower()}"]
    run_a = uninterrupted(worker)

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


@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)], ids=["SIGTERM", "SIGINT"])
def test_a_signal_writes_a_checkpoint_and_resume_continues_exactly(tmp_path, recipe_file, uninterrupted, sig, code):
    """The signal goes to the whole process group (a terminal's Ctrl-C reaches the worker too): the worker
    ignores it, the main process checkpoints at the end of the turn, says where, and exits 128 + signal."""
    proc = subprocess.Popen(_cmd(recipe_file, "coop.worker=true", "checkpoint.every=null", "--run-dir", tmp_path),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:  # past the warm-up's first SAC rows
        rows = next(tmp_path.glob("*/scalars/sac/eval_score.csv"), None)
        if rows is not None and len(rows.read_text().split()) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before the signal"
    os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == code, err
    last = err.strip().splitlines()[-1]
    assert f"stopped by {signal.Signals(sig).name}" in last and "checkpoint written" in last, last
    (run,) = tmp_path.iterdir()
    (ckpt,) = list_checkpoints(run)
    assert str(ckpt) in last and not (run / "summary.json").exists()
    if sig != signal.SIGTERM:
        return  # suite time: both signals set the one flag (safety.StopSignals); the SIGTERM case resumes exactly
    out = subprocess.run(_cmd("--resume", run), capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    # same curves as the run that was never stopped (checkpoint.every differs only in what is on disk)
    assert _scalars(run) == _scalars(uninterrupted(True))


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
