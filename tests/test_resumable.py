"""The resumable training sampler: order and draws are pure functions of (seed, pass, batch)."""

from __future__ import annotations

import pytest
import torch
from torch.utils.data import ConcatDataset, Dataset

from depth360.data.io import DataError
from depth360.data.resumable import (
    POSITION_KEY,
    ResumableSampler,
    ResumableTrainData,
    TrainSources,
    check_batches,
    keyed_item,
    sample_key,
)


class Numbers(Dataset):
    def __init__(self, n: int) -> None:
        self.n = n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, key):
        i, gen = sample_key(key)
        return i, float(torch.rand((), generator=gen))


def _sampler(start=(0, 0), rank=0, world=1, seed=3):
    sources = TrainSources({"real": Numbers(12), "sim": Numbers(5)})
    return ResumableSampler(sources, {"real": 2, "sim": 2}, seed, start, num_replicas=world, rank=rank)


def _batches(sampler):
    keys = list(iter(sampler))
    return [keys[i : i + sampler.batch_size] for i in range(0, len(keys), sampler.batch_size)]


def test_passes_cycle_the_shorter_source_and_resume_mid_pass():
    s = _sampler()
    assert s.batches_per_pass == 6 and len(s) == 6 * 4
    first, second = _batches(s), _batches(s)
    assert [b[0][3] for b in first] == [(0, j) for j in range(6)]
    assert [b[0][3] for b in second] == [(1, j) for j in range(6)]
    real = [k[1] for b in first for k in b if k[0] == "real"]
    assert sorted(real) == list(range(12))  # every real sample once per pass
    sim = [k[1] for b in first[:2] for k in b if k[0] == "sim"]
    assert len(set(sim)) == 4  # 2 slots of 2 per cycle of the 5 sim samples, no repeat within one
    assert first != second  # a new order each pass
    # A sampler started at (0, 4) yields exactly the rest of pass 0, then pass 1 from its start.
    resumed = _sampler(start=(0, 4))
    assert _batches(resumed) == first[4:]
    assert _batches(resumed) == second
    # The same keys in another process (nothing depends on the global RNG).
    torch.manual_seed(123)
    assert _batches(_sampler()) == first


def test_ranks_take_disjoint_slots():
    a, b = _sampler(rank=0, world=2), _sampler(rank=1, world=2)
    assert a.batches_per_pass == 3
    for ba, bb in zip(_batches(a), _batches(b)):
        real_a = {k[1] for k in ba if k[0] == "real"}
        real_b = {k[1] for k in bb if k[0] == "real"}
        assert not real_a & real_b
        assert {k[2] for k in ba}.isdisjoint({k[2] for k in bb})  # different draw seeds


def test_draws_follow_the_key_through_concat_datasets():
    concat = ConcatDataset([Numbers(3), Numbers(4)])
    assert keyed_item(concat, 5, 7) == (2, float(torch.rand((), generator=torch.Generator().manual_seed(7))))
    assert keyed_item(concat, 5, 7) == keyed_item(concat, 5, 7)


def test_a_source_without_a_full_batch_is_an_error():
    with pytest.raises(
        DataError, match=r"/d \(split 'train'\): 3 usable training sample\(s\), fewer than one batch of 4"
    ):
        check_batches({"sim": 3}, {"sim": 4}, {"sim": "/d (split 'train')"})


class _Module(ResumableTrainData):
    def _tracked_next(self):
        return None


def test_worker_processes_change_no_batch():
    # data.num_workers is a speed setting only (0 on 2 cores, docs/performance.md): with two worker
    # processes the loader must yield exactly the samples and draws of the in-process one.
    def batches(workers: int) -> list:
        loader = _Module().resumable_loader(
            {"real": Numbers(12), "sim": Numbers(5)},
            {"real": 2, "sim": 2},
            {"real": "r", "sim": "s"},
            workers,
            3,
        )
        return [
            {k: (v[0].tolist(), v[1].tolist()) for k, v in b.items() if k != POSITION_KEY} for b in loader
        ]

    in_process, workers = batches(0), batches(2)
    assert len(in_process) == 6 and in_process == workers
    assert len({tuple(b["real"][1]) for b in in_process}) == 6  # the draws differ between samples
