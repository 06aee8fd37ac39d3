"""KITTI raw (Eigen split): training sequences, GT depth from the velodyne, the depth test set.

Layout (docs/datasets.md): ``<root>/<date>/calib_cam_to_cam.txt``, ``calib_velo_to_cam.txt``,
``<root>/<date>/<drive>/image_0{2,3}/data/<10 digits>.png|jpg`` and
``.../velodyne_points/data/<10 digits>.bin``. Split files list ``<date>/<drive> <frame> <l|r>``
(monodepth2's ``splits/``; ``l`` = image_02, ``r`` = image_03); a split folder holds
``train_files.txt`` and ``val_files.txt`` (e.g. ``eigen_zhou``) or ``test_files.txt`` (``eigen``).

Training uses frames -1 and +1 as sources of target 0, resized (squashed) to 640x192 as monodepth2.
Evaluation follows the Eigen protocol (docs/design.md §5): GT from the velodyne (:mod:`depth360.data.calib`),
exported once for the test split to ``gt_depths.npz`` (``python -m depth360.data.kitti export_gt``),
compared at its full size inside the Garg crop, capped at 80 m, median-scaled per image (the module
resizes the prediction to the GT size and ANDs ``eval_mask`` into the mask). Validation computes the
same GT from the velodyne on the fly.
"""

from __future__ import annotations

import argparse
import os
import sys
import zipfile
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from depth360.cameras import pixels_to_normalised_K
from depth360.data.calib import KittiRawCalib, generate_depth_map, read_kitti_raw_calib
from depth360.data.io import DataError
from depth360.data.single_camera import (
    EvalSet,
    ImageFit,
    Intrinsics,
    SequenceSample,
    SingleCameraDataModule,
    SingleCameraSequenceDataset,
    pinhole_camera_json,
    read_sized,
)

#: monodepth2's fixed KITTI intrinsics ``[[0.58, 0, 0.5], [0, 1.92, 0.5]]`` (size-relative) in
#: Depth360's normalised units.
MONODEPTH2_K: Intrinsics = (1.16, 3.84, 0.0, 0.0)
#: Garg et al.'s evaluation crop: rows (top, bottom) and columns (left, right) as fractions of the GT.
GARG_CROP = (0.40810811, 0.99189189, 0.03594771, 0.96405229)
SIDES = {"l": 2, "r": 3}
IMAGE_EXTS = (".png", ".jpg")
INTRINSICS_MODES = ("monodepth2", "calib")


# ----------------------------------------------------------------------------------- split files
@dataclass(frozen=True)
class SplitEntry:
    """One line of a split file: ``<folder> <frame> <side>``."""

    folder: str
    frame: int
    side: str
    file: Path
    line: int

    @property
    def where(self) -> str:
        return f"{self.file}, line {self.line}"


