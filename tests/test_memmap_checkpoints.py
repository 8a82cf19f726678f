"""A memmap replay memory (``memory.storage: memmap``) restores as it was at its checkpoint: the rows written after it
are reverted from an undo journal, each file is checked against the checksum recorded with the checkpoint, a
fallback to an older checkpoint restores the older memory, and a damaged or truncated file is named, never trained
on (chdrl/memory/storage.py, chdrl/core/checkpoint.py)."""

import os
import shutil
from pathlib import Path

import pytest
import torch
from helpers import checkpoint_roundtrip
from tensordict import TensorDict

from chdrl.core.checkpoint import (
    FILES_KEY,
    CorruptCheckpoint,
    load_checkpoint,
    referenced_files,
    resume_checkpoint,
    save_checkpoint,
)
from chdrl.core.errors import ChdrlError
from chdrl.memory import TRANSITION_KEYS, LocalGlobalMemory
from chdrl.memory.storage import MemoryFilesError, file_checksum, row_checksum

torch.set_num_threads(1)

ROOT = Path(__file__).resolve().parents[1]
OBS, ACT = 3, 2
SIZES = dict(global_capacity=64, local_capacity=16, p_local=0.5, min_local=4, batch_size=8, keys=TRANSITION_KEYS)


def episode(gen, T, first_id):
    """Random transitions; observation[:, 0] is a unique transition id (which rows a memory holds)."""
    obs = torch.randn(T, OBS, generator=gen)
    obs[:, 0] = torch.arange(first_id, first_id + T, dtype=torch.float32)
    done = torch.zeros(T, 1, dtype=torch.bool)
    done[-1] = True
    return TensorDict(
        {
            "observation": obs,
            "action": torch.randn(T, ACT, generator=gen),
            ("next", "observation"): torch.randn(T, OBS, generator=gen),
            ("next", "reward"): torch.randn(T, 1, generator=gen),
            ("next", "done"): done,
            ("next", "terminated"): done.clone(),
        },
        batch_size=[T],
    )


class Feed:
    """The same episodes into several memories (global and local both written: every episode qualifies)."""

    def __init__(self, seed=0):
        self.gen, self.next_id = torch.Generator().manual_seed(seed), 0

    def __call__(self, memories, n_episodes, T=10):
        for _ in range(n_episodes):
            ep = episode(self.gen, T, self.next_id)
            self.next_id += T
            for mem in memories:
                mem.add_episode(ep.clone(), from_global_agent=True)


def memmap(path, seed=0):
    return LocalGlobalMemory(seed=seed, storage="memmap", path=path, **SIZES)


def in_ram(seed=0):
    return LocalGlobalMemory(seed=seed, **SIZES)


def contents(mem):
    """Every row in use of both members, as TensorDicts."""
    return {name: member.get(torch.arange(len(member))).clone() for name, member in mem.storage.members().items()}


def assert_same_memory(mem, twin, draws=20):
    assert (mem.len_global, mem.len_local) == (twin.len_global, twin.len_local)
    ours, theirs = contents(mem), contents(twin)
    for name in ours:
        for key in TRANSITION_KEYS:
            assert torch.equal(ours[name][key], theirs[name][key]), (name, key)
    for _ in range(draws):  # the same next batches: same rows, same generator states
        a, b = mem.sample(), twin.sample()
        assert (a == b).all()
    assert (mem.sample_global(5) == twin.sample_global(5)).all()


def test_the_checksum_is_the_documented_row_hash_and_sees_one_changed_byte_or_two_swapped_rows():
    mask = (1 << 64) - 1

    def mix(x):
        x ^= x >> 30
        x = (x * 0xBF58476D1CE4E5B9) & mask
        x ^= x >> 27
        x = (x * 0x94D049BB133111EB) & mask
        return x ^ (x >> 31)

    golden = 0x9E3779B97F4A7C15
    rows = torch.randn(7, 3, generator=torch.Generator().manual_seed(0))  # 12 bytes a row: three 4-byte words
    index = torch.arange(10, 17)
    words = rows.view(torch.int32).tolist()
    coeff = [mix((j + 1) * golden & mask) | 1 for j in range(3)]
    expected = sum(
        mix((sum(c * w for c, w in zip(coeff, row)) + (i + 1) * golden) & mask) for i, row in zip(index.tolist(), words)
    )
    assert row_checksum(rows, index) == expected & mask
    assert row_checksum(rows[:4], index[:4]) + row_checksum(rows[4:], index[4:]) & mask == expected & mask
    changed = rows.clone()
    changed.view(torch.uint8)[3, 5] ^= 1
    assert row_checksum(changed, index) != row_checksum(rows, index)
    assert row_checksum(rows[[1, 0, 2, 3, 4, 5, 6]], index) != row_checksum(rows, index)
    flags = torch.tensor([[True], [False], [True]])
    assert file_checksum(flags, 2) == row_checksum(flags[:2], torch.arange(2))


