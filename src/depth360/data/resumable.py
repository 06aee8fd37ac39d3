"""Exactly resumable training data: sample order and per-sample random draws as pure functions.

A run interrupted at any step and resumed from its checkpoint must see the same batches, with the
same source frames and flips, as the uninterrupted run. Nothing here keeps a random-number state:

* **Order.** :class:`ResumableSampler` yields, for pass ``p`` (an epoch) and batch ``j``, the samples
  of every training source (``real``, ``sim``) from permutations seeded by ``(seed, source, pass,
  cycle)``. A source with fewer batches than the longest one is cycled with a fresh permutation, as
  Lightning's ``max_size_cycle`` did, so one loader yields the whole ``{source: batch}`` dict.
* **Draws.** Each sample key carries a seed derived from ``(seed, source, pass, batch slot, item)``;
  the dataset draws its source offset and flip from a generator seeded with it
  (:func:`sample_key`), never from the global RNG, so neither prefetching nor worker processes
  change what a sample is.
* **Position.** Each batch carries its ``(pass, batch)`` position; the data module records the
  position of every batch Lightning hands to training (``on_before_batch_transfer``). The loader is
  stateful in Lightning's sense: its ``state_dict`` (in the checkpoint's loop state) is the position
  after the last batch *trained* (Lightning's processed-batch count, so the batch Lightning
  prefetched but did not train is not lost); on resume Lightning calls ``load_state_dict`` before
  iterating and the sampler starts there.

Under DDP the sampler is a :class:`~torch.utils.data.DistributedSampler` (Lightning keeps it): rank
``r`` of ``W`` takes global batch slot ``j * W + r``.
"""

from __future__ import annotations

import bisect
import logging
import os
from collections import OrderedDict
from collections.abc import Iterator, Mapping
from typing import Any

import torch
from torch.utils.data import ConcatDataset, DataLoader, Dataset, DistributedSampler, Subset, default_collate

from depth360.data.io import DataError
from depth360.utils.rng import stream_seed

log = logging.getLogger(__name__)

#: Batch key of the ``(pass, batch)`` position; the data module removes it before the module sees it.
POSITION_KEY = "_data_position"


def global_seed(seed: int | None = None) -> int:
    """``seed``, else the run's seed (``lightning.seed_everything`` sets ``PL_GLOBAL_SEED``), else 0."""
    if seed is not None:
        return int(seed)
    return int(os.environ.get("PL_GLOBAL_SEED", 0))


def sample_key(key: Any) -> tuple[int, torch.Generator | None]:
    """A dataset index: ``i`` (draws from the global RNG) or ``(i, seed)`` (draws from a generator)."""
    if isinstance(key, tuple | list):
        index, seed = key
        return int(index), torch.Generator().manual_seed(int(seed))
    return int(key), None


def keyed_item(dataset: Dataset, index: int, seed: int) -> Any:
    """``dataset[(index, seed)]``, through ``ConcatDataset`` / ``Subset`` wrappers."""
    if isinstance(dataset, ConcatDataset):
        part = bisect.bisect_right(dataset.cumulative_sizes, index)
        offset = dataset.cumulative_sizes[part - 1] if part else 0
        return keyed_item(dataset.datasets[part], index - offset, seed)
    if isinstance(dataset, Subset):
        return keyed_item(dataset.dataset, int(dataset.indices[index]), seed)
    return dataset[(index, seed)]


class TrainSources(Dataset):
    """The training datasets of a data module behind one map-style dataset addressed by sample keys."""

    def __init__(self, datasets: Mapping[str, Dataset]) -> None:
        self.datasets = dict(datasets)

    def __len__(self) -> int:
        return sum(len(d) for d in self.datasets.values())  # type: ignore[arg-type]

    def __getitem__(self, key: tuple[str, int, int, tuple[int, int]]) -> tuple[str, Any, tuple[int, int]]:
        source, index, seed, position = key
        return source, keyed_item(self.datasets[source], index, seed), position


def collate_sources(items: list[tuple[str, Any, tuple[int, int]]]) -> dict[str, Any]:
    """``[(source, item, position), ...]`` -> ``{source: collated batch, POSITION_KEY: (pass, batch)}``."""
    groups: dict[str, list[Any]] = {}
    for source, item, _ in items:
        groups.setdefault(source, []).append(item)
    batch: dict[str, Any] = {s: default_collate(v) for s, v in groups.items()}
    batch[POSITION_KEY] = torch.tensor(items[0][2], dtype=torch.long)
    return batch