def read_split_file(path: str | Path) -> list[SplitEntry]:
    """Read a monodepth2-style split file (``<folder> <frame index> <l|r>`` per line)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(
            f"{path}: missing split file (lines '<folder> <frame index> <l|r>', docs/datasets.md)"
        )
    entries = []
    for line_no, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        parts = line.split()
        if len(parts) != 3:
            raise DataError(f"{path}, line {line_no}: expected '<folder> <frame index> <l|r>', got {line!r}")
        folder, frame, side = parts
        if not frame.isdigit():
            raise DataError(f"{path}, line {line_no}: frame index {frame!r} is not a non-negative integer")
        if side not in SIDES:
            raise DataError(
                f"{path}, line {line_no}: side {side!r}, expected 'l' (image_02) or 'r' (image_03)"
            )
        entries.append(SplitEntry(folder, int(frame), side, path, line_no))
    if not entries:
        raise DataError(f"{path}: the split file lists no frames")
    return entries


def split_file(split: str | Path, name: str) -> Path:
    """``<split folder>/<name>`` (``split`` may also be the file itself)."""
    split = Path(split)
    return split if split.is_file() and split.name == name else split / name


# ----------------------------------------------------------------------------------- the raw tree
class KittiRaw:
    """A KITTI raw root: calibration per day, frame and scan paths, checks with clear messages.

    Args:
        root: the folder holding the ``<date>`` folders.
        image_ext: ``.png``, ``.jpg`` or ``auto`` (whichever the first listed frame uses).
    """

    def __init__(self, root: str | Path, image_ext: str = "auto") -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise DataError(
                f"{self.root}: KITTI raw root does not exist; expected <root>/<date>/calib_cam_to_cam.txt, "
                "<root>/<date>/<date>_drive_<nnnn>_sync/image_02/data/ (docs/datasets.md)"
            )
        if image_ext not in ("auto", *IMAGE_EXTS):
            raise ValueError(f"image_ext: expected 'auto', '.png' or '.jpg', got {image_ext!r}")
        self.image_ext = image_ext
        self._calib: dict[str, KittiRawCalib] = {}
        self._listing: dict[Path, set[str]] = {}

    # ------------------------------------------------------------------ paths
    def calib(self, folder: str) -> KittiRawCalib:
        date = folder.split("/")[0]
        if date not in self._calib:
            self._calib[date] = read_kitti_raw_calib(self.root / date)
        return self._calib[date]

    def image_dir(self, entry: SplitEntry) -> Path:
        return self.root / entry.folder / f"image_0{SIDES[entry.side]}" / "data"

    def image_path(self, entry: SplitEntry, frame: int) -> Path:
        return self.image_dir(entry) / f"{frame:010d}{self.image_ext}"

    def velodyne_path(self, entry: SplitEntry) -> Path:
        return self.root / entry.folder / "velodyne_points" / "data" / f"{entry.frame:010d}.bin"

    def _names(self, folder: Path) -> set[str]:
        if folder not in self._listing:
            self._listing[folder] = set(os.listdir(folder)) if folder.is_dir() else set()
        return self._listing[folder]

    # ------------------------------------------------------------------ checks
    def check(
        self, entries: Sequence[SplitEntry], offsets: Sequence[int] = (0,), velodyne: bool = False
    ) -> None:
        """Every listed frame (and its neighbours at ``offsets``, and scan) exists; else a DataError
        naming the split file and line, and the missing file or folder."""
        if self.image_ext == "auto":
            self.image_ext = self._detect_ext(entries[0])
        for e in entries:
            try:
                self.calib(e.folder)
            except DataError as exc:  # a missing day folder or calibration file, or a bad key
                raise DataError(f"{e.where}: {exc}") from None
            drive = self.root / e.folder
            if not drive.is_dir():
                raise DataError(f"{e.where}: drive folder {drive} is missing")
            names = self._names(self.image_dir(e))
            for k in sorted(offsets, key=abs):  # the listed frame first
                name = f"{e.frame + k:010d}{self.image_ext}"
                if name not in names:
                    what = "frame" if k == 0 else f"frame {k:+d} (a source of this target)"
                    raise DataError(f"{e.where}: {what} is missing: {self.image_dir(e) / name}")
            if velodyne and f"{e.frame:010d}.bin" not in self._names(self.velodyne_path(e).parent):
                raise DataError(f"{e.where}: velodyne scan is missing: {self.velodyne_path(e)}")

    def _detect_ext(self, entry: SplitEntry) -> str:
        for ext in IMAGE_EXTS:
            if f"{entry.frame:010d}{ext}" in self._names(self.image_dir(entry)):
                return ext
        raise DataError(
            f"{entry.where}: frame is missing: {self.image_dir(entry) / f'{entry.frame:010d}'}.png (or .jpg)"
        )

    # ------------------------------------------------------------------ cameras
    def image_size(self, entry: SplitEntry) -> tuple[int, int]:
        """Stored (rectified) ``(H, W)`` of the entry's camera, from ``S_rect_0c``."""
        return self.calib(entry.folder).image_size(SIDES[entry.side])

    def intrinsics(self, entry: SplitEntry, mode: str) -> Intrinsics:
        """Normalised intrinsics of the entry's stored image: monodepth2's or the calibrated ones."""
        if mode == "monodepth2":
            return MONODEPTH2_K
        if mode != "calib":
            raise ValueError(f"intrinsics: expected one of {INTRINSICS_MODES}, got {mode!r}")
        cam = SIDES[entry.side]
        calib = self.calib(entry.folder)
        return pixels_to_normalised_K(calib.K(cam), *calib.image_size(cam))

    def proj_depth_path(self, entry: SplitEntry) -> Path:
        """The improved (annotated) GT map of the KITTI depth benchmark, where monodepth2 reads it."""
        cam = f"image_0{SIDES[entry.side]}"
        return self.root / entry.folder / "proj_depth" / "groundtruth" / cam / f"{entry.frame:010d}.png"

    def depth_map(self, entry: SplitEntry, *, vel_depth: bool = True) -> np.ndarray:
        """``(H, W)`` float32 GT depth of the entry's camera from its velodyne scan (the velodyne's
        forward distance by default, as the published files; camera Z with ``vel_depth=False``)."""
        return generate_depth_map(
            self.calib(entry.folder), self.velodyne_path(entry), SIDES[entry.side], vel_depth=vel_depth
        )

    def proj_depth_map(self, entry: SplitEntry) -> np.ndarray:
        """``(H, W)`` float32 annotated GT (16-bit PNG / 256 m, 0 = none), checked against the calib size."""
        path = self.proj_depth_path(entry)
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise DataError(f"{entry.where}: annotated GT depth is missing or unreadable: {path}")
        if raw.dtype != np.uint16 or raw.ndim != 2:
            raise DataError(f"{path}: expected a 16-bit single-channel PNG, got {raw.dtype} {raw.shape}")
        if raw.shape != self.image_size(entry):
            raise DataError(
                f"{path}: size {raw.shape[::-1]} (W x H), the calibration says {self.image_size(entry)[::-1]}"
            )
        return raw.astype(np.float32) / 256.0