def test_a_resume_sees_the_memory_exactly_as_it_was_at_its_checkpoint(tmp_path):
    """The files are live: rows written after the checkpoint (the ring wrapping over the checkpoint's rows, in both
    members) were kept; a resume mixed them in (with a warning) or trained on them."""
    feed, mm, ram = Feed(), memmap(tmp_path), in_ram()
    feed([mm, ram], 9)  # global 64 of 90 (wrapped), local full
    saved = checkpoint_roundtrip(mm.state_dict())
    saved_ram = checkpoint_roundtrip(ram.state_dict())
    assert FILES_KEY in saved["buffer"]["_storage"]["global"] and len(list(referenced_files(saved))) == 2
    for _ in range(5):
        mm.sample()
    feed([mm], 8)  # more than a whole ring of global (and local) written after the checkpoint
    resumed, twin = memmap(tmp_path, seed=5), in_ram(seed=5)
    resumed.load_state_dict(saved)
    twin.load_state_dict(saved_ram)
    assert_same_memory(resumed, twin)
    # the resumed memory goes on writing and checkpointing as the in-RAM one does
    feed([resumed, twin], 3)
    again, twin_again = memmap(tmp_path, seed=6), in_ram(seed=6)
    again.load_state_dict(checkpoint_roundtrip(resumed.state_dict()))
    twin_again.load_state_dict(checkpoint_roundtrip(twin.state_dict()))
    assert_same_memory(again, twin_again)


def test_the_in_ram_memory_and_what_a_memmap_memory_samples_are_unchanged_by_checkpoints(tmp_path):
    """The default storage keeps its transitions in the state (no files referenced); a memmap memory checkpointed
    every few writes samples what an in-RAM memory never checkpointed samples (marks draw no random numbers)."""
    feed, mm, ram = Feed(seed=1), memmap(tmp_path), in_ram()
    state = ram.state_dict()
    assert not list(referenced_files(state))
    for step in range(12):
        feed([mm, ram], 2)
        if step % 3 == 0:
            mm.state_dict()
        for _ in range(3):
            assert (mm.sample() == ram.sample()).all()
    feed([ram], 1)
    copy = in_ram(seed=9)
    copy.load_state_dict(checkpoint_roundtrip(ram.state_dict()))
    assert_same_memory(copy, ram, draws=0)


def _run_with_memory(tmp_path):
    """A run folder whose memory lives beside its checkpoints, as chdrl's runs keep it."""
    run = tmp_path / "run"
    return run, memmap(run / "checkpoints" / "memory")


