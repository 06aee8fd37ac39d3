"""Calibration files of the pinhole datasets and the velodyne -> image depth projection.

* KITTI raw: ``<date>/calib_cam_to_cam.txt`` and ``calib_velo_to_cam.txt`` (``key: numbers`` lines).
* KITTI odometry: ``sequences/<seq>/calib.txt`` (``P0 .. P3``, ``Tr``) and ``poses/<seq>.txt``.
* Cityscapes: ``camera/<split>/<city>/<name>_camera.json`` (``intrinsic: fx, fy, u0, v0``).

:func:`project_velodyne` is the procedure behind the published KITTI Eigen ``gt_depths.npz``
(monodepth2's ``export_gt_depth.py``, ``generate_depth_map(calib_dir, velo, 2, vel_depth=True)``),
reproduced exactly: velodyne points with ``x >= 0`` (in front of the scanner) are mapped by
``P_rect_0c @ R_rect_00 @ [R|T]_velo->cam``, divided by depth, rounded to the nearest pixel and
shifted by MATLAB's one-based ``-1``; the stored value is the point's velodyne ``x`` (its forward
distance from the scanner, ``vel_depth``), not the camera's Z; every point is written in order (the
last one wins), then each group of colliding points gets its minimum, written at its first point's
pixel, and negative values become 0. The groups are monodepth2's ``sub2ind`` indices
``row * (W - 1) + col - 1``, which also merge the last pixel of a row with the first of the next:
reproduced too, so that the published file is matched everywhere, not only inside the Garg crop.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from depth360.data.io import DataError


# ----------------------------------------------------------------------------------- text calib
@dataclass(frozen=True)
class CalibEntry:
    """One ``key: values`` line: the numbers (None if the value is not numeric) and its line number."""

    values: np.ndarray | None
    line: int


class CalibFile:
    """A ``key: values`` calibration text file (KITTI's format), read with line numbers for errors.

    Non-numeric values (``calib_time: 09-Jan-2012 13:57:47``) are kept as None; a numeric key is
    only an error when it is asked for.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise DataError(f"{self.path}: missing calibration file")
        self.entries: dict[str, CalibEntry] = {}
        for line_no, line in enumerate(self.path.read_text().splitlines(), start=1):
            if not line.strip():
                continue
            key, sep, value = line.partition(":")
            if not sep or not key.strip():
                raise DataError(f"{self.path}, line {line_no}: expected 'key: values', got {line!r}")
            try:
                numbers = np.array([float(v) for v in value.split()], dtype=np.float64)
            except ValueError:
                numbers = None
            self.entries[key.strip()] = CalibEntry(numbers, line_no)

    def get(self, key: str, count: int) -> np.ndarray:
        """The ``count`` numbers of ``key`` as float64 ``(count,)``; errors name the file and line."""
        entry = self.entries.get(key)
        if entry is None:
            raise DataError(
                f"{self.path}: missing key '{key}' ({count} numbers expected); keys found: "
                f"{', '.join(sorted(self.entries)) or 'none'}"
            )
        if entry.values is None:
            raise DataError(f"{self.path}, line {entry.line}: key '{key}' has non-numeric values")
        if entry.values.size != count:
            raise DataError(
                f"{self.path}, line {entry.line}: key '{key}' has {entry.values.size} numbers, "
                f"expected {count}"
            )
        return entry.values

    def has(self, key: str) -> bool:
        return key in self.entries


# ----------------------------------------------------------------------------------- KITTI raw
@dataclass(frozen=True)
class KittiRawCalib:
    """The calibration of one KITTI raw recording day.

    Attributes:
        R_rect: ``(4, 4)`` rectifying rotation of camera 00 (``R_rect_00``) as a homogeneous matrix.
        velo_to_cam: ``(4, 4)`` velodyne -> camera 00 (``calib_velo_to_cam.txt`` ``R``, ``T``).
        P_rect: camera index (2, 3) -> ``(3, 4)`` rectified projection ``P_rect_0c``.
        sizes: camera index -> rectified image size ``(H, W)`` (``S_rect_0c`` is ``W H``).
        cam_path: the ``calib_cam_to_cam.txt`` file (for error messages).
    """

    R_rect: np.ndarray
    velo_to_cam: np.ndarray
    P_rect: dict[int, np.ndarray]
    sizes: dict[int, tuple[int, int]]
    cam_path: Path

    def P_velo_to_image(self, cam: int) -> np.ndarray:
        """``(3, 4)`` velodyne -> homogeneous pixel coordinates of camera ``cam``."""
        return self.P_rect[cam] @ self.R_rect @ self.velo_to_cam

    def K(self, cam: int) -> np.ndarray:
        """``(3, 3)`` pixel intrinsics of rectified camera ``cam`` (OpenCV convention)."""
        return self.P_rect[cam][:, :3].copy()

    def image_size(self, cam: int) -> tuple[int, int]:
        return self.sizes[cam]


def read_kitti_raw_calib(date_dir: str | Path, cameras: tuple[int, ...] = (2, 3)) -> KittiRawCalib:
    """Read ``<date_dir>/calib_cam_to_cam.txt`` and ``calib_velo_to_cam.txt``."""
    date_dir = Path(date_dir)
    cam = CalibFile(date_dir / "calib_cam_to_cam.txt")
    velo = CalibFile(date_dir / "calib_velo_to_cam.txt")
    R_rect = np.eye(4)
    R_rect[:3, :3] = cam.get("R_rect_00", 9).reshape(3, 3)
    velo_to_cam = np.eye(4)
    velo_to_cam[:3, :3] = velo.get("R", 9).reshape(3, 3)
    velo_to_cam[:3, 3] = velo.get("T", 3)
    P_rect, sizes = {}, {}
    for c in cameras:
        P_rect[c] = cam.get(f"P_rect_0{c}", 12).reshape(3, 4)
        w, h = cam.get(f"S_rect_0{c}", 2)
        if w < 1 or h < 1 or w != int(w) or h != int(h):
            line = cam.entries[f"S_rect_0{c}"].line
            raise DataError(f"{cam.path}, line {line}: S_rect_0{c} must be a positive integer size W H")
        sizes[c] = (int(h), int(w))
    return KittiRawCalib(R_rect, velo_to_cam, P_rect, sizes, cam.path)


def read_velodyne(path: str | Path) -> np.ndarray:
    """KITTI velodyne scan ``.bin`` -> ``(N, 4)`` float32 ``x, y, z, reflectance`` (velodyne frame)."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: missing velodyne scan")
    raw = np.fromfile(path, dtype=np.float32)
    if raw.size % 4:
        raise DataError(f"{path}: {raw.size} float32 values, expected a multiple of 4 (x, y, z, reflectance)")
    return raw.reshape(-1, 4)


def project_velodyne(
    points: np.ndarray, P_velo_to_image: np.ndarray, size: tuple[int, int], *, vel_depth: bool = True
) -> np.ndarray:
    """Sparse depth map of velodyne points (the standard KITTI GT procedure, see the module docs).

    Args:
        points: ``(N, >=3)`` velodyne points (x forward).
        P_velo_to_image: ``(3, 4)`` velodyne -> homogeneous pixels (``P_rect @ R_rect @ velo_to_cam``).
        size: image ``(H, W)``.
        vel_depth: store each point's velodyne ``x`` (its forward distance from the scanner), as the
            published Eigen ``gt_depths.npz`` does (monodepth2's ``generate_depth_map(...,
            vel_depth=True)``); ``False`` stores the rectified camera's Z. They differ by the
            scanner-to-camera offset (about 0.27 m).

    Returns:
        ``(H, W)`` float32 depth in metres, 0 where no point landed; several points in one pixel
        keep the smallest value.
    """
    h, w = size
    pts = points[points[:, 0] >= 0, :3].astype(np.float64)
    homo = np.concatenate([pts, np.ones((len(pts), 1))], axis=1)
    im = homo @ P_velo_to_image.T  # (N, 3): x z, y z, z
    with np.errstate(divide="ignore", invalid="ignore"):
        col = np.round(im[:, 0] / im[:, 2]) - 1  # MATLAB's one-based pixels, as the reference code
        row = np.round(im[:, 1] / im[:, 2]) - 1
    value = pts[:, 0] if vel_depth else im[:, 2]
    ok = (col >= 0) & (row >= 0) & (col < w) & (row < h)
    col, row, value = col[ok].astype(np.int64), row[ok].astype(np.int64), value[ok]
    flat = np.zeros(h * w)
    pixel = row * w + col
    # Written in point order, the last point of a pixel stays (numpy's fancy assignment in practice,
    # made explicit here).
    _, from_end = np.unique(pixel[::-1], return_index=True)
    last = len(pixel) - 1 - from_end
    flat[pixel[last]] = value[last]
    group = row * (w - 1) + col - 1  # monodepth2's sub2ind (see the module docs)
    _, first, inverse, counts = np.unique(group, return_index=True, return_inverse=True, return_counts=True)
    lowest = np.full(len(first), np.inf)
    np.minimum.at(lowest, inverse, value)
    dupes = counts > 1
    flat[pixel[first[dupes]]] = lowest[dupes]
    flat[flat < 0] = 0.0
    return flat.reshape(h, w).astype(np.float32)


def generate_depth_map(
    calib: KittiRawCalib, velodyne_path: str | Path, cam: int = 2, *, vel_depth: bool = True
) -> np.ndarray:
    """GT depth ``(H, W)`` float32 of camera ``cam`` from one velodyne scan (H, W from ``S_rect``);
    ``vel_depth`` as :func:`project_velodyne` (the published files' convention by default)."""
    return project_velodyne(
        read_velodyne(velodyne_path), calib.P_velo_to_image(cam), calib.image_size(cam), vel_depth=vel_depth
    )


# ----------------------------------------------------------------------------------- odometry
@dataclass(frozen=True)
class OdometryCalib:
    """``sequences/<seq>/calib.txt``: rectified projections ``P0 .. P3`` ``(3, 4)``."""

    P: dict[int, np.ndarray]
    path: Path

    def K(self, cam: int) -> np.ndarray:
        return self.P[cam][:, :3].copy()

    def cam0_to_cam(self, cam: int) -> np.ndarray:
        """``(4, 4)`` points in rectified camera 0 -> camera ``cam`` (``x_c = x_0 + K^-1 P[:, 3]``)."""
        T = np.eye(4)
        T[:3, 3] = np.linalg.solve(self.K(cam), self.P[cam][:, 3])
        return T


def read_odometry_calib(path: str | Path, cameras: tuple[int, ...] = (0, 2, 3)) -> OdometryCalib:
    calib = CalibFile(path)
    return OdometryCalib({c: calib.get(f"P{c}", 12).reshape(3, 4) for c in cameras}, calib.path)


def read_odometry_poses(path: str | Path) -> np.ndarray:
    """``poses/<seq>.txt`` (12 numbers a line, camera 0 -> world, row-major 3x4) -> ``(N, 4, 4)``."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: missing ground-truth pose file (KITTI odometry poses/<seq>.txt)")
    poses = []
    for line_no, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError as exc:
            raise DataError(f"{path}, line {line_no}: unparsable pose ({exc})") from exc
        if len(values) != 12 or not np.isfinite(values).all():
            raise DataError(
                f"{path}, line {line_no}: expected 12 finite numbers (3x4 pose), got {len(values)}"
            )
        pose = np.eye(4)
        pose[:3] = np.reshape(values, (3, 4))
        poses.append(pose)
    if not poses:
        raise DataError(f"{path}: no poses")
    return np.stack(poses)


# ----------------------------------------------------------------------------------- Cityscapes
def read_cityscapes_camera(path: str | Path) -> tuple[float, float, float, float]:
    """``*_camera.json`` -> pixel intrinsics ``(fx, fy, u0, v0)`` of the left 8-bit image."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: missing Cityscapes camera file (camera/<split>/<city>/*_camera.json)")
    try:
        data = json.loads(path.read_text())
        intr = data["intrinsic"]
        values = tuple(float(intr[k]) for k in ("fx", "fy", "u0", "v0"))
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: invalid JSON ({exc})") from exc
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: expected 'intrinsic' with numbers fx, fy, u0, v0 ({exc!r})") from exc
    if values[0] <= 0 or values[1] <= 0:
        raise DataError(f"{path}: intrinsic fx, fy must be positive, got {values[:2]}")
    return values  # type: ignore[return-value]
