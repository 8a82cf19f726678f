"""LocalGlobalMemory through TorchRL's replay-buffer API: extend / add / sample, dumps / loads, memmap storage,
transforms, prefetch and a TorchRL trainer hook (paper Algorithm 2 l.9-13, Algorithm 3 l.3-8)."""

import pickle
import warnings

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import ReplayBuffer, TensorDictReplayBuffer
from torchrl.trainers import ReplayBufferTrainer

from chdrl.memory import (
    TO_LOCAL,
    TRANSITION_KEYS,
    BernoulliSampler,
    LocalGlobalMemory,
    LocalGlobalStorage,
    LocalGlobalWriter,
    MemmapFilesStorage,
)
from chdrl.memory.config import MemoryConfig

torch.set_num_threads(1)

OBS, ACT = 3, 2


def transitions(T, mark=0.0, start_id=0, batch=None):
    """observation[:, 0] is a marker, observation[:, 1] a unique transition id."""
    obs = torch.full((T, OBS), float(mark))
    obs[:, 1] = torch.arange(start_id, start_id + T, dtype=torch.float32)
    done = torch.zeros(T, 1, dtype=torch.bool)
    done[-1] = True
    td = TensorDict(
        {
            "observation": obs,
            "action": torch.zeros(T, ACT),
            ("next", "observation"): obs + 0.5,
            ("next", "reward"): torch.ones(T, 1),
            ("next", "done"): done,
            ("next", "terminated"): done.clone(),
            "episode_reward": torch.zeros(T, 1),
        },
        batch_size=[T],
    )
    return td.reshape(*batch) if batch else td


def ids(storage):
    return storage.get(torch.arange(len(storage)))["observation"][:, 1].tolist()


def marked(p_local=0.3, seed=0, **kw):
    """Global holds only marker-0 data, local only marker-1 data; local is ready."""
    mem = LocalGlobalMemory(
        global_capacity=400,
        local_capacity=100,
        p_local=p_local,
        min_local=100,
        batch_size=16,
        seed=seed,
        **kw,
        keys=TRANSITION_KEYS,
    )
    for i in range(4):
        mem.add_episode(transitions(25, mark=1.0, start_id=25 * i), from_global_agent=True)
    mem.extend(transitions(400, mark=0.0, start_id=1000))
    assert mem.local_ready and (mem.len_global, mem.len_local) == (400, 100)
    return mem


def assert_same_draws(a, b, n=40):
    for _ in range(n):
        x, y = a.sample(), b.sample()
        assert a.last_from_local == b.last_from_local
        assert (x == y).all()


def test_is_one_torchrl_buffer():
    mem = marked()
    assert isinstance(mem, ReplayBuffer) and isinstance(mem, TensorDictReplayBuffer)
    assert isinstance(mem.storage, LocalGlobalStorage) and isinstance(mem.sampler, BernoulliSampler)
    assert isinstance(mem.writer, LocalGlobalWriter)
    assert len(mem) == len(mem.storage) == mem.len_global == 400
    assert mem.storage.global_storage is mem.global_buffer.storage
    assert mem.storage.local_storage is mem.local_buffer.storage
    # the views share the member storages' index generators (and writers: one cursor per memory)
    assert mem.global_buffer._rng is mem.storage.global_storage._rng
    assert mem.writer.global_writer is mem.global_buffer.writer
    assert mem.stats()["size"] == 400 and mem.write_count == 500


def test_extend_writes_global_and_routes_to_local_entry():
    mem = LocalGlobalMemory(
        global_capacity=50, local_capacity=10, min_local=0, batch_size=4, seed=0, keys=TRANSITION_KEYS
    )
    td = transitions(12, batch=(3, 4))  # any batch shape, flattened
    mem.extend(td)
    assert (mem.len_global, mem.len_local) == (12, 0)
    assert set(td.keys(True, True)) == set(transitions(1).keys(True, True))  # caller's data untouched
    assert set(mem.global_buffer.storage._storage.keys(True, True)) == set(TRANSITION_KEYS)
    flagged = transitions(6, start_id=100)
    flagged[TO_LOCAL] = torch.tensor([True, False, True, False, False, True])
    mem.extend(flagged)
    assert (mem.len_global, mem.len_local) == (18, 3)
    assert ids(mem.local_buffer.storage) == [100, 102, 105]
    assert mem.add(transitions(1, start_id=200)[0]) == 18 and mem.len_global == 19
    nolocal = LocalGlobalMemory(
        global_capacity=50, local_capacity=10, min_local=0, use_local=False, seed=0, keys=TRANSITION_KEYS
    )
    nolocal.extend(flagged)
    assert (nolocal.len_global, nolocal.len_local) == (6, 0)