class ResumableSampler(DistributedSampler):
    """Sample keys of every training source, batch-major, as a pure function of (seed, pass, batch).

    Args:
        sources: the training datasets by name (their order is the batch's key order).
        batch_sizes: samples per step of each source.
        seed: the run's seed.
        start: ``(pass, batch)`` of the first batch of the first pass (resume).
        num_replicas, rank: distributed world (default: the initialised process group, else 1 / 0).
    """

    def __init__(
        self,
        sources: TrainSources,
        batch_sizes: Mapping[str, int],
        seed: int,
        start: tuple[int, int] = (0, 0),
        num_replicas: int | None = None,
        rank: int | None = None,
    ) -> None:
        if num_replicas is None or rank is None:
            dist = torch.distributed.is_available() and torch.distributed.is_initialized()
            num_replicas = torch.distributed.get_world_size() if dist else 1
            rank = torch.distributed.get_rank() if dist else 0
        super().__init__(
            sources, num_replicas=num_replicas, rank=rank, shuffle=True, seed=seed, drop_last=True
        )
        self.sizes = {name: len(d) for name, d in sources.datasets.items()}  # type: ignore[arg-type]
        self.batch_sizes = {name: int(batch_sizes[name]) for name in self.sizes}
        # Global batch slots per pass over each source (a batch of every rank is one slot).
        self.slots = {name: self.sizes[name] // self.batch_sizes[name] for name in self.sizes}
        self.batches_per_pass = max(self.slots[name] // self.num_replicas for name in self.sizes)
        self.batch_size = sum(self.batch_sizes.values())
        self._next = (int(start[0]), int(start[1]))
        self._start_position = self._next

    def fingerprint(self) -> dict[str, Any]:
        """What the positions refer to (a checkpoint of other data cannot resume exactly)."""
        return {"sizes": dict(self.sizes), "batch_sizes": dict(self.batch_sizes), "world": self.num_replicas}

    def __len__(self) -> int:
        return self.batches_per_pass * self.batch_size

    def set_epoch(self, epoch: int) -> None:
        """Ignored: the pass number is part of the sampler's own position (resumed from checkpoints)."""

    def __iter__(self) -> Iterator[tuple[str, int, int, tuple[int, int]]]:
        pass_index, first = self._next
        self._next = (pass_index + 1, 0)
        return self._keys(pass_index, first)

    def _keys(self, pass_index: int, first: int) -> Iterator[tuple[str, int, int, tuple[int, int]]]:
        perms: dict[tuple[str, int], torch.Tensor] = {}
        for j in range(first, self.batches_per_pass):
            slot = j * self.num_replicas + self.rank
            for name, size in self.sizes.items():
                bs, slots = self.batch_sizes[name], self.slots[name]
                cycle, within = divmod(slot, slots)
                if (name, cycle) not in perms:
                    if len(perms) > 8:
                        perms.clear()
                    g = torch.Generator().manual_seed(stream_seed(self.seed, name, pass_index, cycle))
                    perms[(name, cycle)] = torch.randperm(size, generator=g)
                indices = perms[(name, cycle)][within * bs : (within + 1) * bs].tolist()
                for k, index in enumerate(indices):
                    draw = stream_seed(self.seed, "draw", name, pass_index, slot, k)
                    yield name, int(index), draw, (pass_index, j)


class ResumableLoader(DataLoader):
    """The training DataLoader, stateful in Lightning's sense (``state_dict`` / ``load_state_dict``).

    Lightning saves ``state_dict()`` in the checkpoint's loop state and calls ``load_state_dict`` on
    resume before it iterates: the position is that of the next batch to *train* (the data module
    tracks it, see :class:`ResumableTrainData`), not of the next batch the loader would fetch.
    """

    def __init__(self, *args: Any, owner: ResumableTrainData | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.owner = owner

    def state_dict(self) -> dict[str, Any]:
        sampler = self.sampler
        assert isinstance(sampler, ResumableSampler)
        position = self.owner._tracked_next() if self.owner is not None else None
        if position is None:  # no batch trained in this process: where it started
            position = sampler._start_position
        return {"train_position": list(position), "train_fingerprint": sampler.fingerprint()}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        sampler = self.sampler
        assert isinstance(sampler, ResumableSampler)
        if "train_position" not in state_dict:
            return
        if state_dict.get("train_fingerprint") not in (None, sampler.fingerprint()):
            log.warning(
                "resume: the checkpoint's training data (%s) differ from this run's (%s); "
                "the data order cannot continue exactly",
                state_dict.get("train_fingerprint"),
                sampler.fingerprint(),
            )
        position = tuple(int(x) for x in state_dict["train_position"])
        sampler._next = sampler._start_position = position  # type: ignore[assignment]


def check_batches(
    sizes: Mapping[str, int],
    batch_sizes: Mapping[str, int],
    where: Mapping[str, str],
    batch_keys: Mapping[str, str] | None = None,
) -> None:
    """A training source that yields no full batch is an error naming the split, its size and the batch."""
    world = 1
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        world = torch.distributed.get_world_size()
    for name, size in sizes.items():
        need = batch_sizes[name] * world
        key = (batch_keys or {}).get(name, f"data.batch_size_{name}")
        if size < need:
            procs = f" x {world} processes" if world > 1 else ""
            raise DataError(
                f"{where[name]}: {size} usable training sample(s), fewer than one batch of "
                f"{batch_sizes[name]}{procs} ({key}); this split would yield no batch"
            )


class ResumableTrainData:
    """Mixin for LightningDataModules: one resumable training loader and its position in checkpoints."""

    _sampler: ResumableSampler | None = None

    def resumable_loader(
        self,
        datasets: Mapping[str, Dataset],
        batch_sizes: Mapping[str, int],
        where: Mapping[str, str],
        num_workers: int,
        seed: int | None = None,
        batch_keys: Mapping[str, str] | None = None,
    ) -> DataLoader:
        """The training loader over ``datasets`` (one batch of ``batch_sizes[name]`` of each per step).

        ``where`` names each dataset for errors (its root and split), ``batch_keys`` the config key of
        each batch size (default ``data.batch_size_<name>``).
        """
        sources = TrainSources(datasets)
        sizes = {k: len(d) for k, d in datasets.items()}  # type: ignore[arg-type]
        check_batches(sizes, batch_sizes, where, batch_keys)
        # A reloaded loader continues where training is (a resume's position arrives through
        # ResumableLoader.load_state_dict).
        start = self._tracked_next() or (0, 0)
        sampler = ResumableSampler(sources, batch_sizes, global_seed(seed), start)
        self._sampler = sampler
        self._handed: OrderedDict[int, tuple[int, int]] = OrderedDict()
        return ResumableLoader(
            sources,
            sampler=sampler,
            batch_size=sampler.batch_size,
            drop_last=True,
            collate_fn=collate_sources,
            num_workers=num_workers,
            persistent_workers=num_workers > 0,
            # Worker seeds from their own generator: iterating never touches the global RNG.
            generator=torch.Generator().manual_seed(global_seed(seed)),
            pin_memory=False,
            owner=self,
        )

    # ------------------------------------------------------------------ Lightning hooks
    def on_before_batch_transfer(self, batch: Any, dataloader_idx: int) -> Any:
        if isinstance(batch, dict) and POSITION_KEY in batch:
            batch = dict(batch)
            position = batch.pop(POSITION_KEY)
            trainer = getattr(self, "trainer", None)
            if trainer is not None and self._sampler is not None:
                # This batch's index among all training batches = batches processed before it.
                index = trainer.fit_loop.epoch_loop.batch_progress.total.processed
                self._handed[index] = (int(position[0]), int(position[1]))
                while len(self._handed) > 16:
                    self._handed.popitem(last=False)
        return batch

    def _tracked_next(self) -> tuple[int, int] | None:
        """The position after the last batch training processed (None before the first one)."""
        trainer = getattr(self, "trainer", None)
        handed = getattr(self, "_handed", None)
        if trainer is None or not handed or self._sampler is None:
            return None
        done = trainer.fit_loop.epoch_loop.batch_progress.total.processed
        last = handed.get(done - 1)
        if last is None:
            return None
        pass_index, j = last[0], last[1] + 1
        per_pass = self._sampler.batches_per_pass
        limit = trainer.num_training_batches
        if isinstance(limit, int | float) and limit == limit and limit != float("inf"):
            per_pass = min(per_pass, int(limit))
        if j >= per_pass:
            pass_index, j = pass_index + 1, 0
        return pass_index, j
