"""Small dataset trees in the real on-disk formats, written by the tests themselves.

* :func:`write_kitti_raw` - KITTI raw: two recording days of different image sizes, PNG frames,
  velodyne ``.bin`` scans, ``calib_cam_to_cam.txt`` / ``calib_velo_to_cam.txt`` in KITTI's text
  format (real KITTI values scaled to a small image), monodepth2-style split files.
* :func:`write_kitti_odometry` - KITTI odometry: sequences with ``image_2``, ``calib.txt`` and
  ``poses/<seq>.txt`` of a known trajectory.
* :func:`write_cityscapes` - Cityscapes ``leftImg8bit_sequence`` + ``camera`` JSON.
* :func:`write_folder_dataset` - an image folder and an MJPG video.
* :func:`theta_frame` - a raw 1280x720 THETA S dual-fisheye frame with two drawn circles.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

# Real KITTI 2011_09_26 calibration (full 1242x375 images), scaled per day below.
R_RECT_00 = [
    9.999239e-01, 9.837760e-03, -7.445048e-03,
    -9.869795e-03, 9.999421e-01, -4.278459e-03,
    7.402527e-03, 4.351614e-03, 9.999631e-01,
]  # fmt: skip
P_RECT = {
    2: [7.215377e02, 0.0, 6.095593e02, 4.485728e01,
        0.0, 7.215377e02, 1.728540e02, 2.163791e-01,
        0.0, 0.0, 1.0, 2.745884e-03],
    3: [7.215377e02, 0.0, 6.095593e02, -3.395242e02,
        0.0, 7.215377e02, 1.728540e02, 2.199936e00,
        0.0, 0.0, 1.0, 2.729905e-03],
}  # fmt: skip
VELO_R = [
    7.533745e-03, -9.999714e-01, -6.166020e-04,
    1.480249e-02, 7.280733e-04, -9.998902e-01,
    9.998621e-01, 7.523790e-03, 1.480755e-02,
]  # fmt: skip
VELO_T = [-4.069766e-03, -7.631618e-02, -2.717806e-01]
FULL_SIZE = (375, 1242)  # (H, W) of the real calibration

# Two recording days with different image sizes (as KITTI's days), 6 frames per drive.
DAYS = {"2011_09_26": (38, 124), "2011_09_28": (37, 122)}
DRIVES = {"2011_09_26": "2011_09_26_drive_0001_sync", "2011_09_28": "2011_09_28_drive_0002_sync"}
N_FRAMES = 6


def fmt(values) -> str:
    return " ".join(f"{float(v):.6e}" for v in np.asarray(values, dtype=np.float64).reshape(-1))


def scaled_P(cam: int, size: tuple[int, int]) -> np.ndarray:
    """``P_rect_0c`` of the real calibration for a ``size = (H, W)`` image (pixel centres kept)."""
    P = np.array(P_RECT[cam], dtype=np.float64).reshape(3, 4)
    sy, sx = size[0] / FULL_SIZE[0], size[1] / FULL_SIZE[1]
    S = np.array([[sx, 0, 0.5 * sx - 0.5], [0, sy, 0.5 * sy - 0.5], [0, 0, 1.0]])
    return S @ P


def calib_cam_to_cam_text(size: tuple[int, int], cams=(0, 1, 2, 3)) -> str:
    """``calib_cam_to_cam.txt`` in KITTI's exact format for ``size = (H, W)``."""
    h, w = size
    lines = ["calib_time: 09-Jan-2012 13:57:47", "corner_dist: 9.950000e-02"]
    for c in cams:
        P = scaled_P(2 if c in (0, 2) else 3, size)
        if c in (0, 1):
            P = P.copy()
            P[:, 3] = 0 if c == 0 else [-3.875744e01 * w / FULL_SIZE[1], 0, 0]
        lines += [
            f"S_0{c}: {fmt([w * 1.12, h * 1.37])}",
            f"K_0{c}: {fmt([P[0, 0], 0, P[0, 2], 0, P[1, 1], P[1, 2], 0, 0, 1])}",
            f"D_0{c}: {fmt([-3.7e-01, 2.0e-01, 2.2e-03, 1.4e-03, -7.2e-02])}",
            f"R_0{c}: {fmt(np.eye(3))}",
            f"T_0{c}: {fmt([0.06 * (c == 2), 0, 0])}",
            f"S_rect_0{c}: {fmt([w, h])}",
            f"R_rect_0{c}: {fmt(R_RECT_00 if c == 0 else np.eye(3))}",
            f"P_rect_0{c}: {fmt(P)}",
        ]
    return "\n".join(lines) + "\n"


