"""Folder datasets (image folders and videos of one camera each)."""

from __future__ import annotations

import pytest
from helpers_kitti import write_folder_dataset

from depth360.data.folder import FolderDataModule, folder_samples
from depth360.data.io import DataError, natural_key

LENS = (64, 128)


def test_image_folders_and_videos(tmp_path):
    root = write_folder_dataset(tmp_path / "bike")
    cache = tmp_path / "cache"
    samples = folder_samples(root, cache_dir=cache, cover_size=LENS)
    by_seq = {}
    for s in samples:
        by_seq.setdefault(s.target.parent.name.split("-")[0], []).append(s)
    assert len(by_seq["walk"]) == 5 - 2 and len(by_seq["ride"]) == 6 - 2
    walk = by_seq["walk"][0]
    assert [walk.sources[0].name, walk.target.name, walk.sources[1].name] == [
        "frame0.png",
        "frame1.png",
        "frame2.png",
    ]
    ride = by_seq["ride"][0]
    assert ride.size == (72, 128)  # the 320x180 video decoded just large enough to cover 128x64
    decoded = sorted(ride.target.parent.glob("*.jpg"))
    assert len(decoded) == 6
    stamp = decoded[0].stat().st_mtime_ns
    folder_samples(root, cache_dir=cache, cover_size=LENS)  # decoded once: reused
    assert decoded[0].stat().st_mtime_ns == stamp
    dm = FolderDataModule(str(root), cache_dir=str(cache), lens_size=LENS, batch_size=2, num_workers=0)
    dm.prepare_data()
    dm.setup("fit")
    batch = next(iter(dm.train_dataloader()))["real"]
    assert batch["target"].shape == (2, 1, 3, *LENS) and batch["mask"].all() and "intrinsics" not in batch
    assert natural_key("frame10.png") > natural_key("frame2.png")


def test_split_and_missing_inputs(tmp_path):
    root = write_folder_dataset(tmp_path / "bike")
    (root / "splits").mkdir()
    (root / "splits" / "train.txt").write_text("walk\nswim\n")
    with pytest.raises(
        DataError, match=r"splits/train.txt, line 2: no sequence folder or video named 'swim'"
    ):
        folder_samples(root, cache_dir=tmp_path / "cache")
    (root / "splits" / "train.txt").write_text("walk\n")
    assert len(folder_samples(root, frame_step=2)) == 1  # the video is not listed: not decoded
    with pytest.raises(DataError, match=r"folder dataset root does not exist"):
        folder_samples(tmp_path / "none")
