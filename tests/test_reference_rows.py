"""Metrics that a perfect prediction passes and a trivial one fails.

Every test table carries two reference rows computed through the model's own evaluation path:
``oracle`` (the GT in the network's output parametrisation, through its ``[min_depth, max_depth]``
clamp, seen through the true lens) and ``constant`` (each image's median GT everywhere). The oracle
must score Abs-Rel <= 0.01 and delta < 1.25 >= 0.99 on every set; a constant must not.
"""

from __future__ import annotations

import hydra
import lightning as L
import pytest
import torch
from helpers import TINY, compose_train
from helpers_kitti import write_kitti_raw

from depth360.data.kitti import KittiDataModule, export_gt
from depth360.module import Depth360Module


def _test(cfg_overrides, tmp_path, sim_cache):
    cfg = compose_train([*TINY, *cfg_overrides], tmp_path, sim_cache)
    dm = hydra.utils.instantiate(cfg.data, _convert_="all")
    model = hydra.utils.instantiate(cfg.model, _convert_="all")
    trainer = L.Trainer(
        accelerator="cpu", logger=False, enable_progress_bar=False, enable_checkpointing=False
    )
    trainer.test(model, datamodule=dm, verbose=False)
    return model.test_results


@pytest.fixture(scope="module")
def builtin_results(sim_cache, tmp_path_factory):
    return _test([], tmp_path_factory.mktemp("ref"), sim_cache)


@pytest.mark.parametrize("name", ["sim", "real"])
def test_oracle_passes_and_constant_fails_on_the_fisheye_sets(builtin_results, name):
    r = builtin_results
    for view in ("oracle", "oracle/z80"):
        for ms in ("", "_ms"):
            assert r[f"test/{name}/{view}/abs_rel{ms}"] <= 0.01, (view, ms)
            assert r[f"test/{name}/{view}/a1{ms}"] >= 0.99, (view, ms)
    assert r[f"test/{name}/constant/abs_rel_ms"] > 0.1
    assert r[f"test/{name}/constant/a1_ms"] < 0.9
    # The headline (range), Z near the axis and the paper's full-circle Z are all reported.
    for key in ("abs_rel", "z80/abs_rel", "z/abs_rel", "floor/abs_rel"):
        assert f"test/{name}/{key}" in r


def test_z_output_clamp_cuts_off_the_rim(sim_cache, tmp_path):
    """Why the fisheye default predicts range: with Z-depth, ``min_depth`` clamps the valid GT near the
    90-degree rim (Z -> 0 there), so even a perfect network cannot score the oracle's zero."""
    z = _test(["model.depth_output=z", "model.min_depth=0.1"], tmp_path, sim_cache)
    assert z["test/sim/oracle/abs_rel"] > 0.01
    assert z["test/sim/oracle/z80/abs_rel"] <= 0.01  # near the axis the clamp does not bite


def test_oracle_passes_on_kitti(tmp_path):
    root = write_kitti_raw(tmp_path / "raw")
    export_gt(root, root / "splits" / "eigen", progress=False)
    dm = KittiDataModule(
        str(root),
        str(root / "splits" / "eigen_zhou"),
        str(root / "splits" / "eigen"),
        lens_size=(64, 128),
        batch_size=2,
        eval_batch_size=4,
        num_workers=0,
        flip_prob=0.0,
    )
    model = Depth360Module(
        lens_size=(64, 128),
        n_lenses=1,
        max_depth=100.0,
        camera={"model": "pinhole", "pinhole": (0.58, 1.92, 0.0, 0.0)},
        loss={"automask": True, "depth": False, "fcl": False, "lbl": False, "pose": False},
        evaluation={"min_depth": 1e-3, "max_depth": 80.0},
    )
    trainer = L.Trainer(
        accelerator="cpu", logger=False, enable_progress_bar=False, enable_checkpointing=False
    )
    torch.manual_seed(0)
    trainer.test(model, datamodule=dm, verbose=False)
    r = model.test_results
    assert r["test/kitti/oracle/abs_rel"] <= 0.01 and r["test/kitti/oracle/a1"] >= 0.99
    assert r["test/kitti/oracle/abs_rel_ms"] <= 0.01
    assert r["test/kitti/constant/abs_rel_ms"] > 0.1
    assert "test/kitti/z80/abs_rel" not in r  # a pinhole set without range GT reports Z only