def test_a_fallback_to_the_older_of_two_checkpoints_restores_the_older_memory(tmp_path, capsys):
    """Every checkpoint shared the one memory folder: a fallback to an older checkpoint got the newer memory."""
    run, mm = _run_with_memory(tmp_path)
    feed, ram = Feed(seed=2), in_ram()
    twins = {}
    for step in (100, 200, 300):  # keep=2: 200 and 300 kept
        feed([mm, ram], 6)
        save_checkpoint(run, step, {"summed_steps": step, "memory": mm.state_dict()}, keep=2)
        twins[step] = checkpoint_roundtrip(ram.state_dict())
    feed([mm], 5)  # written after the newest checkpoint (a crash before the next one)
    newest = run / "checkpoints" / "checkpoint_000000000300.pt"
    data = bytearray(newest.read_bytes())
    data[len(data) // 2] ^= 0xFF
    newest.write_bytes(bytes(data))
    moved = tmp_path / "moved"
    shutil.move(run, moved)  # a run folder that moved: its memory is found beside its checkpoints
    state = resume_checkpoint(moved)
    err = capsys.readouterr().err
    assert state["summed_steps"] == 200 and newest.name in err and "resuming from the older" in err
    resumed, twin = memmap(moved / "checkpoints" / "memory", seed=3), in_ram(seed=3)
    resumed.load_state_dict(state["memory"])
    twin.load_state_dict(twins[200])
    assert_same_memory(resumed, twin)


def test_a_save_keeps_only_the_journals_its_kept_checkpoints_need(tmp_path):
    """The disk a checkpoint costs: the old content of the rows in use overwritten since the oldest kept checkpoint
    (row bytes plus an 8-byte index each), not a copy of the memory."""
    run, mm = _run_with_memory(tmp_path)
    feed = Feed(seed=5)
    for step in (100, 200, 300, 400):  # each after 60 writes: the 64-row global ring wraps in every period
        feed([mm], 6)
        save_checkpoint(run, step, {"summed_steps": step, "memory": mm.state_dict()}, keep=2)
    feed([mm], 2)
    undo = run / "checkpoints" / "memory" / "global" / "undo"
    # checkpoint 300 is mark 2: the journals after it (3, closed by checkpoint 400's mark, and 4, the live one)
    assert sorted(p.name for p in undo.glob("*.undo")) == ["000000000003.undo", "000000000004.undo"]
    row = sum(leaf[0].numel() * leaf.element_size() for leaf in contents(mm)["global"].values(True, True))
    journaled = sum(p.stat().st_size for p in undo.glob("*.undo"))
    # 80 rows (60 + 20) with their indices, two headers, one end, and a record (its size) per episode of 10
    assert journaled == 80 * (row + 8) + 2 * 32 + 24 + 8 * 8


def test_a_fallback_whose_memory_cannot_be_restored_refuses_in_one_line(tmp_path, capsys):
    run, mm = _run_with_memory(tmp_path)
    feed = Feed(seed=3)
    for step in (100, 200):
        feed([mm], 7)
        save_checkpoint(run, step, {"summed_steps": step, "memory": mm.state_dict()}, keep=2)
    feed([mm], 7)
    newest = run / "checkpoints" / "checkpoint_000000000200.pt"
    newest.write_bytes(newest.read_bytes()[:100])  # truncated
    for journal in (run / "checkpoints" / "memory" / "global" / "undo").glob("000000000002.undo"):
        journal.unlink()  # (lost): the rows written after checkpoint 100 cannot be reverted
    with pytest.raises(CorruptCheckpoint) as info:
        resume_checkpoint(run)
    message = str(info.value)
    assert "\n" not in message and "checkpoint_000000000100.pt" in message and "000000000002.undo" in message
    assert "cannot be restored exactly" in message
    assert capsys.readouterr().err.count("\n") == 1  # the newest one's warning


def _damage(folder: Path, what: str) -> Path:
    if what == "truncated":
        path = folder / "observation.memmap"
        assert path.stat().st_size > 10_000
        os.truncate(path, 10_000)
    else:  # random bytes over rows in use that no write after the checkpoint touched
        path = folder / "action.memmap"
        data = bytearray(path.read_bytes())
        data[8:72] = os.urandom(64)
        path.write_bytes(bytes(data))
    return path


@pytest.mark.parametrize("what", ["truncated", "random bytes"])
def test_a_truncated_or_damaged_memory_file_is_named_on_resume(tmp_path, capsys, what):
    """A truncated observation.memmap was zero-extended back to its size when opened, random bytes in action.memmap
    were trained on (the run then stopped on a non-finite loss): both went unseen."""
    run = tmp_path / "run"
    path = run / "checkpoints" / "memory"
    big = dict(SIZES, global_capacity=1000)
    mm = LocalGlobalMemory(seed=0, storage="memmap", path=path, **big)
    feed = Feed(seed=4)
    for step in (100, 200):
        feed([mm], 40)
        save_checkpoint(run, step, {"summed_steps": step, "memory": mm.state_dict()}, keep=2)
    feed([mm], 5)
    damaged = _damage(path / "global", what)
    with pytest.raises(CorruptCheckpoint) as info:
        resume_checkpoint(run)
    message = str(info.value)
    assert "\n" not in message and str(damaged) in message and "checkpoint_000000000100.pt" in message
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(damaged) in err and "checkpoint_000000000200.pt" in err
    state = load_checkpoint(run / "checkpoints" / "checkpoint_000000000200.pt")
    with pytest.raises(MemoryFilesError, match=damaged.name):  # the memory's own load refuses it too
        LocalGlobalMemory(seed=0, storage="memmap", path=path, **big).load_state_dict(state["memory"])


def _scalars(run_dir: Path) -> dict[str, str]:
    return {
        p.relative_to(run_dir).as_posix(): p.read_text()
        for p in sorted((run_dir / "scalars").rglob("*.csv"))
        if p.name != "wall_time_s.csv"
    }


def test_a_run_resumed_from_its_older_checkpoint_computes_what_it_computed_uninterrupted(tmp_path, capsys, tiny_sac):
    """A 400-step SAC run with a 150-transition memory in files (the ring wraps between its checkpoints at 200 and
    400): with the newest checkpoint damaged, the resume from 200 trains on the memory of 200 and ends with every
    scalar row of the uninterrupted run; a truncated memory file is named and refused in one line."""
    from chdrl.coop.run import Run

    overrides = [*tiny_sac, "checkpoint.every=200", "memory.storage=memmap", "memory.global_capacity=150"]
    run_dir = Run.from_recipe(ROOT / "recipes/pendulum/sac.yaml", overrides, run_dir=tmp_path).fit().run_dir
    uninterrupted = _scalars(run_dir)
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    newest = run_dir / "checkpoints" / "checkpoint_000000000400.pt"
    data = bytearray(newest.read_bytes())
    data[len(data) // 2] ^= 0xFF
    newest.write_bytes(bytes(data))
    resumed = Run.resume(run_dir)
    assert resumed.pool.summed_steps == 200 and "resuming from the older" in capsys.readouterr().err
    resumed.fit()
    assert _scalars(run_dir) == uninterrupted
    observation = copy / "checkpoints" / "memory" / "global" / "observation.memmap"
    os.truncate(observation, observation.stat().st_size // 2)
    with pytest.raises(ChdrlError) as info:
        Run.resume(copy)
    assert "\n" not in str(info.value) and str(observation) in str(info.value) and "truncated" in str(info.value)