def calib_velo_to_cam_text() -> str:
    return (
        "calib_time: 15-Mar-2012 11:37:16\n"
        f"R: {fmt(VELO_R)}\nT: {fmt(VELO_T)}\n"
        "delta_f: 0.000000e+00 0.000000e+00\ndelta_c: 0.000000e+00 0.000000e+00\n"
    )


def smooth_image(rng: np.random.Generator, size: tuple[int, int], shift: int = 0) -> np.ndarray:
    """``(H, W, 3)`` uint8 textured image (low-frequency noise), shifted by ``shift`` columns."""
    h, w = size
    base = rng.random((max(2, h // 4), max(2, (w + shift) // 4) + 2, 3)).astype(np.float32)
    big = cv2.resize(base, (base.shape[1] * 4, base.shape[0] * 4), interpolation=cv2.INTER_CUBIC)
    big = cv2.resize(big, (w + abs(shift) + 8, h), interpolation=cv2.INTER_LINEAR)
    return (np.clip(big[:, shift + 4 : shift + 4 + w], 0, 1) * 255).astype(np.uint8)


def velodyne_points(rng: np.random.Generator, n: int = 2500) -> np.ndarray:
    """``(n, 4)`` float32 scan: mostly ahead of the car, some behind (``x < 0``, dropped)."""
    x = rng.uniform(-5, 95, n)
    y = rng.uniform(-12, 12, n)
    z = -1.5 + np.abs(x) * rng.uniform(-0.15, 0.1, n)  # spread over the image rows at every range
    r = rng.uniform(0, 1, n)
    return np.stack([x, y, z, r], 1).astype(np.float32)


def write_kitti_raw(root: Path, seed: int = 0, right: bool = True) -> Path:
    """A KITTI raw tree (see the module docs) with splits under ``<root>/splits``."""
    rng = np.random.default_rng(seed)
    for day, size in DAYS.items():
        (root / day).mkdir(parents=True, exist_ok=True)
        (root / day / "calib_cam_to_cam.txt").write_text(calib_cam_to_cam_text(size))
        (root / day / "calib_velo_to_cam.txt").write_text(calib_velo_to_cam_text())
        drive = root / day / DRIVES[day]
        scene = rng.integers(0, 10_000)
        for cam in (2, 3) if right else (2,):
            folder = drive / f"image_0{cam}" / "data"
            folder.mkdir(parents=True, exist_ok=True)
            for i in range(N_FRAMES):
                img = smooth_image(np.random.default_rng(scene), size, shift=2 * i + (cam == 3))
                cv2.imwrite(str(folder / f"{i:010d}.png"), img)
        velo = drive / "velodyne_points" / "data"
        velo.mkdir(parents=True, exist_ok=True)
        for i in range(N_FRAMES):
            velodyne_points(rng).tofile(velo / f"{i:010d}.bin")
    folders = [f"{day}/{DRIVES[day]}" for day in DAYS]
    train = [
        f"{f} {i} {s}"
        for f in folders
        for i in range(1, N_FRAMES - 1)
        for s in (("l", "r") if right else ("l",))
    ]
    val = [f"{folders[0]} 2 l", f"{folders[1]} 3 {'r' if right else 'l'}", f"{folders[0]} 4 l"]
    test = [f"{folders[0]} {i:010d} l" for i in (0, 3, 5)] + [f"{folders[1]} {i:010d} l" for i in (1, 4)]
    write_lines(root / "splits" / "eigen_zhou" / "train_files.txt", train)
    write_lines(root / "splits" / "eigen_zhou" / "val_files.txt", val)
    write_lines(root / "splits" / "eigen" / "test_files.txt", test)
    return root


def write_lines(path: Path, lines: list[str]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{ln}\n" for ln in lines))


# ----------------------------------------------------------------------------------- odometry
ODOM_SIZE = (37, 122)
ODOM_FRAMES = 9


def odometry_trajectory(n: int, seq: int) -> np.ndarray:
    """``(n, 4, 4)`` camera-0 -> world poses: forward along z with a slow yaw turn (camera axes)."""
    poses = []
    for i in range(n):
        yaw = 0.05 * i * (1 if seq % 2 else -1)
        c, s = np.cos(yaw), np.sin(yaw)
        pose = np.eye(4)
        pose[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]  # rotation about the camera's y (down) axis
        pose[:3, 3] = [100.0 + 0.3 * i * s, 1.5, 200.0 + 1.1 * i]
        poses.append(pose)
    return np.stack(poses)


def write_kitti_odometry(root: Path, seed: int = 1, sequences=(0, 1, 9, 10)) -> Path:
    rng = np.random.default_rng(seed)
    (root / "poses").mkdir(parents=True, exist_ok=True)
    for seq in sequences:
        folder = root / "sequences" / f"{seq:02d}"
        (folder / "image_2").mkdir(parents=True, exist_ok=True)
        scene = rng.integers(0, 10_000)
        for i in range(ODOM_FRAMES):
            cv2.imwrite(
                str(folder / "image_2" / f"{i:06d}.png"),
                smooth_image(np.random.default_rng(scene), ODOM_SIZE, i),
            )
        P = {c: scaled_P(2 if c in (0, 2) else 3, ODOM_SIZE) for c in range(4)}
        P[0] = P[0].copy()
        P[0][:, 3] = 0
        lines = [f"P{c}: {fmt(P[c])}" for c in range(4)] + [f"Tr: {fmt(np.eye(4)[:3])}"]
        (folder / "calib.txt").write_text("\n".join(lines) + "\n")
        poses = odometry_trajectory(ODOM_FRAMES, seq)
        (root / "poses" / f"{seq:02d}.txt").write_text("".join(fmt(p[:3]) + "\n" for p in poses))
    write_lines(
        root / "splits" / "odom" / "train_files.txt",
        [f"{s} {i} l" for s in (0, 1) for i in range(1, ODOM_FRAMES - 1)],
    )
    for seq in (9, 10):
        write_lines(
            root / "splits" / "odom" / f"test_files_{seq:02d}.txt",
            [f"{seq} {i} l" for i in range(ODOM_FRAMES - 1)],
        )
    return root


# ----------------------------------------------------------------------------------- Cityscapes
CITY_SIZE = (1024, 2048)
CITY_K = {"fx": 2262.52, "fy": 2265.3017905988554, "u0": 1096.98, "v0": 513.137}


def write_cityscapes(root: Path, frames=range(0, 6), seed: int = 2, size=CITY_SIZE) -> Path:
    rng = np.random.default_rng(seed)
    for city, seq in (("aachen", 0), ("bochum", 12)):
        folder = root / "leftImg8bit_sequence" / "train" / city
        folder.mkdir(parents=True, exist_ok=True)
        scene = rng.integers(0, 10_000)
        small = (size[0] // 8, size[1] // 8)
        for f in frames:
            img = cv2.resize(
                smooth_image(np.random.default_rng(scene), small, f),
                size[::-1],
                interpolation=cv2.INTER_LINEAR,
            )
            cv2.imwrite(str(folder / f"{city}_{seq:06d}_{f:06d}_leftImg8bit.png"), img)
        cam = root / "camera" / "train" / city
        cam.mkdir(parents=True, exist_ok=True)
        data = {
            "baseline": 0.22,
            "extrinsic": {"pitch": 0.038, "x": 1.7, "y": 0.1, "z": 1.18},
            "intrinsic": CITY_K,
        }
        (cam / f"{city}_{seq:06d}_000019_camera.json").write_text(json.dumps(data))
    return root


# ----------------------------------------------------------------------------------- folders
def write_folder_dataset(root: Path, seed: int = 3) -> Path:
    """``<root>/walk/`` (PNG frames, unpadded names) and ``<root>/ride.avi`` (MJPG video)."""
    rng = np.random.default_rng(seed)
    walk = root / "walk"
    walk.mkdir(parents=True, exist_ok=True)
    scene = rng.integers(0, 10_000)
    for i in range(5):
        cv2.imwrite(str(walk / f"frame{i}.png"), smooth_image(np.random.default_rng(scene), (90, 160), i))
    writer = cv2.VideoWriter(str(root / "ride.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (320, 180))
    scene = rng.integers(0, 10_000)
    for i in range(6):
        writer.write(smooth_image(np.random.default_rng(scene), (180, 320), 2 * i))
    writer.release()
    return root


# ----------------------------------------------------------------------------------- THETA S
def theta_frame(value: int = 0, size=(720, 1280)) -> np.ndarray:
    """A raw THETA S frame: two filled circles (front/back image circles) on black, BGR uint8."""
    frame = np.zeros((*size, 3), dtype=np.uint8)
    cv2.circle(frame, (310, 321), 280, (90 + value, 60, 40), -1)
    cv2.circle(frame, (971, 321), 280, (40, 60, 90 + value), -1)
    return frame
