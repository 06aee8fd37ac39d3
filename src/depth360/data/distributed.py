"""Evaluation sampling under DDP.

Lightning's default distributed sampler pads each process's share of a validation or test set with
repeated samples so that all shares are equal; repeated images would then count twice in the
metrics. Evaluation loaders use an unrepeated sampler instead: every sample exactly once over the
processes (shares may differ by one; torchmetrics aggregates sums and counts, so that is exact).
"""

from __future__ import annotations

import torch
from lightning.pytorch.overrides.distributed import UnrepeatedDistributedSampler
from torch.utils.data import Dataset, Sampler


def eval_sampler(dataset: Dataset) -> Sampler | None:
    """An unrepeated distributed sampler inside an initialised process group, else None (sequential)."""
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        return UnrepeatedDistributedSampler(dataset, shuffle=False)
    return None
