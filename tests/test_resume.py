"""Checkpoints: a run killed with SIGKILL, or stopped by SIGTERM / SIGINT (a checkpoint, then exit 143 / 130), and
resumed ends exactly like an uninterrupted one."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import torch
import yaml
from forked_cli import chdrl_process
from helpers import ROOT, agent_worker_pid, wait_for_checkpoint
from helpers import TINY_CSPC_OVERRIDES as OVERRIDES

from chdrl.cli import main
from chdrl.config import load_recipe
from chdrl.core.checkpoint import CheckpointError, latest_checkpoint, list_checkpoints, load_checkpoint, save_checkpoint


def _train(*args, **popen):
    """``chdrl train <args>`` in a process of its own (forked from this one: tests/forked_cli.py)."""
    return chdrl_process(["train", *args, "--no-progress"], **popen)


def _resume_here(run: Path, capsys) -> None:
    """``chdrl train --resume`` in this process (suite time: no interpreter start and torch import; the run it
    resumes was stopped in a process of its own, and a seed computes the same in either)."""
    capsys.readouterr()
    code = main(["train", "--resume", str(run), "--no-progress"])
    assert code == 0, capsys.readouterr().err


def _scalars(run: Path) -> dict[str, str]:
    return {
        str(p.relative_to(run)): p.read_text()
        for p in sorted((run / "scalars").rglob("*.csv"))
        if p.name != "wall_time_s.csv"
    }


def _events(run: Path) -> list[dict]:
    """The run's transfer and re-injection events (events.jsonl without its code records)."""
    return [e for e in map(json.loads, (run / "events.jsonl").read_text().splitlines()) if e["kind"] != "code"]


@pytest.fixture(scope="module")
def recipe_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("recipe") / "cspc_tiny.yaml"
    path.write_text(yaml.safe_dump(load_recipe(ROOT / "recipes/cspc_hopper.yaml", OVERRIDES).to_dict()))
    return path


@pytest.fixture(scope="module")
def uninterrupted(recipe_file, tmp_path_factory):
    """``uninterrupted(worker)``: the run never stopped, made once per layout (PPO and CEM in the run's process or
    in the worker) and shared by the SIGKILL and the signal tests; `chdrl train` in this process (suite time: the
    runs it is compared with are made in their own processes, so a seed computes the same in either)."""
    made = {}

    def run(worker: bool) -> Path:
        if worker not in made:
            folder = tmp_path_factory.mktemp(f"whole_worker_{worker}")
            assert (
                main(
                    [
                        "train",
                        str(recipe_file),
                        f"coop.worker={str(worker).lower()}",
                        "--run-dir",
                        str(folder),
                        "--no-progress",
                    ]
                )
                == 0
            )
            (made[worker],) = folder.iterdir()
        return made[worker]

    return run