def median_intrinsics(raw: KittiRaw, entries: Sequence[SplitEntry]) -> Intrinsics:
    """Component-wise median of the calibrated normalised intrinsics of ``entries``."""
    values = np.array([raw.intrinsics(e, "calib") for e in entries])
    return tuple(float(v) for v in np.median(values, axis=0))  # type: ignore[return-value]


# ----------------------------------------------------------------------------------- datasets
def kitti_train_dataset(
    raw: KittiRaw,
    entries: Sequence[SplitEntry],
    lens_size: Sequence[int],
    *,
    intrinsics: str = "monodepth2",
    fit: str = "squash",
    flip_prob: float = 0.5,
    on_error: str = "raise",
    with_intrinsics: bool = True,
) -> SingleCameraSequenceDataset:
    """Targets of a split with frames -1 and +1 as sources (checked to exist)."""
    raw.check(entries, offsets=(-1, 0, 1))
    samples = [
        SequenceSample(
            target=raw.image_path(e, e.frame),
            sources=(raw.image_path(e, e.frame - 1), raw.image_path(e, e.frame + 1)),
            size=raw.image_size(e),
            intrinsics=raw.intrinsics(e, intrinsics),
            where=e.where,
        )
        for e in entries
    ]
    return SingleCameraSequenceDataset(
        samples,
        lens_size,
        fit=fit,
        flip_prob=flip_prob,
        on_error=on_error,
        with_intrinsics=with_intrinsics,
        name=f"KITTI raw {entries[0].file}",
    )


def garg_crop_mask(height: int, width: int) -> np.ndarray:
    """``(H, W)`` bool: Garg et al.'s crop of an ``H x W`` GT map (as the reference evaluation)."""
    top, bottom, left, right = (
        np.array([GARG_CROP[0] * height, GARG_CROP[1] * height, GARG_CROP[2] * width, GARG_CROP[3] * width])
        .astype(np.int32)
        .tolist()
    )
    mask = np.zeros((height, width), dtype=bool)
    mask[top:bottom, left:right] = True
    return mask


