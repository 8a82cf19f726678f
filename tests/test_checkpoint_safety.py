"""Checkpoints load without running code from the file (weights_only), and old ones say how to convert."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from forked_cli import study_runs_forked
from tensordict import TensorDict

from chdrl.core.checkpoint import CheckpointError, decode, encode, load_checkpoint, save_checkpoint

ROOT = Path(__file__).resolve().parents[1]


class _Payload:
    """Unpickling this runs a shell command: what a crafted checkpoint does."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def _crafted_run(tmp_path) -> tuple[Path, Path]:
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "recipe.yaml").write_text((ROOT / "recipes/pendulum/sac.yaml").read_text())
    marker = tmp_path / "MARKER"
    torch.save({"format": 2, "x": _Payload(marker)}, run / "checkpoints" / "checkpoint_000000001000.pt")
    return run, marker


def test_a_crafted_checkpoint_runs_nothing_and_is_one_line(tmp_path, capsys):
    from chdrl.cli import main

    run, marker = _crafted_run(tmp_path)
    with pytest.raises(CheckpointError, match="needs code to load"):
        load_checkpoint(run / "checkpoints" / "checkpoint_000000001000.pt")
    # `chdrl train --resume` through its entry point in this process (suite time; the study test below has the
    # crafted checkpoint met by a run process of its own)
    assert main(["train", "--resume", str(run), "--no-progress"]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "checkpoint_000000001000.pt" in lines[0] and "needs code to load" in lines[0]
    assert not marker.exists()


def test_state_round_trips_through_the_plain_form(tmp_path):
    state = {
        "td": TensorDict({"a": torch.arange(3.0), "n": {"b": torch.ones(2, 1)}}, batch_size=[]),
        "np_rng": np.random.RandomState(3).get_state(),
        "arr": np.arange(4, dtype=np.uint32),
        "tup": (1, 2.5, "x"),
        "scalar": np.float32(1.5),
        "nested": [{"k": None}, b"raw"],
    }
    path = save_checkpoint(tmp_path, 7, state)
    back = load_checkpoint(path)
    assert torch.equal(back["td"]["n", "b"], state["td"]["n", "b"]) and back["td"].batch_size == torch.Size([])
    np.random.set_state(back["np_rng"])  # a numpy RNG state numpy accepts
    assert back["np_rng"][1].dtype == np.uint32 and back["arr"].dtype == np.uint32
    assert back["tup"] == (1, 2.5, "x") and back["scalar"] == 1.5 and back["nested"] == [{"k": None}, b"raw"]
    with pytest.raises(CheckpointError, match="cannot checkpoint a value of type object"):
        encode({"x": object()})
    assert decode(encode(state["tup"])) == state["tup"]


@pytest.mark.filterwarnings("ignore:'chdrl.core.checkpoint' found in sys.modules:RuntimeWarning")  # runpy's note
def test_a_format_1_checkpoint_is_refused_then_converted_on_request(tmp_path, monkeypatch, capsys):
    import runpy

    path = tmp_path / "checkpoint_000000000005.pt"
    torch.save({"format": 1, "td": TensorDict({"a": torch.ones(2)}, [2]), "rng": np.random.get_state()}, path)
    with pytest.raises(CheckpointError, match=r"python -m chdrl.core.checkpoint convert"):
        load_checkpoint(path)
    # `python -m chdrl.core.checkpoint convert FILE` as that command runs it, in this process (no torch import)
    monkeypatch.setattr(sys, "argv", ["checkpoint.py", "convert", str(path)])
    with pytest.raises(SystemExit) as info:
        runpy.run_module("chdrl.core.checkpoint", run_name="__main__", alter_sys=True)
    assert info.value.code == 0, capsys.readouterr().err
    assert f"converted {path}" in capsys.readouterr().out
    assert torch.equal(load_checkpoint(path)["td"]["a"], torch.ones(2))


def test_a_replay_memory_resumes_through_a_checkpoint_file(tmp_path):
    """TensorDict state_dicts keep their batch sizes in ``_metadata``: the plain form keeps it, so a filled
    memory loaded from a checkpoint file samples exactly what the saved one would."""
    from chdrl.memory import TRANSITION_KEYS, LocalGlobalMemory

    def memory():
        return LocalGlobalMemory(
            global_capacity=64, local_capacity=16, min_local=4, batch_size=8, seed=3, keys=TRANSITION_KEYS
        )

    saved = memory()
    steps = 40
    saved.add_transitions(
        TensorDict(
            {
                "observation": torch.randn(steps, 3),
                "action": torch.randn(steps, 1),
                ("next", "observation"): torch.randn(steps, 3),
                ("next", "reward"): torch.randn(steps, 1),
                ("next", "done"): torch.zeros(steps, 1, dtype=torch.bool),
                ("next", "terminated"): torch.zeros(steps, 1, dtype=torch.bool),
            },
            batch_size=[steps],
        )
    )
    path = save_checkpoint(tmp_path, 1, {"memory": saved.state_dict(), "device": torch.device("cpu")})
    state = load_checkpoint(path)
    assert state["device"] == torch.device("cpu")
    loaded = memory()
    loaded.load_state_dict(state["memory"])
    for _ in range(3):
        a, b = saved.sample(), loaded.sample()
        assert torch.equal(a["observation"], b["observation"]) and torch.equal(a["action"], b["action"])


def test_a_study_does_not_run_a_crafted_checkpoint_it_finds(tmp_path, capsys):
    """``chdrl study`` resumes every run folder with a checkpoint: a crafted one in a shared study folder fails
    that run in one line and runs nothing."""
    import yaml

    from chdrl.cli import main
    from chdrl.lab.study import load_study, plan

    study = tmp_path / "study.yaml"
    study.write_text(
        yaml.safe_dump(
            {"recipes": [str(ROOT / "recipes/pendulum/sac.yaml")], "seeds": [0], "total_steps": 400, "out": "out"}
        )
    )
    (run,) = plan(load_study(study))
    run.dir.mkdir(parents=True)
    (run.dir / "recipe.yaml").write_text(yaml.safe_dump(run.resolved, sort_keys=False))
    (run.dir / "checkpoints").mkdir()
    marker = tmp_path / "MARKER"
    torch.save({"format": 2, "x": _Payload(marker)}, run.dir / "checkpoints" / "checkpoint_000000000200.pt")
    # the study in this process; its run, a process of its own (forked from this one, so the payload's class
    # would be found there), meets the crafted checkpoint
    with study_runs_forked():
        assert main(["study", str(study), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "1 of 1 runs failed" in err and "exit 2" in err, err
    assert "needs code to load" in (tmp_path / "out" / "logs" / f"{run.name}.log").read_text()
    assert not marker.exists()


def test_a_checkpoint_changed_in_place_is_caught_by_its_checksum_and_the_resume_falls_back(tmp_path, capsys):
    """Finite garbage of the same size inside the newest checkpoint was loaded and trained on; both headers
    overwritten gave a misleading 'format-1' hint. Each checkpoint's SHA-256 is written beside it."""
    import os

    import torch

    from chdrl.core.checkpoint import (
        CorruptCheckpoint,
        checksum_path,
        list_checkpoints,
        resume_checkpoint,
        save_checkpoint,
        verify_checkpoint,
    )

    run = tmp_path / "run"
    run.mkdir()
    for step in (100, 200, 300):
        save_checkpoint(run, step, {"summed_steps": step, "w": torch.full((64,), float(step))}, keep=2)
    kept = list_checkpoints(run)
    assert [p.name for p in kept] == ["checkpoint_000000000200.pt", "checkpoint_000000000300.pt"]
    assert sorted(p.name for p in kept[0].parent.glob("*.sha256")) == [p.name + ".sha256" for p in kept]
    assert all(verify_checkpoint(p) is True for p in kept)
    newest = kept[-1]
    size = newest.stat().st_size
    data = bytearray(newest.read_bytes())
    data[size // 2 : size // 2 + 64] = os.urandom(64)  # the same size, a changed middle
    newest.write_bytes(bytes(data))
    assert verify_checkpoint(newest) is False
    state = resume_checkpoint(run)
    err = capsys.readouterr().err
    assert state["summed_steps"] == 200 and "does not match the SHA-256" in err and newest.name in err
    assert err.count("\n") == 1
    older = kept[0]
    older.write_bytes(b"\0" * older.stat().st_size)  # both damaged: one line, no fallback left
    with pytest.raises(CorruptCheckpoint, match="does not match the SHA-256") as info:
        resume_checkpoint(run)
    assert "\n" not in str(info.value)
    checksum_path(older).unlink()  # an earlier chdrl's checkpoint: no checksum, loaded as it is (here: not loadable)
    assert verify_checkpoint(older) is None


def test_two_runs_cannot_share_a_checkpoint_folder_and_a_resume_reads_only_its_own(tmp_path, capsys, tiny_sac):
    """Two runs with one --run-name and one --checkpoint-dir, in two --run-dirs, both wrote <dir>/<name>/: each
    one's rotation could delete the other's checkpoints, and a resume took the other's newer one."""
    import shutil

    from chdrl.cli import main
    from chdrl.core.checkpoint import CheckpointError, resume_checkpoint

    recipe = Path(__file__).resolve().parents[1] / "recipes/pendulum/sac.yaml"
    tiny = [*tiny_sac, "checkpoint.every=200"]
    ckpt = tmp_path / "ckpt"
    first = [
        "train",
        str(recipe),
        *tiny,
        "--run-dir",
        str(tmp_path / "a"),
        "--run-name",
        "same",
        "--checkpoint-dir",
        str(ckpt),
        "--no-progress",
    ]
    assert main(first) == 0
    assert (ckpt / "same" / "owner.txt").read_text().strip() == str((tmp_path / "a" / "same").resolve())
    for name in [p.name for p in (ckpt / "same").glob("checkpoint_*")]:  # (no checkpoints left: the folder's claim)
        (ckpt / "same" / name).unlink()
    capsys.readouterr()
    second = [
        "train",
        str(recipe),
        *tiny,
        "seed=1",
        "--run-dir",
        str(tmp_path / "b"),
        "--run-name",
        "same",
        "--checkpoint-dir",
        str(ckpt),
        "--no-progress",
    ]
    assert main(second) == 2
    err = capsys.readouterr().err
    assert "belongs to run" in err and str(tmp_path / "a" / "same") in err and err.strip().count("\n") == 0
    assert not (tmp_path / "b" / "same").exists()  # refused before it started: nothing left behind
    shutil.copytree(tmp_path / "a" / "same", tmp_path / "c" / "same")  # another run directory, the same folder
    with pytest.raises(CheckpointError, match="belongs to run"):
        resume_checkpoint(tmp_path / "c" / "same", ckpt / "same")
