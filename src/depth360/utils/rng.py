"""Randomness that resumes exactly: seeds that are pure functions of the run's counters."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from contextlib import contextmanager

import torch


def stream_seed(*parts: object) -> int:
    """A 63-bit seed that is a pure function of ``parts`` (stable across processes and runs)."""
    digest = hashlib.blake2b(repr(parts).encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") & ((1 << 63) - 1)


@contextmanager
def seeded_rng(device: torch.device, *parts: object) -> Iterator[None]:
    """Inside: torch's default generators (CPU and ``device``) seeded from ``parts``; outside: unchanged.

    A training step drawn this way (``parts = (seed, rank, step, batch)``) draws the same numbers in
    an uninterrupted run and in one resumed from a checkpoint, whatever ran before it.
    """
    device = torch.device(device)
    devices = (
        [device.index if device.index is not None else torch.cuda.current_device()]
        if device.type == "cuda"
        else []
    )
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(stream_seed(*parts))
        yield