class GTDepthFile:
    """The exported GT depths of a split (``gt_depths.npz``), read lazily in each process.

    Our export stores ``depth_<index>`` float32 arrays and ``files`` (the split lines); monodepth2's
    published files hold one object array ``data`` (loaded whole, with pickle: use files you trust).
    """

    def __init__(self, path: str | Path, entries: Sequence[SplitEntry], sizes: Sequence[tuple[int, int]]):
        self.path = Path(path)
        self.sizes = list(sizes)
        if not self.path.is_file():
            split = entries[0].file
            raise DataError(
                f"{self.path}: missing GT depth file of the test split {split}; export it once with "
                f"`python -m depth360.data.kitti export_gt --root <kitti raw root> --split {split} "
                f"--out {self.path}`"
            )
        self._npz = None
        self._pid = None
        self._data = None
        with np.load(self.path, allow_pickle=False) as npz:
            names = set(npz.files)
            if "data" in names and "files" not in names:
                self._data = self._monodepth2(entries)
                return
            if "files" not in names:
                raise DataError(
                    f"{self.path}: expected arrays 'files' and 'depth_<index>' (or monodepth2's 'data')"
                )
            files = [str(f) for f in npz["files"]]
        expected = [f"{e.folder} {e.frame} {e.side}" for e in entries]
        if files != expected:
            first = next(
                (i for i, (a, b) in enumerate(zip(files, expected)) if a != b), min(len(files), len(expected))
            )
            raise DataError(
                f"{self.path}: exported for another split: {len(files)} frames vs {len(expected)} in "
                f"{entries[0].file}; first difference at item {first} "
                f"({files[first] if first < len(files) else 'end'!r} vs "
                f"{expected[first] if first < len(expected) else 'end'!r}); export it again"
            )

    def _monodepth2(self, entries: Sequence[SplitEntry]) -> list[np.ndarray]:
        data = np.load(self.path, allow_pickle=True, encoding="latin1")["data"]
        if len(data) != len(entries):
            raise DataError(
                f"{self.path}: {len(data)} GT maps for {len(entries)} frames of {entries[0].file}"
            )
        return [np.asarray(d, dtype=np.float32) for d in data]

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_npz"] = None  # an open zip file does not pickle (spawned DataLoader workers)
        return state

    def __getitem__(self, i: int) -> np.ndarray:
        if self._data is not None:
            depth = self._data[i]
        else:
            if self._npz is None or self._pid != os.getpid():  # a zip handle must not cross forks
                self._npz, self._pid = np.load(self.path, allow_pickle=False), os.getpid()
            key = f"depth_{i:05d}"
            if key not in self._npz.files:
                raise DataError(f"{self.path}: missing array {key!r}")
            depth = self._npz[key]
        if depth.shape != self.sizes[i]:
            raise DataError(
                f"{self.path}: GT map {i} has size {depth.shape[::-1]} (W x H), the calibration says "
                f"{self.sizes[i][::-1]}"
            )
        return depth.astype(np.float32)


class KittiDepthEvalDataset(Dataset):
    """Depth evaluation items of a KITTI split (Eigen protocol).

    Items: ``target (1, 3, h, w)``, ``depth (1, 1, H, W)`` GT at full size, ``mask (1, 1, H, W)``
    (all True: every GT pixel may count), ``eval_mask (1, 1, H, W)`` (Garg crop),
    ``intrinsics (1, 4)``. ``group_ids()`` (the GT size) lets batches share one size.

    Args:
        raw, entries: the tree and the split's frames.
        lens_size: network input ``(h, w)``.
        gt: ``velodyne`` (projected on the fly) or the path of an exported ``gt_depths.npz``.
        intrinsics: ``monodepth2`` or ``calib`` (for the ``intrinsics`` item).
    """

    def __init__(
        self,
        raw: KittiRaw,
        entries: Sequence[SplitEntry],
        lens_size: Sequence[int],
        *,
        gt: str | Path = "velodyne",
        intrinsics: str = "monodepth2",
    ) -> None:
        raw.check(entries, offsets=(0,), velodyne=str(gt) == "velodyne")
        self.raw, self.entries = raw, list(entries)
        self.lens_size = (int(lens_size[0]), int(lens_size[1]))
        self.sizes = [raw.image_size(e) for e in self.entries]
        self.intrinsics = [raw.intrinsics(e, intrinsics) for e in self.entries]
        self.gt = None if str(gt) == "velodyne" else GTDepthFile(gt, self.entries, self.sizes)

    def __len__(self) -> int:
        return len(self.entries)

    def group_ids(self) -> list[Hashable]:
        return list(self.sizes)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        e, size = self.entries[i], self.sizes[i]
        image = read_sized(self.raw.image_path(e, e.frame), size, e.where)
        fit = ImageFit.make(size, self.lens_size, "squash")
        depth = self.gt[i] if self.gt is not None else self.raw.depth_map(e)
        return {
            "target": torch.from_numpy(fit.image(image)).permute(2, 0, 1).unsqueeze(0),
            "depth": torch.from_numpy(depth).view(1, 1, *size),
            "mask": torch.ones(1, 1, *size, dtype=torch.bool),
            "eval_mask": torch.from_numpy(garg_crop_mask(*size)).view(1, 1, *size),
            "intrinsics": torch.tensor([fit.intrinsics(self.intrinsics[i])], dtype=torch.float32),
        }


