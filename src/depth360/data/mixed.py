"""The mixed training set of Table II's † row: KITTI + Cityscapes + folders (bike) + GS front fisheye.

Paper: "all images were aligned into KITTI's image size by center cropping. In GS dataset, we use
front-side fisheye images." Every source is fitted to the input size (640x192): KITTI as in its own
experiments (``squash``, what the test images get), the others ``cover`` (the largest centred window
with the input's aspect ratio, resized: a centre crop that keeps square pixels). The GS front lens
keeps its mask (the image circle), cropped alike. One camera is learned per image, so cameras mix
freely within a batch. Validation and test are KITTI's (:class:`depth360.data.kitti.KittiDataModule`).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

from torch.utils.data import ConcatDataset, Dataset

from depth360.data.cityscapes import cityscapes_samples
from depth360.data.folder import folder_samples
from depth360.data.io import DataError, list_frames, read_dataset_header, read_mask, read_split
from depth360.data.kitti import KittiDataModule, kitti_train_dataset, read_split_file, split_file
from depth360.data.single_camera import SequenceSample, SingleCameraSequenceDataset

log = logging.getLogger(__name__)


def gs_front_samples(root: str | Path, split: str = "train", frame_step: int = 1) -> list[SequenceSample]:
    """Front-lens samples (frames -step, 0, +step) of a GS-style dataset (docs/data_layout.md §1)."""
    root = Path(root)
    header = read_dataset_header(root, "depth360-gs")
    H, W = int(header.get("image_height", 128)), int(header.get("image_width", 256))
    if W % 2:
        raise DataError(f"{root / 'dataset.yaml'}: image_width {W} is not two lenses side by side")
    root_mask_path = root / "mask.png"
    root_mask = read_mask(root_mask_path, (H, W)) if root_mask_path.is_file() else None
    samples = []
    for name in read_split(root, split):
        seq = root / name
        if not seq.is_dir():
            raise DataError(f"{seq}: sequence listed in {root / 'splits' / f'{split}.txt'} is missing")
        mask_path = seq / "mask.png"
        mask = read_mask(mask_path, (H, W)) if mask_path.is_file() else root_mask
        if mask is None:
            raise DataError(f"{mask_path}: missing mask (and no mask.png at the dataset root {root})")
        frames = list_frames(seq / "images")
        for i in range(frame_step, len(frames) - frame_step):
            samples.append(
                SequenceSample(
                    target=frames[i],
                    sources=(frames[i - frame_step], frames[i + frame_step]),
                    size=(H, W),
                    mask=mask,
                    window=(0, 0, H, W // 2),  # the front lens
                    where=f"GS sequence {seq}",
                )
            )
    if not samples:
        raise DataError(f"{root}: split '{split}' has no frame with both neighbours")
    return samples


class MixedDataModule(KittiDataModule):
    """KITTI raw plus other cameras for training; KITTI's validation and Eigen test.

    Args:
        kitti_root, split, test_split, gt_depths: KITTI raw as in :class:`KittiDataModule`.
        cityscapes_root: Cityscapes root (None: not used); ``cityscapes`` options of
            :func:`depth360.data.cityscapes.cityscapes_samples` (split, frame_step, bottom_crop,
            image_size).
        folder_roots: folder datasets (the bike set, videos); ``folder`` options (split, frame_step).
        gs_root: a GS-style dataset whose front lens joins; ``gs`` options (split, frame_step).
        cache_dir: where the folder datasets' videos are decoded.
        kitti_fit, other_fit: ``squash`` / ``cover`` for KITTI and for the other sources.
        **common: see :class:`depth360.data.single_camera.SingleCameraDataModule`.
    """

    def __init__(
        self,
        kitti_root: str,
        split: str,
        test_split: str,
        gt_depths: str | None = None,
        cityscapes_root: str | None = None,
        cityscapes: Mapping | None = None,
        folder_roots: Sequence[str] = (),
        folder: Mapping | None = None,
        gs_root: str | None = None,
        gs: Mapping | None = None,
        cache_dir: str | None = None,
        kitti_fit: str = "squash",
        other_fit: str = "cover",
        image_ext: str = "auto",
        val: bool = True,
        **common,
    ) -> None:
        super().__init__(kitti_root, split, test_split, gt_depths, "monodepth2", image_ext, val, **common)
        self.cityscapes_root, self.cityscapes_opts = cityscapes_root, dict(cityscapes or {})
        self.folder_roots, self.folder_opts = list(folder_roots or []), dict(folder or {})
        self.gs_root, self.gs_opts = gs_root, dict(gs or {})
        self.cache_dir, self.kitti_fit, self.other_fit = cache_dir, kitti_fit, other_fit

    def _folder(self, root: str) -> list[SequenceSample]:
        return folder_samples(root, cache_dir=self.cache_dir, cover_size=self.lens_size, **self.folder_opts)

    def prepare_data(self) -> None:
        for root in self.folder_roots:  # decode videos on rank 0 before setup
            self._folder(root)

    def build_train(self) -> Dataset:
        entries = read_split_file(split_file(self.split, "train_files.txt"))
        common = {"flip_prob": self.flip_prob, "on_error": self.on_error}
        parts: list[tuple[str, Dataset]] = [
            (
                "kitti",
                kitti_train_dataset(
                    self._raw(), entries, self.lens_size, fit=self.kitti_fit, with_intrinsics=False, **common
                ),
            )
        ]
        others: list[tuple[str, list[SequenceSample]]] = []
        if self.cityscapes_root:
            others.append(
                (
                    "cityscapes",
                    cityscapes_samples(self.cityscapes_root, intrinsics=False, **self.cityscapes_opts),
                )
            )
        for root in self.folder_roots:
            others.append((f"folder {root}", self._folder(root)))
        if self.gs_root:
            others.append(("gs front", gs_front_samples(self.gs_root, **self.gs_opts)))
        for name, samples in others:
            parts.append(
                (
                    name,
                    SingleCameraSequenceDataset(
                        samples, self.lens_size, fit=self.other_fit, name=name, **common
                    ),
                )
            )
        log.info("mixed training set: %s", ", ".join(f"{n} {len(d)}" for n, d in parts))
        return ConcatDataset([d for _, d in parts])