def test_sample_info_and_iteration():
    mem = marked(p_local=0.5, seed=1)
    for _ in range(20):
        batch, info = mem.sample(return_info=True)
        assert set(batch.keys(True, True)) == set(TRANSITION_KEYS)
        marks = batch["observation"][:, 0]
        assert info["from_local"] == mem.last_from_local == bool(marks[0] == 1) and (marks == marks[0]).all()
    for i, batch in enumerate(mem):  # TorchRL iteration: one sample() per step
        assert batch.batch_size == torch.Size([16])
        if i == 5:
            break
    assert mem.n_batches == 26


def test_bernoulli_fraction_through_replay_buffer_trainer():
    """TorchRL's trainer hook samples from the memory (Algorithm 3) and feeds its extend (global only)."""
    mem = marked(p_local=0.3, seed=123)
    hook = ReplayBufferTrainer(mem, batch_size=8)
    n_local = 0
    for _ in range(3000):
        marks = hook.sample(None)["observation"][:, 0]
        assert (marks == marks[0]).all() and marks.shape == (8,)
        n_local += bool(marks[0] == 1)
    assert abs(n_local / 3000 - 0.3) <= 0.03 and mem.n_local_batches == n_local
    hook.extend(transitions(5, mark=2.0))
    assert (mem.len_global, mem.len_local) == (400, 100)
    newest = mem.global_buffer.storage.get(torch.arange(100, 105))["observation"][:, 0]
    assert (newest == 2.0).all()  # the 5 oldest slots (at the write cursor) rewritten
    copy = LocalGlobalMemory(
        global_capacity=400, local_capacity=100, p_local=0.3, min_local=100, batch_size=16, seed=9, keys=TRANSITION_KEYS
    )
    ReplayBufferTrainer(copy).load_state_dict(hook.state_dict())
    assert_same_draws(mem, copy)


@pytest.mark.parametrize("storage", ["memory", "memmap"])
def test_dumps_loads_round_trip(tmp_path, storage):
    kw = dict(storage=storage, path=tmp_path / "live") if storage == "memmap" else {}
    mem = marked(p_local=0.5, seed=3, **kw)
    for _ in range(7):
        mem.sample()
    mem.dumps(tmp_path / "dump")
    kw2 = dict(storage=storage, path=tmp_path / "other") if storage == "memmap" else {}
    back = LocalGlobalMemory(
        global_capacity=400,
        local_capacity=100,
        p_local=0.1,
        min_local=3,
        batch_size=2,
        seed=77,
        **kw2,
        keys=TRANSITION_KEYS,
    )
    back.loads(tmp_path / "dump")
    assert (back.p_local, back.min_local, back.batch_size) == (0.5, 100, 16)
    assert (back.n_batches, back.n_local_batches) == (mem.n_batches, mem.n_local_batches)
    assert ids(back.global_buffer.storage) == ids(mem.global_buffer.storage)
    assert_same_draws(mem, back)
    for m in (mem, back):  # write cursors restored
        m.add_episode(transitions(30, mark=5.0, start_id=9000), from_global_agent=True)
    assert ids(back.local_buffer.storage) == ids(mem.local_buffer.storage)
    assert_same_draws(mem, back)