# ----------------------------------------------------------------------------------- export
GT_SOURCES = ("auto", "velodyne", "proj_depth")


def export_gt(
    root: str | Path,
    split: str | Path,
    out: str | Path | None = None,
    progress: bool = True,
    *,
    source: str = "auto",
    vel_depth: bool = True,
) -> Path:
    """Write the GT depths of a test split to ``gt_depths.npz`` (once, before testing).

    By default this reproduces the published files (monodepth2's ``export_gt_depth.py``): for the
    ``eigen`` split the velodyne scans projected with the velodyne's forward distance as the value
    (:func:`depth360.data.calib.project_velodyne`), for ``eigen_benchmark`` the annotated maps
    ``<drive>/proj_depth/groundtruth/image_02/<frame>.png`` (16-bit, metres x 256).

    Args:
        root: KITTI raw root.
        split: the split file, or a folder with ``test_files.txt``.
        out: output file (default: ``gt_depths.npz`` beside the split file, as monodepth2).
        source: ``velodyne``, ``proj_depth`` or ``auto`` (``proj_depth`` for a split folder named
            ``eigen_benchmark``, else ``velodyne``).
        vel_depth: velodyne source only: ``False`` stores the camera's Z instead of the published
            forward distance (about 0.27 m more; not comparable with published numbers).

    Returns:
        The written path.
    """
    if source not in GT_SOURCES:
        raise ValueError(f"source: expected one of {GT_SOURCES}, got {source!r}")
    path = split_file(split, "test_files.txt")
    if source == "auto":
        source = "proj_depth" if path.parent.name == "eigen_benchmark" else "velodyne"
    entries = read_split_file(path)
    raw = KittiRaw(root)
    raw.check(entries, offsets=(0,), velodyne=source == "velodyne")
    if source == "proj_depth":
        missing = [e for e in entries if not raw.proj_depth_path(e).is_file()]
        if missing:
            raise DataError(
                f"{missing[0].where}: annotated GT depth is missing: {raw.proj_depth_path(missing[0])} "
                f"({len(missing)} of {len(entries)} frames); the KITTI depth benchmark's "
                "data_depth_annotated maps go into each drive as proj_depth/groundtruth/image_0{2,3}/"
            )
    out = Path(out) if out is not None else path.parent / "gt_depths.npz"
    out.parent.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    def gt(e: SplitEntry) -> np.ndarray:
        return raw.proj_depth_map(e) if source == "proj_depth" else raw.depth_map(e, vel_depth=vel_depth)

    files = np.array([f"{e.folder} {e.frame} {e.side}" for e in entries])
    kind = "proj_depth" if source == "proj_depth" else ("velodyne_x" if vel_depth else "camera_z")
    tmp = out.with_name(out.name + ".tmp")
    # The .npz layout written one map at a time (np.savez_compressed would hold them all in memory).
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for i, e in enumerate(tqdm(entries, desc=f"{source} -> GT depth", disable=not progress)):
            with zf.open(f"depth_{i:05d}.npy", "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, gt(e), allow_pickle=False)
        for name, value in (("files", files), ("kind", np.array(kind))):
            with zf.open(f"{name}.npy", "w") as fh:
                np.lib.format.write_array(fh, value, allow_pickle=False)
    tmp.replace(out)  # never leave a half-written file under the final name
    return out


# ----------------------------------------------------------------------------------- datamodule
class KittiDataModule(SingleCameraDataModule):
    """KITTI raw for Table II: train/val on a split folder (eigen_zhou), test on the Eigen split.

    Args:
        root: KITTI raw root.
        split: folder with ``train_files.txt`` and ``val_files.txt``.
        test_split: folder with ``test_files.txt`` (and, by default, ``gt_depths.npz``).
        gt_depths: the exported GT file (default ``<test_split>/gt_depths.npz``).
        intrinsics: the ``intrinsics`` batch item: ``monodepth2`` (its fixed K, the known-camera
            default) or ``calib`` (each day's ``P_rect``).
        image_ext: ``auto``, ``.png`` or ``.jpg``.
        val: run the depth validation on ``val_files.txt`` (GT from the velodyne, on the fly).
        **common: see :class:`SingleCameraDataModule`.
    """

    NAME = "kitti"

    def __init__(
        self,
        root: str,
        split: str,
        test_split: str,
        gt_depths: str | None = None,
        intrinsics: str = "monodepth2",
        image_ext: str = "auto",
        val: bool = True,
        **common,
    ) -> None:
        super().__init__(**common)
        if intrinsics not in INTRINSICS_MODES:
            raise ValueError(f"intrinsics: expected one of {INTRINSICS_MODES}, got {intrinsics!r}")
        self.root, self.split, self.test_split = root, Path(split), Path(test_split)
        self.gt_depths = (
            Path(gt_depths)
            if gt_depths
            else split_file(self.test_split, "test_files.txt").parent / "gt_depths.npz"
        )
        self.intrinsics, self.image_ext, self.val = intrinsics, image_ext, val

    def _raw(self) -> KittiRaw:
        return KittiRaw(self.root, self.image_ext)

    def build_train(self) -> Dataset:
        entries = read_split_file(split_file(self.split, "train_files.txt"))
        return kitti_train_dataset(
            self._raw(),
            entries,
            self.lens_size,
            intrinsics=self.intrinsics,
            flip_prob=self.flip_prob,
            on_error=self.on_error,
        )

    def build_val(self) -> list[EvalSet]:
        if not self.val:
            return []
        entries = read_split_file(split_file(self.split, "val_files.txt"))
        ds = KittiDepthEvalDataset(
            self._raw(), entries, self.lens_size, gt="velodyne", intrinsics=self.intrinsics
        )
        return [EvalSet(self.NAME, ds, "depth")]

    def build_test(self) -> list[EvalSet]:
        raw = self._raw()
        entries = read_split_file(split_file(self.test_split, "test_files.txt"))
        ds = KittiDepthEvalDataset(
            raw, entries, self.lens_size, gt=self.gt_depths, intrinsics=self.intrinsics
        )
        camera = pinhole_camera_json(median_intrinsics(raw, entries), self.lens_size)
        return [EvalSet(self.NAME, ds, "depth", camera)]


# ----------------------------------------------------------------------------------- CLI
def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m depth360.data.kitti", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    exp = sub.add_parser("export_gt", help="project the velodyne scans of a test split into gt_depths.npz")
    exp.add_argument("--root", required=True, help="KITTI raw root (the folder of the <date> folders)")
    exp.add_argument("--split", required=True, help="test split file, or a folder with test_files.txt")
    exp.add_argument("--out", default=None, help="output .npz (default: gt_depths.npz beside the split file)")
    exp.add_argument("--no-progress", action="store_true", help="no progress bar")
    exp.add_argument(
        "--source",
        choices=GT_SOURCES,
        default="auto",
        help="velodyne scans or the annotated proj_depth maps (auto: proj_depth for eigen_benchmark)",
    )
    exp.add_argument(
        "--camera-z",
        action="store_true",
        help="store camera Z instead of the velodyne forward distance of the published files",
    )
    args = parser.parse_args(argv)
    try:
        out = export_gt(
            args.root,
            args.split,
            args.out,
            progress=not args.no_progress,
            source=args.source,
            vel_depth=not args.camera_z,
        )
    except DataError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    with np.load(out) as npz:
        count = len(npz["files"])
    print(f"wrote {out} ({count} GT depth maps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
