import os
import shutil
from pathlib import Path

import pytest
import torch

os.environ.setdefault("WANDB_MODE", "offline")
os.environ.setdefault("WANDB_SILENT", "true")
os.environ.setdefault("KINETO_LOG_LEVEL", "5")
if os.environ.get("PYTEST_XDIST_WORKER"):
    # One core per pytest-xdist worker: more torch threads than cores would oversubscribe them, and
    # spinning OpenMP threads that lose their core make a step many times slower. Subprocesses
    # (the CLI tests) inherit the setting.
    os.environ["OMP_NUM_THREADS"] = "1"
    torch.set_num_threads(1)


#: Test files that share a pytest-xdist worker: test_experiments adds a temporary experiment file
#: for a moment, which the sweep tests would otherwise see in the middle of their own checks.
_SHARED_WORKER = {"test_sweeps": "test_experiments"}


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (``make test``: ``-n 2 --dist loadgroup``) every test file runs on one worker,
    in order, so its module-scoped fixtures (trained checkpoints, generated data) are built once."""
    for item in items:
        name = item.module.__name__.rsplit(".", 1)[-1]
        item.add_marker(pytest.mark.xdist_group(_SHARED_WORKER.get(name, name)))


@pytest.fixture(autouse=True)
def _seed():
    torch.manual_seed(0)
    yield


@pytest.fixture(scope="session")
def sim_cache(tmp_path_factory) -> Path:
    """A cache folder holding the simulator's ``tiny`` preset, generated once per test run.

    Under pytest-xdist the workers share it (the run's temp folder, above each worker's own): the first
    to ask for a dataset renders it while the others wait on its lock (``ensure_builtin``), so the tiny
    preset and the clean sequences several files use are rendered once, not once per worker."""
    from depth360.sim import ensure_builtin

    base = tmp_path_factory.getbasetemp()
    cache = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "depth360_cache"
    cache.mkdir(exist_ok=True)
    ensure_builtin("tiny", cache_dir=cache, progress=False)
    return cache


@pytest.fixture(scope="module")
def module_tmp(tmp_path_factory, request) -> Path:
    """A folder for one test file's trained runs, removed when the file is done: a checkpoint is about
    300 MB (the networks and Adam's moments), and pytest would otherwise keep every one of them to the
    end of the session (with ``tmp_path_retention_policy = "failed"``, only tests' own folders go)."""
    out = tmp_path_factory.mktemp(request.module.__name__.rsplit(".", 1)[-1])
    yield out
    shutil.rmtree(out, ignore_errors=True)
