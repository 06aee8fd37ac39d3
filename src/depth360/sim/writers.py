"""Writers of the on-disk layouts of ``docs/data_layout.md`` (GS sequences, simulator pairs, files).

Floats in text files are written with ``%.10g``; the simulator's commands are rounded so that this
text parses back to the very same float64 values.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import torch
import yaml

from depth360.cameras import Lens, axisymmetric_from_lens
from depth360.data.io import write_depth_png
from depth360.geometry import CameraRig

#: Largest Z-depth a 16-bit millimetre PNG holds (m).
PNG16_MAX_DEPTH = 65.535


def write_rgb(path: Path, rgb: np.ndarray, jpeg_quality: int = 0) -> None:
    """``(H, W, 3)`` uint8 RGB -> PNG, or JPEG when ``jpeg_quality > 0`` (suffix must match)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    params = (
        [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
        if jpeg_quality > 0
        else [cv2.IMWRITE_PNG_COMPRESSION, 1]
    )
    if not cv2.imwrite(str(path), np.ascontiguousarray(rgb[..., ::-1]), params):
        raise OSError(f"could not write {path}")


def write_depth(path: Path, depth: np.ndarray) -> None:
    """``(H, W)`` float32 Z-depth (m, 0 = none) -> 16-bit PNG in mm (``.png``) or float32 ``.npy``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".npy":
        np.save(path, depth.astype(np.float32))
        return
    write_depth_png(path, depth, compression=1)


def write_mask(path: Path, mask: np.ndarray) -> None:
    """``(H, W)`` bool -> 8-bit PNG (255 = True)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), mask.astype(np.uint8) * 255, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
        raise OSError(f"could not write {path}")


def write_velocities(path: Path, times: np.ndarray, v: np.ndarray, omega: np.ndarray) -> None:
    """``velocities.csv``: ``frame,time,v,omega``, one row per frame."""
    lines = ["frame,time,v,omega"] + [
        f"{i},{t:.10g},{a:.10g},{b:.10g}" for i, (t, a, b) in enumerate(zip(times, v, omega))
    ]
    path.write_text("\n".join(lines) + "\n")


def write_poses(path: Path, poses: np.ndarray) -> None:
    """``poses.csv``: ``frame,x,y,yaw`` GT robot poses in the world."""
    lines = ["frame,x,y,yaw"] + [f"{i},{x:.10g},{y:.10g},{yaw:.10g}" for i, (x, y, yaw) in enumerate(poses)]
    path.write_text("\n".join(lines) + "\n")


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Header and ``(rows, columns)`` float64 values of a simple CSV."""
    text = Path(path).read_text().strip().splitlines()
    header = text[0].split(",")
    return header, np.asarray([[float(x) for x in line.split(",")] for line in text[1:]], dtype=np.float64)


def camera_dict(front: Lens, back: Lens, rig: CameraRig, lens_size: int, n_segments: int = 32) -> dict:
    """``camera.json`` content (docs/data_layout.md §4): the Lens dicts and their axisymmetric fits."""

    def one(lens: Lens) -> dict:
        cam = axisymmetric_from_lens(lens, n_segments, dtype=torch.float64)
        return {
            "lens": lens.to_dict(),
            "axisymmetric": {
                "b": cam.b[0].tolist(),
                "h": cam.h[0].tolist(),
                "r": cam.r[0].tolist(),
                "o": cam.o[0].tolist(),
            },
        }

    return {
        "image": {"lens_width": lens_size, "lens_height": lens_size},
        "rig": {"h_cam": rig.h_cam, "l_cam": rig.l_cam, "back_offset": [float(x) for x in rig.back_offset]},
        "lenses": {"front": one(front), "back": one(back)},
    }


def write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")


def write_dataset_yaml(root: Path, data: dict) -> None:
    root.mkdir(parents=True, exist_ok=True)
    (root / "dataset.yaml").write_text(yaml.safe_dump(data, sort_keys=False))


def gs_dataset_yaml(lens_size: int, rig: CameraRig) -> dict:
    return {
        "format": "depth360-gs",
        "version": 1,
        "image_width": 2 * lens_size,
        "image_height": lens_size,
        "rig": {"h_cam": rig.h_cam, "l_cam": rig.l_cam, "back_offset": [float(x) for x in rig.back_offset]},
    }


def pairs_dataset_yaml(lens_size: int, depth_format: str) -> dict:
    return {
        "format": "depth360-simpairs",
        "version": 1,
        "image_width": 2 * lens_size,
        "image_height": lens_size,
        "depth_format": depth_format,
    }


def write_splits(
    root: Path, names: dict[str, list[str]], *, folder: str = "splits", suffix: str = ".txt"
) -> None:
    """``<root>/<folder>/<split><suffix>``: one name per line."""
    (root / folder).mkdir(parents=True, exist_ok=True)
    for split, items in names.items():
        (root / folder / f"{split}{suffix}").write_text("".join(f"{n}\n" for n in items))
