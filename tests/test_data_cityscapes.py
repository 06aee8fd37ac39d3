"""Cityscapes sequences and the image fits (window, squash / cover) with their intrinsics."""

from __future__ import annotations

import numpy as np
import pytest
from helpers_kitti import CITY_K, CITY_SIZE, write_cityscapes

from depth360.cameras import pixels_to_normalised_K
from depth360.data.cityscapes import CityscapesDataModule, cityscapes_samples
from depth360.data.io import DataError
from depth360.data.single_camera import ImageFit

LENS = (64, 128)


@pytest.fixture(scope="module")
def city(tmp_path_factory):
    return write_cityscapes(tmp_path_factory.mktemp("city") / "cityscapes")


def blob_image(size, centre, sigma):
    """``(H, W, 3)`` float image: a Gaussian blob at sub-pixel ``centre = (x, y)``."""
    yy, xx = np.mgrid[0 : size[0], 0 : size[1]].astype(np.float64)
    g = np.exp(-((xx - centre[0]) ** 2 + (yy - centre[1]) ** 2) / (2 * sigma**2))
    return np.repeat(g[..., None], 3, axis=2).astype(np.float32)


def centroid(image):
    w = image[..., 0].astype(np.float64)
    yy, xx = np.mgrid[0 : w.shape[0], 0 : w.shape[1]]
    return float((w * xx).sum() / w.sum()), float((w * yy).sum() / w.sum())


@pytest.mark.parametrize("mode", ["cover", "squash"])
def test_fit_moves_a_projected_point_where_its_intrinsics_say(mode):
    """A 3D direction drawn through the stored K lands where the fitted K projects it."""
    H, W = CITY_SIZE
    K_px = [[CITY_K["fx"], 0, CITY_K["u0"]], [0, CITY_K["fy"], CITY_K["v0"]], [0, 0, 1]]
    x, y = 0.12, 0.06  # X / Z, Y / Z
    centre = (CITY_K["fx"] * x + CITY_K["u0"], CITY_K["fy"] * y + CITY_K["v0"])
    fit = ImageFit.make((H, W), LENS, mode, base=(0, 0, H - round(0.25 * H), W))
    out = fit.image(blob_image((H, W), centre, sigma=40.0))
    fx, fy, cx, cy = fit.intrinsics(pixels_to_normalised_K(K_px, H, W))
    u, v = fx * x + cx, fy * y + cy  # normalised input coordinates
    expected = ((u + 1) * LENS[1] / 2 - 0.5, (v + 1) * LENS[0] / 2 - 0.5)
    assert centroid(out) == pytest.approx(expected, abs=0.15)
    if mode == "cover":  # square pixels kept: equal scale on both axes
        t, l, h, w = fit.window
        assert w / h == pytest.approx(LENS[1] / LENS[0], rel=0.01) and (t, l) == (0, 256)  # 2048 -> 1536 wide


def test_samples_cameras_and_batch(city):
    samples = cityscapes_samples(city, frame_step=2, image_size=CITY_SIZE)
    assert len(samples) == 2 * 2  # two snippets of frames 0..5, targets 2 and 3 have frames +-2
    s = samples[0]
    assert s.target.name == "aachen_000000_000002_leftImg8bit.png"
    assert [p.name for p in s.sources] == [
        "aachen_000000_000000_leftImg8bit.png",
        "aachen_000000_000004_leftImg8bit.png",
    ]
    assert s.window == (0, 0, 768, 2048)
    K = [[CITY_K["fx"], 0, CITY_K["u0"]], [0, CITY_K["fy"], CITY_K["v0"]], [0, 0, 1]]
    assert s.intrinsics == pytest.approx(pixels_to_normalised_K(K, *CITY_SIZE))
    dm = CityscapesDataModule(str(city), lens_size=LENS, batch_size=2, num_workers=0, flip_prob=0.0)
    dm.setup("fit")
    item = dm.train_set[0]
    assert item["target"].shape == (1, 3, *LENS) and item["sources"].shape == (2, 1, 3, *LENS)
    fit = ImageFit.make(CITY_SIZE, LENS, "cover", s.window)
    assert item["intrinsics"][0].tolist() == pytest.approx(fit.intrinsics(s.intrinsics), rel=1e-6)
    assert dm.val_dataloader() == [] and dm.test_dataloader() == []


def test_bad_inputs(city, tmp_path):
    with pytest.raises(DataError, match=r"leftImg8bit_sequence/train: missing; expected Cityscapes'"):
        cityscapes_samples(tmp_path)
    (tmp_path / "leftImg8bit_sequence" / "val" / "aachen").mkdir(parents=True)
    with pytest.raises(DataError, match=r"camera/val/aachen: missing camera folder"):
        cityscapes_samples(tmp_path, "val")
    samples = cityscapes_samples(city, image_size=(512, 1024), intrinsics=False)
    dm = CityscapesDataModule(
        str(city), image_size=(512, 1024), intrinsics=False, lens_size=LENS, num_workers=0
    )
    # Caught at setup, every frame in one error (not when first loaded).
    with pytest.raises(
        DataError, match=rf"{samples[0].target}: wrong image size 2048x1024, expected 1024x512"
    ):
        dm.build_train()