def test_memmap_state_dict_references_files_and_restores_exactly(tmp_path):
    kw = dict(global_capacity=400, local_capacity=100, p_local=0.5, min_local=10, batch_size=16)
    ram = LocalGlobalMemory(seed=8, **kw, keys=TRANSITION_KEYS)
    mm = LocalGlobalMemory(seed=8, storage="memmap", path=tmp_path, **kw, keys=TRANSITION_KEYS)
    for m in (ram, mm):
        m.add_episode(transitions(150, mark=1.0), from_global_agent=True)  # local full (FIFO), global not
        m.add_transitions(transitions(50, start_id=500))
    assert_same_draws(ram, mm)
    assert isinstance(mm.storage.global_storage, MemmapFilesStorage)
    saved_ram, saved_mm = ram.state_dict(), mm.state_dict()
    assert len(pickle.dumps(saved_ram)) > sum(mm.storage_nbytes().values())
    assert len(pickle.dumps(saved_mm)) < 20_000  # the files' folders, lengths, cursors and generator states
    # the live memory goes on writing global only (slots past the checkpoint's length): still exact
    mm.add_transitions(transitions(60, mark=9.0, start_id=700))
    resumed = LocalGlobalMemory(seed=0, storage="memmap", path=tmp_path, **kw, keys=TRANSITION_KEYS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        resumed.load_state_dict(saved_mm)
    assert resumed.len_global == 200
    assert_same_draws(ram, resumed)
    # a write into the full local memory after the checkpoint overwrote some of its transitions: the undo journal
    # restores them, so the memory is exactly the checkpoint's again, without a word
    resumed.add_episode(transitions(4, mark=3.0), from_global_agent=True)
    again = LocalGlobalMemory(seed=0, storage="memmap", path=tmp_path, **kw, keys=TRANSITION_KEYS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again.load_state_dict(saved_mm)
    assert ids(again.local_buffer.storage) == ids(ram.local_buffer.storage)


def test_memmap_loads_an_in_ram_state_and_refuses_the_reverse(tmp_path):
    kw = dict(global_capacity=100, local_capacity=20, p_local=0.5, min_local=5, batch_size=4)
    ram = LocalGlobalMemory(seed=1, **kw, keys=TRANSITION_KEYS)
    ram.add_episode(transitions(30, mark=1.0), from_global_agent=True)
    mm = LocalGlobalMemory(seed=2, storage="memmap", path=tmp_path, **kw, keys=TRANSITION_KEYS)
    mm.load_state_dict(ram.state_dict())  # tensors copied into the files
    assert (tmp_path / "local" / "observation.memmap").exists()
    assert_same_draws(ram, mm)
    with pytest.raises(ValueError, match="memmap"):
        LocalGlobalMemory(seed=0, **kw, keys=TRANSITION_KEYS).load_state_dict(mm.state_dict())
    with pytest.raises(FileNotFoundError, match="no memory files"):
        LocalGlobalMemory(
            seed=0, storage="memmap", path=tmp_path / "elsewhere", **kw, keys=TRANSITION_KEYS
        ).load_state_dict(mm.state_dict())


def test_transform_applies_to_sampled_batches():
    mem = marked(p_local=0.5, seed=4)
    mem.append_transform(lambda td: td.set("twice_mark", td["observation"][:, 0] * 2))
    for _ in range(10):
        batch = mem.sample()
        assert torch.equal(batch["twice_mark"], batch["observation"][:, 0] * 2)
    assert "twice_mark" not in mem.sample_global(4).keys()  # global_buffer has its own (no) transform
    built = LocalGlobalMemory(
        global_capacity=50,
        local_capacity=10,
        min_local=0,
        batch_size=4,
        seed=0,
        transform=lambda td: td.exclude("action"),
        keys=TRANSITION_KEYS,
    )
    built.extend(transitions(10))
    assert "action" not in built.sample().keys()


def test_prefetch_draws_the_same_batches_in_order():
    ahead, plain = marked(p_local=0.5, seed=6, prefetch=1), marked(p_local=0.5, seed=6)
    assert_same_draws(ahead, plain, n=60)
    assert ahead.local_fraction == plain.local_fraction
    two = marked(p_local=0.5, seed=6, prefetch=2)
    for _ in range(30):  # threads may draw out of order, but each batch stays pure and attributed
        marks = two.sample()["observation"][:, 0]
        assert (marks == marks[0]).all() and two.last_from_local == bool(marks[0] == 1)
    # the queued batch is part of the checkpoint (TorchRL's prefetch state)
    state = ahead.state_dict()
    assert len(state["buffer"]["_prefetch_state"]["queue"]) == 1
    resumed = marked(p_local=0.1, seed=0, prefetch=1)
    resumed.load_state_dict(state)
    assert_same_draws(resumed, ahead)


def test_arguments_validated_by_memory_config():
    assert MemoryConfig().storage == "memory"
    with pytest.raises(ValueError, match="storage"):
        MemoryConfig(storage="disk")
    with pytest.raises(ValueError, match="storage"):
        LocalGlobalMemory(storage="disk", keys=TRANSITION_KEYS)
    with pytest.raises(ValueError, match="path"):
        LocalGlobalMemory(storage="memmap", keys=TRANSITION_KEYS)
    with pytest.raises(ValueError, match="device"):
        LocalGlobalMemory(storage="memmap", path="memory-files", device="cuda", keys=TRANSITION_KEYS)
    with pytest.raises(TypeError, match="global_capacity: .*valid integer"):
        LocalGlobalMemory(global_capacity=None, keys=TRANSITION_KEYS)
    with pytest.raises(ValueError, match=r"^p_local: Input should be less than or equal to 1, got 1.5$"):
        LocalGlobalMemory(p_local=1.5, keys=TRANSITION_KEYS)
    with pytest.raises(ValueError, match=r"^min_local \(11\) must be <= local_capacity \(10\)$"):
        LocalGlobalMemory(local_capacity=10, min_local=11, keys=TRANSITION_KEYS)
    mem = LocalGlobalMemory(
        global_capacity=1e3, local_capacity=10, min_local=5, keys=TRANSITION_KEYS
    )  # as recipes: 1e3 is an int
    assert mem.global_capacity == 1000 and type(mem.global_capacity) is int


def _collector_batch(T: int, dones: list[int], truncs: list[int] = (), traj_ids=None, flag_shape=(1,)):
    """A collector-like batch [T] with rewards 1..T and done / truncated flags of shape [T, *flag_shape]."""
    done = torch.zeros(T, *flag_shape, dtype=torch.bool)
    trunc = torch.zeros(T, *flag_shape, dtype=torch.bool)
    done[list(dones)] = True
    trunc[list(truncs)] = True
    td = TensorDict(
        {
            "observation": torch.arange(T, dtype=torch.float32)[:, None].expand(T, 3).clone(),
            "action": torch.zeros(T, 2),
            ("next", "observation"): torch.zeros(T, 3),
            ("next", "reward"): torch.arange(1, T + 1, dtype=torch.float32)[:, None],
            ("next", "done"): done | trunc,
            ("next", "terminated"): done,
            ("next", "truncated"): trunc,
        },
        batch_size=[T],
    )
    if traj_ids is not None:
        td.set(("collector", "traj_ids"), torch.tensor(traj_ids))
    return td


@pytest.mark.parametrize("flag_shape", [(), (1,)])
def test_split_episodes_uses_done_truncated_and_traj_ids(flag_shape):
    from chdrl.memory import split_episodes

    batch = _collector_batch(10, dones=[2], truncs=[5], flag_shape=flag_shape)
    finished, unfinished = split_episodes(batch)
    assert [ep.shape[0] for ep in finished] == [3, 3] and [ep.shape[0] for ep in unfinished] == [4]
    # a collector that reset without a flag (traj_ids change at step 7): the piece before it is unfinished
    batch = _collector_batch(10, dones=[2], traj_ids=[0, 0, 0, 1, 1, 1, 1, 2, 2, 2], flag_shape=flag_shape)
    finished, unfinished = split_episodes(batch)
    assert [ep.shape[0] for ep in finished] == [3] and [ep.shape[0] for ep in unfinished] == [4, 3]
    # two envs [N, T]: each row on its own
    finished, unfinished = split_episodes(torch.stack([_collector_batch(4, [1]), _collector_batch(4, [3])]))
    assert [ep.shape[0] for ep in finished] == [2, 4] and [ep.shape[0] for ep in unfinished] == [2]


def test_add_collector_batch_gates_each_finished_episode():
    """The memory rule per episode: the first episode's return (1+2+3 = 6) is below R_m = 10, the second's
    (4+5+6+7 = 22) above it; the unfinished tail goes to global only."""
    mem = LocalGlobalMemory(
        global_capacity=100, local_capacity=100, min_local=0, batch_size=2, seed=0, keys=TRANSITION_KEYS
    )
    gates = mem.add_collector_batch(_collector_batch(9, dones=[2, 6]), from_global_agent=True, min_score=10.0)
    assert gates == [False, True] and mem.len_global == 9 and mem.len_local == 4
    mem.add_collector_batch(
        _collector_batch(9, dones=[2, 6]), from_global_agent=False, accepted_transfer=False, min_score=-1e9
    )
    assert mem.len_local == 4  # a local agent that received no transfer: global only


def test_add_episode_refuses_two_episodes():
    mem = LocalGlobalMemory(
        global_capacity=100, local_capacity=100, min_local=0, batch_size=2, seed=0, keys=TRANSITION_KEYS
    )
    with pytest.raises(ValueError, match="add_episode takes one episode, but an episode ends at step 2 of 8"):
        mem.add_episode(_collector_batch(8, dones=[2, 7]), from_global_agent=True)
    with pytest.raises(ValueError, match="traj_ids differ"):
        mem.add_episode(_collector_batch(4, dones=[3], traj_ids=[0, 0, 1, 1]), from_global_agent=True)
    assert mem.len_global == 0
    assert mem.add_episode(_collector_batch(8, dones=[7]), from_global_agent=True)  # one episode, to local too


def test_a_to_local_mask_of_torchrl_flag_shape():
    """``TO_LOCAL`` shaped [T, 1], like TorchRL's done flags, with mixed values: the True rows go to local."""
    mem = LocalGlobalMemory(
        global_capacity=100, local_capacity=100, min_local=0, batch_size=2, seed=0, keys=TRANSITION_KEYS
    )
    batch = _collector_batch(6, dones=[5]).select(*TRANSITION_KEYS)
    batch.set(TO_LOCAL, torch.tensor([[True], [False], [True], [False], [False], [True]]))
    mem.extend(batch)
    assert mem.len_global == 6 and mem.len_local == 3
    stored = mem.local_buffer.storage.get(torch.arange(3))["observation"][:, 0]
    assert stored.tolist() == [0.0, 2.0, 5.0]


@pytest.mark.parametrize(
    "flag,error,words",
    [
        (lambda T: torch.ones(T, 2, dtype=torch.bool), ValueError, "does not fit"),
        (lambda T: torch.ones(T, 3, dtype=torch.bool), ValueError, "does not fit"),
        (lambda T: torch.full((T,), 0.2), TypeError, "dtype torch.float32"),
        (lambda T: torch.ones(T, dtype=torch.int64), TypeError, "dtype torch.int64"),
    ],
)
def test_a_to_local_flag_of_the_wrong_shape_or_dtype_is_one_line_and_writes_nothing(flag, error, words):
    """[T, 2] was a raw tensordict IndexError; [T, 3] and a float 0.2 were taken as True, silently."""
    mem = LocalGlobalMemory(
        global_capacity=50, local_capacity=10, min_local=0, batch_size=4, seed=0, keys=TRANSITION_KEYS
    )
    td = transitions(6)
    td.set(TO_LOCAL, flag(6))
    with pytest.raises(error, match=words) as info:
        mem.extend(td)
    assert "\n" not in str(info.value) and TO_LOCAL in str(info.value)
    assert (mem.len_global, mem.len_local) == (0, 0)


def test_a_collectors_150_frame_batches_reach_the_memory_as_whole_episodes_through_the_stitcher():
    """Pendulum's episodes are 200 steps and TorchRL's collector hands out 150 frames a batch, so every episode
    straddles two batches. Through an EpisodeStitcher the memory gates each whole episode on its whole return:
    local memory holds exactly the episodes whose return beats the threshold, each 200 steps long."""
    from torchrl.collectors import Collector

    from chdrl.core.envs import make_env
    from chdrl.memory import EpisodeStitcher

    torch.manual_seed(0)
    env = make_env("Pendulum-v1", seed=0)
    collector = Collector(env, policy=None, frames_per_batch=150, total_frames=700)  # random actions
    mem = LocalGlobalMemory(global_capacity=1000, local_capacity=1000, min_local=0, batch_size=4, seed=0)
    stitcher = EpisodeStitcher()
    frames, gates = [], []
    threshold = -1400.0
    for batch in collector:
        frames.append(batch.clone())
        gates += mem.add_collector_batch(batch, from_global_agent=True, min_score=threshold, stitcher=stitcher)
    collector.shutdown()
    rewards = torch.cat([f["next", "reward"].reshape(-1) for f in frames])
    returns = [float(rewards[200 * k : 200 * (k + 1)].sum()) for k in range(3)]  # 750 frames: 3 episodes and 150
    assert len(gates) == 3 and gates == [r > threshold for r in returns] and 0 < sum(gates) < 3
    assert mem.len_global == 600 and mem.len_local == 200 * sum(gates)
    local = mem.local_buffer.storage.get(torch.arange(mem.len_local))
    assert float(local["next", "reward"].sum()) == pytest.approx(sum(r for r, g in zip(returns, gates) if g), rel=1e-5)
    (tail,) = stitcher.flush()  # the fourth episode, still running: global memory only (no return yet)
    assert tail.shape[0] == 150 and stitcher.flush() == []
    mem.add_transitions(tail)
    assert (mem.len_global, mem.len_local) == (750, 200 * sum(gates))
    with pytest.raises(TypeError, match="EpisodeStitcher"):
        mem.add_collector_batch(frames[0], from_global_agent=True, stitcher=[])
