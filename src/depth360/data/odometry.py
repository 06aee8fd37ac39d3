"""KITTI odometry (Table III): train on sequences 00-08, ATE over 5-frame snippets of 09 and 10.

Layout (KITTI's odometry colour, calibration and pose downloads, docs/datasets.md)::

    <root>/sequences/<NN>/image_2/<6 digits>.png   (image_3 for 'r' lines)
    <root>/sequences/<NN>/calib.txt                P0..P3 (3x4 rectified projections), Tr
    <root>/poses/<NN>.txt                          camera-0 -> world, 12 numbers a line (00-10)

Split files (monodepth2's ``splits/odom``) list ``<sequence> <frame> <l|r>``: ``train_files.txt``
(sequences 00-08) and ``test_files_09.txt`` / ``test_files_10.txt``. A pose test item is the snippet
of ``snippet_length`` consecutive frames that starts at a listed frame (snippets running past the
sequence end are left out) with the GT camera-to-world poses of those frames, expressed in the
snippet's first frame. The GT poses are those of the image's own camera (camera 2 or 3, offset from
camera 0 by ``P2``/``P3``); ``gt_camera=cam0`` uses camera 0's poses unchanged, as monodepth2's
evaluation does.

There is no validation set: the module validates depth sets only, and odometry has no depth GT.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from depth360.cameras import pixels_to_normalised_K
from depth360.data.calib import OdometryCalib, read_odometry_calib, read_odometry_poses
from depth360.data.io import DataError
from depth360.data.kitti import MONODEPTH2_K, SIDES, SplitEntry, read_split_file, split_file
from depth360.data.single_camera import (
    EvalSet,
    ImageFit,
    Intrinsics,
    SequenceSample,
    SingleCameraDataModule,
    SingleCameraSequenceDataset,
    read_sized,
)

GT_CAMERAS = ("image", "cam0")


class KittiOdometry:
    """A KITTI odometry root: per-sequence calibration, image sizes, frame paths and GT poses."""

    def __init__(self, root: str | Path, image_ext: str = ".png") -> None:
        self.root = Path(root)
        if not (self.root / "sequences").is_dir():
            raise DataError(
                f"{self.root / 'sequences'}: missing; expected a KITTI odometry root "
                "<root>/sequences/<NN>/image_2/<6 digits>.png, calib.txt and <root>/poses/<NN>.txt"
            )
        self.image_ext = image_ext
        self._calib: dict[str, OdometryCalib] = {}
        self._sizes: dict[tuple[str, int], tuple[int, int]] = {}
        self._poses: dict[str, np.ndarray] = {}
        self._listing: dict[Path, set[str]] = {}

    @staticmethod
    def sequence(entry: SplitEntry) -> str:
        if not entry.folder.isdigit():
            raise DataError(f"{entry.where}: sequence {entry.folder!r} is not a number")
        return f"{int(entry.folder):02d}"

    def seq_dir(self, seq: str) -> Path:
        return self.root / "sequences" / seq

    def image_dir(self, seq: str, cam: int) -> Path:
        return self.seq_dir(seq) / f"image_{cam}"

    def image_path(self, seq: str, cam: int, frame: int) -> Path:
        return self.image_dir(seq, cam) / f"{frame:06d}{self.image_ext}"

    def calib(self, seq: str) -> OdometryCalib:
        if seq not in self._calib:
            self._calib[seq] = read_odometry_calib(self.seq_dir(seq) / "calib.txt")
        return self._calib[seq]

    def poses(self, seq: str) -> np.ndarray:
        """``(N, 4, 4)`` camera-0 -> world poses of the sequence."""
        if seq not in self._poses:
            self._poses[seq] = read_odometry_poses(self.root / "poses" / f"{seq}.txt")
        return self._poses[seq]

    def names(self, folder: Path) -> set[str]:
        if folder not in self._listing:
            self._listing[folder] = set(os.listdir(folder)) if folder.is_dir() else set()
        return self._listing[folder]

    def image_size(self, seq: str, cam: int) -> tuple[int, int]:
        """Stored ``(H, W)`` of a sequence's camera: its first frame's (calib.txt has no size)."""
        key = (seq, cam)
        if key not in self._sizes:
            frames = sorted(n for n in self.names(self.image_dir(seq, cam)) if n.endswith(self.image_ext))
            if not frames:
                raise DataError(f"{self.image_dir(seq, cam)}: no {self.image_ext} frames")
            first = self.image_dir(seq, cam) / frames[0]
            header = cv2.imread(str(first), cv2.IMREAD_UNCHANGED)
            if header is None:
                raise DataError(f"{first}: unreadable or corrupt image")
            self._sizes[key] = (int(header.shape[0]), int(header.shape[1]))
        return self._sizes[key]

    def intrinsics(self, seq: str, cam: int, mode: str) -> Intrinsics:
        if mode == "monodepth2":
            return MONODEPTH2_K
        if mode != "calib":
            raise ValueError(f"intrinsics: expected 'monodepth2' or 'calib', got {mode!r}")
        return pixels_to_normalised_K(self.calib(seq).K(cam), *self.image_size(seq, cam))

    def check(self, entries: Sequence[SplitEntry], offsets: Sequence[int]) -> None:
        """Every listed frame and its neighbours at ``offsets`` exist (errors name the split line)."""
        for e in entries:
            seq, cam = self.sequence(e), SIDES[e.side]
            if not self.seq_dir(seq).is_dir():
                raise DataError(f"{e.where}: sequence folder {self.seq_dir(seq)} is missing")
            try:
                self.calib(seq)
            except DataError as exc:
                raise DataError(f"{e.where}: {exc}") from None
            names = self.names(self.image_dir(seq, cam))
            for k in sorted(offsets, key=abs):  # the listed frame first
                name = f"{e.frame + k:06d}{self.image_ext}"
                if name not in names:
                    what = "frame" if k == 0 else f"frame {k:+d}"
                    raise DataError(f"{e.where}: {what} is missing: {self.image_dir(seq, cam) / name}")

    def camera_poses(self, seq: str, cam: int, gt_camera: str) -> np.ndarray:
        """``(N, 4, 4)`` camera-to-world poses of camera ``cam`` (or camera 0's, ``gt_camera=cam0``)."""
        poses = self.poses(seq)
        if gt_camera == "cam0":
            return poses
        if gt_camera != "image":
            raise ValueError(f"gt_camera: expected one of {GT_CAMERAS}, got {gt_camera!r}")
        # x_cam = T_0c x_cam0, so cam -> world = (cam0 -> world) @ T_0c^-1.
        return poses @ np.linalg.inv(self.calib(seq).cam0_to_cam(cam))


def odometry_train_dataset(
    odo: KittiOdometry,
    entries: Sequence[SplitEntry],
    lens_size: Sequence[int],
    *,
    intrinsics: str = "monodepth2",
    fit: str = "squash",
    flip_prob: float = 0.5,
    on_error: str = "raise",
    with_intrinsics: bool = True,
) -> SingleCameraSequenceDataset:
    """Targets of an odometry split with frames -1 and +1 as sources."""
    odo.check(entries, (-1, 0, 1))
    samples = []
    for e in entries:
        seq, cam = odo.sequence(e), SIDES[e.side]
        samples.append(
            SequenceSample(
                target=odo.image_path(seq, cam, e.frame),
                sources=(odo.image_path(seq, cam, e.frame - 1), odo.image_path(seq, cam, e.frame + 1)),
                size=odo.image_size(seq, cam),
                intrinsics=odo.intrinsics(seq, cam, intrinsics),
                where=e.where,
            )
        )
    return SingleCameraSequenceDataset(
        samples,
        lens_size,
        fit=fit,
        flip_prob=flip_prob,
        on_error=on_error,
        with_intrinsics=with_intrinsics,
        name=f"KITTI odometry {entries[0].file}",
    )


class PoseSnippetDataset(Dataset):
    """Pose-evaluation snippets: ``snippet (F, 1, 3, h, w)`` and ``gt_poses (F, 4, 4)``.

    ``gt_poses`` are camera-to-world poses with the world at the snippet's first camera (float32
    after the change of frame in float64, so large world coordinates lose no precision).
    """

    def __init__(
        self,
        odo: KittiOdometry,
        entries: Sequence[SplitEntry],
        lens_size: Sequence[int],
        *,
        snippet_length: int = 5,
        gt_camera: str = "image",
    ) -> None:
        if snippet_length < 2:
            raise ValueError(f"snippet_length: expected >= 2, got {snippet_length}")
        self.odo, self.lens_size = odo, (int(lens_size[0]), int(lens_size[1]))
        self.items: list[tuple[SplitEntry, str, int]] = []
        self.poses: dict[tuple[str, int], np.ndarray] = {}
        for e in entries:
            seq, cam = odo.sequence(e), SIDES[e.side]
            odo.check([e], (0,))
            names = odo.names(odo.image_dir(seq, cam))
            if not all(f"{e.frame + k:06d}{odo.image_ext}" in names for k in range(snippet_length)):
                continue  # the snippet would run past the end of the sequence
            if (seq, cam) not in self.poses:
                self.poses[(seq, cam)] = odo.camera_poses(seq, cam, gt_camera)
            n_poses = len(self.poses[(seq, cam)])
            if e.frame + snippet_length > n_poses:
                raise DataError(
                    f"{e.where}: the pose file {odo.root / 'poses' / f'{seq}.txt'} has {n_poses} poses, "
                    f"frame {e.frame + snippet_length - 1} needs one"
                )
            self.items.append((e, seq, cam))
        if not self.items:
            raise DataError(f"{entries[0].file}: no complete {snippet_length}-frame snippet")
        self.snippet_length = snippet_length

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        e, seq, cam = self.items[i]
        size = self.odo.image_size(seq, cam)
        fit = ImageFit.make(size, self.lens_size, "squash")
        frames = [
            fit.image(read_sized(self.odo.image_path(seq, cam, e.frame + k), size, e.where))
            for k in range(self.snippet_length)
        ]
        snippet = torch.stack([torch.from_numpy(f).permute(2, 0, 1) for f in frames]).unsqueeze(1)
        poses = self.poses[(seq, cam)][e.frame : e.frame + self.snippet_length]
        local = np.linalg.inv(poses[0]) @ poses
        return {"snippet": snippet, "gt_poses": torch.from_numpy(local.astype(np.float32))}


class KittiOdometryDataModule(SingleCameraDataModule):
    """KITTI odometry for Table III.

    Args:
        root: odometry root (``sequences/``, ``poses/``).
        split: folder with ``train_files.txt`` and ``test_files_<NN>.txt`` (monodepth2's ``odom``).
        test_sequences: sequences to test (test sets ``odom_<NN>``, kind ``pose``).
        snippet_length: frames per ATE snippet (5).
        gt_camera: ``image`` (poses of the image's camera) or ``cam0`` (monodepth2's comparison).
        intrinsics: ``monodepth2`` or ``calib`` (the ``intrinsics`` batch item).
        image_ext: frame file extension.
        **common: see :class:`SingleCameraDataModule`.
    """

    def __init__(
        self,
        root: str,
        split: str,
        test_sequences: Sequence[int] = (9, 10),
        snippet_length: int = 5,
        gt_camera: str = "image",
        intrinsics: str = "monodepth2",
        image_ext: str = ".png",
        **common,
    ) -> None:
        super().__init__(**common)
        if gt_camera not in GT_CAMERAS:
            raise ValueError(f"gt_camera: expected one of {GT_CAMERAS}, got {gt_camera!r}")
        self.root, self.split = root, Path(split)
        self.test_sequences = [int(s) for s in test_sequences]
        self.snippet_length, self.gt_camera = int(snippet_length), gt_camera
        self.intrinsics, self.image_ext = intrinsics, image_ext

    def _odo(self) -> KittiOdometry:
        return KittiOdometry(self.root, self.image_ext)

    def build_train(self) -> Dataset:
        entries = read_split_file(split_file(self.split, "train_files.txt"))
        return odometry_train_dataset(
            self._odo(),
            entries,
            self.lens_size,
            intrinsics=self.intrinsics,
            flip_prob=self.flip_prob,
            on_error=self.on_error,
        )

    def build_test(self) -> list[EvalSet]:
        odo = self._odo()
        sets = []
        for seq in self.test_sequences:
            entries = read_split_file(split_file(self.split, f"test_files_{seq:02d}.txt"))
            ds = PoseSnippetDataset(
                odo, entries, self.lens_size, snippet_length=self.snippet_length, gt_camera=self.gt_camera
            )
            sets.append(EvalSet(f"odom_{seq:02d}", ds, "pose"))
        return sets
