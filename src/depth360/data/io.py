"""File reading with errors that name the file, the field and what was expected.

Everything a loader reads goes through here: images (OpenCV), depth maps (16-bit PNG in millimetres
or float32 ``.npy`` in metres), masks, ``velocities.csv`` tables and ``dataset.yaml`` headers.
"""

from __future__ import annotations

import csv
import json
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
import yaml

log = logging.getLogger(__name__)

#: Consecutive bad samples after which skip mode gives up (the data is broken, not a few files).
MAX_CONSECUTIVE_SKIPS = 100


class DataError(ValueError):
    """Bad or missing data; the message names the file (and row/field) and what was expected."""


def _check_file(path: Path, what: str) -> None:
    if not path.is_file():
        raise DataError(f"{path}: missing {what}")


def read_image(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """Read an 8-bit colour image as RGB float32 in [0, 1].

    Args:
        path: PNG/JPEG file.
        size: expected ``(height, width)``; a different size is an error.

    Returns:
        ``(H, W, 3)`` float32.
    """
    path = Path(path)
    _check_file(path, "image")
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DataError(f"{path}: unreadable or corrupt image (OpenCV could not decode it)")
    if size is not None and img.shape[:2] != tuple(size):
        raise DataError(
            f"{path}: wrong image size {img.shape[1]}x{img.shape[0]}, expected {size[1]}x{size[0]} (W x H)"
        )
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0


def read_mask(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """Read an 8-bit mask (255 = valid) as bool ``(H, W)``."""
    path = Path(path)
    _check_file(path, "mask")
    m = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if m is None:
        raise DataError(f"{path}: unreadable or corrupt mask image")
    if size is not None and m.shape[:2] != tuple(size):
        raise DataError(
            f"{path}: wrong mask size {m.shape[1]}x{m.shape[0]}, expected {size[1]}x{size[0]} (W x H)"
        )
    return m >= 128


def read_depth(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """Read a Z-depth map in metres: 16-bit PNG in millimetres or float32 ``.npy`` in metres.

    Returns:
        ``(H, W)`` float32, 0 where there is no depth (NaN in ``.npy`` files also means none).
    """
    path = Path(path)
    _check_file(path, "depth map")
    if path.suffix == ".npy":
        try:
            d = np.load(path).astype(np.float32)
        except (ValueError, OSError) as exc:
            raise DataError(f"{path}: unreadable depth .npy ({exc})") from exc
        d = np.where(np.isfinite(d), d, 0.0).astype(np.float32)
    else:
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise DataError(f"{path}: unreadable or corrupt depth PNG")
        if raw.dtype != np.uint16 or raw.ndim != 2:
            raise DataError(
                f"{path}: expected a single-channel 16-bit PNG (millimetres), got {raw.dtype} {raw.shape}"
            )
        d = raw.astype(np.float32) / 1000.0
    if d.ndim != 2:
        raise DataError(f"{path}: expected a 2-D depth map, got shape {d.shape}")
    if size is not None and d.shape != tuple(size):
        raise DataError(
            f"{path}: wrong depth size {d.shape[1]}x{d.shape[0]}, expected {size[1]}x{size[0]} (W x H)"
        )
    if (d < 0).any():
        raise DataError(f"{path}: negative depth values")
    return d


def write_depth_png(path: Path, depth_m: np.ndarray) -> None:
    """Write a Z-depth map (metres) as 16-bit PNG millimetres (values clipped to 65.535 m)."""
    mm = np.clip(np.round(np.nan_to_num(depth_m, nan=0.0) * 1000.0), 0, 65535).astype(np.uint16)
    if not cv2.imwrite(str(path), mm):
        raise DataError(f"{path}: could not write depth PNG")


@dataclass(frozen=True)
class VelocityTable:
    """A sequence's ``velocities.csv``: one row per frame."""

    frame: np.ndarray  # (N,) int64
    time: np.ndarray  # (N,) float64 seconds
    v: np.ndarray  # (N,) float64 m/s
    omega: np.ndarray  # (N,) float64 rad/s
    bad_rows: tuple[int, ...] = ()  # frames whose row was missing or invalid (skip mode)


VELOCITY_COLUMNS = ("frame", "time", "v", "omega")


def read_velocities(path: Path, frames: list[int], *, skip_bad: bool = False) -> VelocityTable:
    """Read and validate a velocity table against the frames present.

    Every frame must have exactly one row with finite ``time, v, omega``, and time must increase.
    With ``skip_bad`` the offending frames are reported in ``bad_rows`` instead of raising.
    """
    path = Path(path)
    _check_file(path, "velocity table (velocities.csv)")
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        header = tuple(reader.fieldnames or ())
        missing = [c for c in VELOCITY_COLUMNS if c not in header]
        if missing:
            raise DataError(
                f"{path}: missing column(s) {missing}; expected header {','.join(VELOCITY_COLUMNS)}"
            )
        rows: dict[int, tuple[float, float, float]] = {}
        bad: set[int] = set()
        for line_no, row in enumerate(reader, start=2):
            try:
                frame = int(row["frame"])
                values = tuple(float(row[c]) for c in ("time", "v", "omega"))
            except (TypeError, ValueError) as exc:
                if not skip_bad:
                    raise DataError(f"{path}, line {line_no}: unparsable row {row!r} ({exc})") from exc
                continue
            if frame in rows:
                raise DataError(f"{path}, line {line_no}: duplicate row for frame {frame}")
            if not all(math.isfinite(x) for x in values):
                if not skip_bad:
                    raise DataError(
                        f"{path}, line {line_no}: non-finite value in row for frame {frame}: {values}"
                    )
                bad.add(frame)
                continue
            rows[frame] = values  # type: ignore[assignment]
    for f in frames:
        if f not in rows and f not in bad:
            if not skip_bad:
                raise DataError(f"{path}: missing velocity row for frame {f}")
            bad.add(f)
    good = [f for f in frames if f in rows]
    times = np.array([rows[f][0] for f in good], dtype=np.float64)
    if len(times) > 1 and not (np.diff(times) > 0).all():
        i = int(np.argmin(np.diff(times)))
        raise DataError(
            f"{path}: time must increase strictly, frame {good[i + 1]} is not after frame {good[i]}"
        )
    table = {f: rows.get(f, (math.nan, 0.0, 0.0)) for f in frames}
    arr = np.array([table[f] for f in frames], dtype=np.float64).reshape(-1, 3)
    return VelocityTable(
        frame=np.asarray(frames, dtype=np.int64),
        time=arr[:, 0],
        v=arr[:, 1],
        omega=arr[:, 2],
        bad_rows=tuple(sorted(bad)),
    )


def read_dataset_header(root: Path, expected_format: str) -> dict:
    """Read ``<root>/dataset.yaml`` and check its ``format``."""
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root}: dataset folder does not exist (expected a '{expected_format}' dataset)")
    path = root / "dataset.yaml"
    if not path.is_file():
        raise DataError(
            f"{path}: missing dataset header; expected a '{expected_format}' dataset (docs/data_layout.md)"
        )
    try:
        header = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise DataError(f"{path}: invalid YAML ({exc})") from exc
    if header.get("format") != expected_format:
        raise DataError(f"{path}: field 'format' is {header.get('format')!r}, expected {expected_format!r}")
    return header


def read_split(root: Path, split: str) -> list[str]:
    path = Path(root) / "splits" / f"{split}.txt"
    _check_file(path, f"split list for '{split}'")
    names = [ln.strip() for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    if not names:
        raise DataError(f"{path}: split '{split}' lists no entries")
    return names


def read_camera_json(path: Path) -> dict | None:
    path = Path(path)
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise DataError(f"{path}: invalid JSON ({exc})") from exc


def list_frames(folder: Path, suffixes: tuple[str, ...] = (".png", ".jpg", ".jpeg")) -> list[Path]:
    """Frame files of a folder in index order (stems must be integers)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise DataError(f"{folder}: missing frame folder")
    files = [p for p in folder.iterdir() if p.suffix.lower() in suffixes]
    bad = [p.name for p in files if not p.stem.isdigit()]
    if bad:
        raise DataError(f"{folder}: frame file names must be integer indices, got {bad[:3]}")
    return sorted(files, key=lambda p: int(p.stem))


def load_or_skip(load: Callable[[int], dict], index: int, length: int, skip: bool, where: object) -> dict:
    """``load(index)``; on a :class:`DataError`, raise - or with ``skip`` try the next samples.

    The returned item carries ``skipped``: how many bad samples were passed over to produce it (the
    module sums these across workers and processes and reports the total).
    """
    attempts = 0
    while True:
        try:
            item = load(index)
            item["skipped"] = torch.tensor(attempts)
            return item
        except DataError as exc:
            if not skip:
                raise
            attempts += 1
            log.warning("skipping bad sample: %s", exc)
            if attempts > MAX_CONSECUTIVE_SKIPS:
                raise DataError(
                    f"{where}: more than {MAX_CONSECUTIVE_SKIPS} consecutive bad samples; last: {exc}"
                ) from exc
            index = (index + 1) % length