def test_sigkill_and_resume_matches_uninterrupted_run(tmp_path, recipe_file, uninterrupted, capsys):
    """One process here; with PPO and CEM in the worker process (their state and its RNG in the checkpoint) the
    dead-worker test below resumes exactly too."""
    worker = False
    extra = [f"coop.worker={str(worker).lower()}"]
    run_a = uninterrupted(worker)

    proc = _train(
        recipe_file, *extra, "--run-dir", tmp_path / "b", stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    run_b = wait_for_checkpoint(proc, tmp_path / "b", "it could be killed")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = int(list_checkpoints(run_b)[-1].stem.split("_")[1])
    assert 0 < killed_at < 1400

    _resume_here(run_b, capsys)
    sa, sb = (json.loads((r / "summary.json").read_text()) for r in (run_a, run_b))
    assert sa["summed_steps"] == sb["summed_steps"] == 1400
    assert sa["curves"] == sb["curves"]  # identical eval scores on CPU
    assert _scalars(run_a) == _scalars(run_b)  # no missing or duplicated scalar rows
    assert _events(run_a) == _events(run_b)
    assert len(list_checkpoints(run_b)) == 2  # the last K kept
    # the code of each part: the start and the resume, each on this checkout's commit (summary.json: the last)
    head = subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    parts = [e for e in map(json.loads, (run_b / "events.jsonl").read_text().splitlines()) if e["kind"] == "code"]
    assert [(e["summed_step"], e["resumed"], e["commit"]) for e in parts] == [(0, False, head), (killed_at, True, head)]
    assert sb["code"]["commit"] == head and sb["code"]["torchrl"] == parts[1]["torchrl"]
    assert sb["code_parts"] == [head + ("+dirty" if parts[0]["dirty"] else "")]


def test_a_dead_worker_ends_the_run_in_seconds_and_resume_continues_exactly(
    tmp_path, recipe_file, uninterrupted, capsys
):
    """SIGKILL the agent worker (PPO and CEM): the main process, which would have waited on it forever, stops
    within seconds with one line naming the agents and the latest checkpoint (exit 4), and --resume then ends
    exactly like the run that was never stopped."""
    from chdrl.runtime.worker import WORKER_DIED_EXIT

    proc = _train(
        recipe_file,
        "coop.worker=true",
        "--run-dir",
        tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_for_checkpoint(proc, tmp_path, "its worker could be killed")
    worker = agent_worker_pid(proc.pid)
    killed = time.time()
    os.kill(worker, signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert time.time() - killed < 30 and proc.returncode == WORKER_DIED_EXIT, err
    last = err.strip().splitlines()[-1]
    assert "the agent worker holding ppo, cem died" in last or "the agent worker holding cem, ppo died" in last, last
    (run,) = tmp_path.iterdir()
    assert "SIGKILL" in last and str(list_checkpoints(run)[-1]) in last and "--resume" in last
    _resume_here(run, capsys)  # its worker process started anew by the resumed run
    assert _scalars(run) == _scalars(uninterrupted(True))


def _rows(run: Path, upto: int) -> dict[str, list[str]]:
    """Every scalar row at or before summed step ``upto``."""
    return {
        name: [r for r in text.splitlines() if int(r.split(",")[0]) <= upto] for name, text in _scalars(run).items()
    }


def test_a_signal_says_what_follows_then_checkpoints_and_exits(tmp_path, recipe_file, uninterrupted, capsys):
    """The signal goes to the whole process group (a terminal's Ctrl-C reaches the worker too): the worker
    ignores it; the main process says at once what happens next, cuts the turn at its next chunk, writes a
    checkpoint, says where, and exits 128 + signal. The resumed run has the uninterrupted run's rows up to
    the cut (beyond it: the schedule as cut, test_a_resume_from_a_stop_continues_the_schedule_as_cut). SIGINT
    sets the same flag (tests/test_safety.py: its notice and exit code 130)."""
    import threading

    sig, code = signal.SIGTERM, 143
    proc = _train(
        recipe_file,
        "coop.worker=true",
        "checkpoint.every=null",
        "--run-dir",
        tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    lines: list[tuple[float, str]] = []
    reader = threading.Thread(target=lambda: [lines.append((time.time(), line)) for line in proc.stderr], daemon=True)
    reader.start()
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:  # past the warm-up's first SAC rows
        rows = next(tmp_path.glob("*/scalars/sac/eval_score.csv"), None)
        if rows is not None and len(rows.read_text().split()) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before the signal"
    sent = time.time()
    os.killpg(proc.pid, sig)
    proc.wait(timeout=300)
    assert time.time() - sent < 25  # checkpointed and gone within a scheduler's grace period
    reader.join(timeout=30)
    assert proc.returncode == code, "".join(line for _, line in lines)
    notice = [(t, line) for t, line in lines if "the turn in progress ends at its next chunk" in line]
    assert notice and notice[0][0] - sent < 5, lines  # said at once, not at the turn's end
    assert f"{signal.Signals(sig).name} received" in notice[0][1] and f"exits {code}" in notice[0][1]
    last = lines[-1][1].strip()
    assert f"stopped by {signal.Signals(sig).name}" in last and "checkpoint written" in last, last
    (run,) = tmp_path.iterdir()
    (ckpt,) = list_checkpoints(run)
    assert str(ckpt) in last and not (run / "summary.json").exists()
    cut = int(ckpt.stem.split("_")[1])
    _resume_here(run, capsys)
    # the same run before the cut (at the cut: the cut turn's end, a scoring the uninterrupted run made later)
    assert _rows(run, cut - 1) == _rows(uninterrupted(True), cut - 1)


def test_a_resume_from_a_stop_continues_the_schedule_as_cut(tmp_path):
    """A stop mid-turn (here during PPO's turn, between its rollouts, with SAC's gradient steps for the rollout
    still owed) ends that turn at the next chunk and checkpoints there; the resumed run then equals the run whose
    turn was cut at that chunk and that went on without stopping: every scalar row and event, bit for bit."""
    from helpers import tiny_coop_recipe

    from chdrl.coop.run import Run
    from chdrl.core.runlog import RunLog
    from chdrl.core.safety import RunStopped, clear_turn_cut, request_turn_cut

    recipe = tiny_coop_recipe(
        ROOT / "recipes/cspc_hopper.yaml",
        ["agents.sac.updates_per_step=0.25", "checkpoint.every=null"],
        steps=2000,
        warmup=400,
        T=600,
    )  # warm-up 0-400, CEM 400-1000, PPO 1000-1600 (cut at 1400), SAC 1400-2000
    AT = 1200  # after PPO's first rollout of its turn (1000-1600): the next rollout, ending at 1400, ends the turn

    def cut_hook(run: Run, stop: bool):
        fired = []

        def hook(chunk):
            if not fired and run.pool.summed_steps >= AT:
                fired.append(run.pool.summed_steps)
                if stop:
                    run.checkpoints.signals._handle(signal.SIGTERM, None)  # what the signal handler does
                else:
                    request_turn_cut()
            elif fired and len(fired) == 1 and chunk.last_of_turn:
                fired.append(run.pool.summed_steps)
                clear_turn_cut()  # (the cut run goes on)

        run.add_hook(hook)
        return fired

    log_a = RunLog(recipe, root=tmp_path / "a")
    run_a = Run(recipe, log_a, progress=False)
    fired = cut_hook(run_a, stop=False)
    run_a.train()
    log_a.close()
    assert fired == [AT, 1400]
    ppo_turns = (log_a.dir / "scalars/ppo/turn_steps.csv").read_text().split()
    assert ppo_turns[0] == "1400,400.0"  # the cut turn: 400 of its 600 steps

    log_b = RunLog(recipe, root=tmp_path / "b")
    run_b = Run(recipe, log_b, progress=False)
    cut_hook(run_b, stop=True)
    with pytest.raises(RunStopped) as stopped:
        run_b.train(handle_signals=True)  # chdrl train's checkpoint-on-signal
    log_b.close()
    assert stopped.value.summed_step == 1400
    state = load_checkpoint(latest_checkpoint(log_b.dir))
    assert state["hooks"]["replay"]["owed"] > 0  # the rollout's gradient steps: made after the resume
    log_b = RunLog(recipe, existing=log_b.dir)
    resumed = Run(recipe, log_b, progress=False)
    resumed.load_state_dict(state)
    resumed.train()
    log_b.close()
    assert _scalars(log_a.dir) == _scalars(log_b.dir)
    assert _events(log_a.dir) == _events(log_b.dir)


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
    # the command's entry point in this process (tests/test_cli.py runs the real command line's exit 2)
    assert main(["train", "--resume", str(tmp_path / "nope"), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "not found" in err and "Traceback" not in err and err.strip().count("\n") == 0, err
    (tmp_path / "empty").mkdir()
    assert main(["train", "--resume", str(tmp_path / "empty"), "--no-progress"]) == 2
    assert "not a chdrl run directory" in capsys.readouterr().err
    (tmp_path / "empty" / "recipe.yaml").write_text(recipe_file.read_text())
    assert main(["train", "--resume", str(tmp_path / "empty"), "--no-progress"]) == 2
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
