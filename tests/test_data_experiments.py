"""Tables II and III as experiments: paper schedules, and `train.py +experiment=<row>` on small trees."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import torch
from helpers import run_train
from helpers_kitti import (
    theta_frame,
    write_cityscapes,
    write_folder_dataset,
    write_kitti_odometry,
    write_kitti_raw,
)
from hydra import compose, initialize_config_dir

from depth360 import CONF_DIR
from depth360.data.import_theta import ThetaImportConfig, import_theta
from depth360.data.kitti import export_gt

CONF = CONF_DIR
ROWS = {  # experiment -> (data target, camera model)
    "kitti_monodepth2_pinhole": ("kitti.KittiDataModule", "pinhole"),
    "kitti_ours_known": ("kitti.KittiDataModule", "known"),
    "kitti_ours_learned": ("kitti.KittiDataModule", "learned"),
    "kitti_ours_learned_mixed": ("mixed.MixedDataModule", "learned"),
    "kitti_odom_ours_learned": ("odometry.KittiOdometryDataModule", "learned"),
    "kitti_odom_monodepth2": ("odometry.KittiOdometryDataModule", "pinhole"),
}


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One torch thread: these tiny CPU runs gain nothing from two, and oversubscribed cores
    (parallel test runs) make OpenMP's spinning threads many times slower."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def compose_row(name: str, overrides: list[str] = ()):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("train", overrides=[f"+experiment={name}", *overrides])


@pytest.mark.parametrize("name", ROWS)
def test_rows_carry_the_paper_schedule(name):
    root = "data.kitti_root=/data/kitti" if "mixed" in name else "data.root=/data/kitti"
    cfg = compose_row(name, [root, "paths.output_dir=/tmp/o", "paths.cache_dir=/tmp/c"])
    target, camera = ROWS[name]
    assert cfg.data._target_ == f"depth360.data.{target}" and cfg.camera.model == camera
    assert cfg.data.batch_size == 12 and list(cfg.data.lens_size) == [192, 640]
    assert (cfg.trainer.max_epochs, cfg.trainer.max_steps) == (20, -1)
    assert (cfg.model.optim.lr, cfg.model.optim.step_size) == (1e-4, 15)
    assert (cfg.model.n_lenses, cfg.model.max_depth) == (1, 100.0)
    assert (cfg.model.evaluation.min_depth, cfg.model.evaluation.max_depth) == (1e-3, 80.0)
    loss = cfg.loss
    assert (
        loss.automask and not (loss.depth or loss.fcl or loss.lbl or loss.pose) and loss.image and loss.smooth
    )
    if camera == "pinhole":
        assert list(cfg.camera.pinhole) == [1.16, 3.84, 0.0, 0.0]
    if camera == "known":
        lens = cfg.camera.known.front
        assert (lens.family, lens.fx, lens.fy, lens.cx, lens.cy) == ("pinhole", 1.16, 3.84, 0.0, 0.0)
    if camera == "learned":
        assert cfg.camera.r_range[0] <= 1.2 and cfg.camera.r_range[1] >= 4.0  # KITTI's r = (1.20, 3.97)
    if "odom" in name:
        assert list(cfg.data.test_sequences) == [9, 10] and cfg.callbacks.model_checkpoint.monitor is None
        assert (cfg.report.table, cfg.optimized_metric) == ("III", "test/odom_09/ate_mean")
    else:
        assert cfg.callbacks.model_checkpoint.monitor == "val/kitti/abs_rel_ms"
        assert (cfg.report.table, cfg.report.eval_set, cfg.report.median_scaled) == ("II", "kitti", True)
        assert cfg.optimized_metric == "test/kitti/abs_rel_ms" and cfg.report.paper.abs_rel <= 0.115


@pytest.fixture(scope="module")
def trees(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("trees")
    kitti = write_kitti_raw(tmp / "kitti", right=False)
    export_gt(kitti, kitti / "splits" / "eigen", progress=False)
    frames = tmp / "theta"
    frames.mkdir()
    for i in range(5):
        cv2.imwrite(str(frames / f"{i:03d}.png"), theta_frame(5 * i))
    log = tmp / "velocities.csv"
    np.savetxt(
        log,
        np.stack([np.arange(0, 1.0, 0.1), np.full(10, 0.3), np.zeros(10)], 1),
        delimiter=",",
        header="time,v,omega",
        comments="",
    )
    import_theta(
        ThetaImportConfig(
            input=str(frames), velocities=str(log), out=str(tmp / "gs"), fps=10.0, progress=False
        )
    )
    return {
        "kitti": kitti,
        "odom": write_kitti_odometry(tmp / "odometry"),
        "cityscapes": write_cityscapes(tmp / "cityscapes", frames=range(5)),
        "folder": write_folder_dataset(tmp / "bike"),
        "gs": tmp / "gs",
        "tmp": tmp,
    }


@pytest.mark.parametrize("name", ROWS)
def test_fast_dev_run_of_each_row(name, trees, tmp_path, capsys):
    """`python train.py +experiment=<row> trainer.fast_dev_run=true data.<root>=<tree>`, CPU-sized:
    it trains a step, validates, tests and prints the row's table (Eigen metrics or ATE)."""
    if "mixed" in name:
        roots = [
            f"data.kitti_root={trees['kitti']}",
            f"data.cityscapes_root={trees['cityscapes']}",
            f"data.folder_roots=[{trees['folder']}]",
            f"data.gs_root={trees['gs']}",
        ]
    else:
        roots = [f"data.root={trees['odom' if 'odom' in name else 'kitti']}"]
    small = ["data.lens_size=[64,128]", "data.batch_size=2", "data.eval_batch_size=4", "data.num_workers=0"]
    overrides = [f"+experiment={name}", "trainer.fast_dev_run=true", "trainer.accelerator=cpu", "logger=csv"]
    results = run_train([*overrides, *roots, *small], tmp_path / "out", trees["tmp"] / "cache")
    table = capsys.readouterr().out
    assert f"Depth360 test results ({name}" in table
    if "odom" in name:
        for key in (
            "test/odom_09/ate_mean",
            "test/odom_09/ate_std",
            "test/odom_10/ate_mean",
            "test/odom_10/ate_std",
        ):
            assert math.isfinite(results[key]) and f"| {key[5:]} |" in table
    else:
        metrics = [
            results[f"test/kitti/{m}_ms"] for m in ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")
        ]
        assert all(math.isfinite(v) for v in metrics) and 0 < metrics[0] < 10
        assert "| kitti (median-scaled) |" in table
        if name != "kitti_monodepth2_pinhole":  # the axisymmetric rows also compare with the true camera
            assert math.isfinite(results["test/kitti/camera/front/ray_err_median_deg"])
