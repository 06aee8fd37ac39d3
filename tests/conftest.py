import os
from pathlib import Path

import pytest
import torch

os.environ.setdefault("WANDB_MODE", "offline")
os.environ.setdefault("WANDB_SILENT", "true")
os.environ.setdefault("KINETO_LOG_LEVEL", "5")


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)
    yield


@pytest.fixture(scope="session")
def sim_cache(tmp_path_factory) -> Path:
    """A cache folder holding the simulator's ``tiny`` preset, generated once per test session."""
    from depth360.sim import ensure_builtin

    cache = tmp_path_factory.mktemp("depth360_cache")
    ensure_builtin("tiny", cache_dir=cache, progress=False)
    return cache
