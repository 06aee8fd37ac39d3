"""KITTI odometry: training items, 5-frame pose snippets with GT poses, ATE through trainer.test."""

from __future__ import annotations

import shutil

import lightning as L
import numpy as np
import pytest
import torch
from helpers_kitti import (
    ODOM_FRAMES,
    ODOM_SIZE,
    scaled_P,
    write_kitti_odometry,
    write_lines,
)

from depth360.data.io import DataError
from depth360.data.kitti import MONODEPTH2_K
from depth360.data.odometry import KittiOdometry, KittiOdometryDataModule
from depth360.metrics import snippet_ate
from depth360.module import Depth360Module

LENS = (64, 128)


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One torch thread: these tiny CPU runs gain nothing from two, and oversubscribed cores
    (parallel test runs) make OpenMP's spinning threads many times slower."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def odom(tmp_path_factory):
    return write_kitti_odometry(tmp_path_factory.mktemp("odom") / "odometry")


def datamodule(root, **kw):
    args = dict(lens_size=LENS, batch_size=2, eval_batch_size=3, num_workers=0, flip_prob=0.0)
    args.update(kw)
    return KittiOdometryDataModule(str(root), str(root / "splits" / "odom"), **args)


def test_training_items(odom):
    dm = datamodule(odom, intrinsics="calib")
    dm.setup("fit")
    assert len(dm.train_set) == 2 * (ODOM_FRAMES - 2)
    assert dm.val_dataloader() == []  # no depth GT: no validation
    batch = next(iter(dm.train_dataloader()))["real"]
    assert batch["target"].shape == (2, 1, 3, *LENS) and batch["sources"].shape == (2, 2, 1, 3, *LENS)
    assert batch["source_offsets"].tolist() == [[-1, 1]] * 2 and batch["mask"].all()
    sample = dm.train_set.samples[0]
    assert sample.target.name == "000001.png" and [p.name for p in sample.sources] == [
        "000000.png",
        "000002.png",
    ]
    P2 = scaled_P(2, ODOM_SIZE)
    h, w = ODOM_SIZE
    fx, cx = 2 * P2[0, 0] / w, 2 * (P2[0, 2] + 0.5) / w - 1
    assert batch["intrinsics"][0, 0, 0].item() == pytest.approx(fx, rel=1e-5)
    assert batch["intrinsics"][0, 0, 2].item() == pytest.approx(cx, abs=1e-5)


def test_snippets_and_gt_poses_of_the_image_camera(odom):
    dm = datamodule(odom)
    dm.setup("test")
    assert dm.test_names() == ["odom_09", "odom_10"] and dm.test_kinds() == ["pose", "pose"]
    assert dm.test_cameras() == [None, None]
    ds = dm.test_sets[0].dataset
    assert len(ds) == ODOM_FRAMES - 5 + 1  # snippets running past the last frame are left out
    item = ds[2]
    assert item["snippet"].shape == (5, 1, 3, *LENS) and item["gt_poses"].shape == (5, 4, 4)
    # Independently: camera-2 centres = camera-0 poses applied to camera 2's centre in camera 0's frame.
    rows = np.loadtxt(odom / "poses" / "09.txt").reshape(-1, 3, 4)  # as written (rounded)
    poses = np.concatenate([rows, np.tile([[[0, 0, 0, 1.0]]], (len(rows), 1, 1))], axis=1)[2:7]
    P2 = np.array(
        [float(v) for v in (odom / "sequences" / "09" / "calib.txt").read_text().split("P2:")[1].split()[:12]]
    ).reshape(3, 4)
    centre_in_cam0 = -np.linalg.solve(P2[:, :3], P2[:, 3])  # x_cam2 = x_cam0 + K^-1 p4
    world = poses[:, :3, :3] @ centre_in_cam0 + poses[:, :3, 3]
    first = poses[0]
    rotation_first = first[:3, :3]  # camera 2 is parallel to camera 0
    expected = (world - world[0]) @ rotation_first
    np.testing.assert_allclose(item["gt_poses"][:, :3, 3].numpy(), expected, atol=1e-5)
    np.testing.assert_allclose(item["gt_poses"][0].numpy(), np.eye(4), atol=1e-6)
    cam0 = datamodule(odom, gt_camera="cam0")
    cam0.setup("test")
    raw = np.linalg.inv(poses[0]) @ poses
    np.testing.assert_allclose(cam0.test_sets[0].dataset[2]["gt_poses"].numpy(), raw, atol=1e-5)


def test_ate_through_trainer_test(odom):
    torch.manual_seed(0)
    model = Depth360Module(
        lens_size=LENS,
        n_lenses=1,
        max_depth=100.0,
        camera={"model": "pinhole", "pinhole": list(MONODEPTH2_K)},
    )
    trainer = L.Trainer(
        accelerator="cpu", logger=False, enable_checkpointing=False, enable_progress_bar=False
    )
    dm = datamodule(odom)
    trainer.test(model, datamodule=dm, verbose=False)
    got = model.test_results
    assert set(got) == {f"test/odom_{s}/ate_{k}" for s in ("09", "10") for k in ("mean", "std")}
    # The same numbers from the positions the pose network predicts for each snippet.
    model.eval()
    ds = dm.test_sets[1].dataset
    with torch.no_grad():
        snippets = torch.stack([ds[i]["snippet"] for i in range(len(ds))])
        gt = torch.stack([ds[i]["gt_poses"][:, :3, 3] for i in range(len(ds))])
        ate = snippet_ate(model.snippet_positions(snippets), gt)
    assert got["test/odom_10/ate_mean"] == pytest.approx(float(ate.mean()), rel=1e-4)
    assert got["test/odom_10/ate_std"] == pytest.approx(float(ate.std(unbiased=False)), rel=1e-3, abs=1e-6)


# ----------------------------------------------------------------------------------- bad input
@pytest.fixture()
def broken(odom, tmp_path):
    root = tmp_path / "odometry"
    shutil.copytree(odom, root)
    return root


def test_bad_inputs_name_the_file(broken, tmp_path):
    with pytest.raises(DataError, match=r"sequences: missing; expected a KITTI odometry root"):
        KittiOdometry(tmp_path / "nothing")
    path = broken / "splits" / "odom" / "train_files.txt"
    lines = path.read_text().splitlines()
    write_lines(path, [*lines[:3], "1 50 l", *lines[3:]])
    with pytest.raises(
        DataError, match=r"train_files.txt, line 4: frame is missing: .*sequences/01/image_2/000050.png"
    ):
        datamodule(broken).setup("fit")
    write_lines(path, lines)
    calib = broken / "sequences" / "01" / "calib.txt"
    calib.write_text("".join(f"{ln}\n" for ln in calib.read_text().splitlines() if not ln.startswith("P2")))
    with pytest.raises(
        DataError, match=r"train_files.txt, line \d+: .*sequences/01/calib.txt: missing key 'P2'"
    ):
        datamodule(broken).setup("fit")
    (broken / "poses" / "10.txt").write_text("1 0 0\n")
    with pytest.raises(DataError, match=r"poses/10.txt, line 1: expected 12 finite numbers"):
        datamodule(broken).setup("test")
    (broken / "poses" / "10.txt").unlink()
    with pytest.raises(DataError, match=r"poses/10.txt: missing ground-truth pose file"):
        datamodule(broken).setup("test")
