"""File reading with errors that name the file, the field and what was expected.

Everything a loader reads goes through here: images (OpenCV), depth maps (16-bit PNG in millimetres
or float32 ``.npy`` in metres), masks, ``velocities.csv`` tables and ``dataset.yaml`` headers.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import re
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


#: Frame files of the training datasets and the importers: the formats whose integrity the setup
#: checks understand (PNG's IEND chunk, JPEG's end-of-image marker).
FRAME_SUFFIXES = (".png", ".jpg", ".jpeg")
#: Image files the prediction tool reads (anything OpenCV decodes).
IMAGE_SUFFIXES = (*FRAME_SUFFIXES, ".bmp", ".tif", ".tiff", ".webp")
#: Video files the tools read (anything OpenCV's FFmpeg backend decodes).
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm", ".mpg", ".mpeg")


def natural_key(name: str) -> list:
    """Sort key of file names: ``frame2`` before ``frame10``, case-insensitive."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


class DataError(ValueError):
    """Bad or missing data; the message names the file (and row/field) and what was expected."""


def _check_file(path: Path, what: str) -> None:
    if not path.is_file():
        raise DataError(f"{path}: missing {what}")


#: Problems listed in one setup error (the rest are counted).
MAX_REPORTED_PROBLEMS = 20

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def _image_kind(head: bytes) -> str | None:
    if head.startswith(_PNG_SIGNATURE):
        return "PNG"
    if head.startswith(b"\xff\xd8"):
        return "JPEG"
    return None


def _is_complete(kind: str, tail: bytes) -> bool:
    """PNG: the IEND chunk ends the file; JPEG: the end-of-image marker FFD9 (trailing padding allowed)."""
    if kind == "PNG":
        return tail.endswith(b"IEND\xaeB`\x82")
    return tail.rstrip(b"\x00\r\n ").endswith(b"\xff\xd9")


def _truncated(kind: str) -> str:
    marker = "IEND chunk" if kind == "PNG" else "end-of-image marker FFD9"
    return f"truncated {kind} file (the file ends before its {marker})"


def _header_size(kind: str, head: bytes) -> tuple[int, int] | None:
    """``(height, width)`` from a PNG IHDR or a JPEG start-of-frame segment (None if not found)."""
    if kind == "PNG":
        if len(head) < 24 or head[12:16] != b"IHDR":
            return None
        return int.from_bytes(head[20:24], "big"), int.from_bytes(head[16:20], "big")
    i = 2
    while i + 9 < len(head):
        if head[i] != 0xFF:
            return None
        marker = head[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            i += 2
            continue
        length = int.from_bytes(head[i + 2 : i + 4], "big")
        if marker in _JPEG_SOF:
            return int.from_bytes(head[i + 5 : i + 7], "big"), int.from_bytes(head[i + 7 : i + 9], "big")
        i += 2 + length
    return None


def image_problem(path: Path, size: tuple[int, int] | None = None, what: str = "image") -> str | None:
    """Why an image file cannot be used, without decoding it, or None.

    Checks existence, the PNG/JPEG signature, truncation (PNG IEND / JPEG end-of-image marker) and
    the size in the header against ``size = (height, width)``. Reads the first 64 KiB and the last
    bytes of the file only, so verifying a whole dataset at setup is cheap.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            head = fh.read(65536)
            fh.seek(0, 2)
            n = fh.tell()
            fh.seek(max(0, n - 64))
            tail = fh.read()
    except FileNotFoundError:
        return f"missing {what}"
    except OSError as exc:
        return f"unreadable {what} ({exc.strerror or exc})"
    kind = _image_kind(head)
    if kind is None:
        return f"corrupt {what}: not a PNG or JPEG file (unknown signature)"
    hw = _header_size(kind, head)
    if hw is None:
        return f"corrupt {what}: no {kind} image header"
    if not _is_complete(kind, tail):
        return _truncated(kind)
    if size is not None and hw != tuple(size):
        return f"wrong {what} size {hw[1]}x{hw[0]}, expected {size[1]}x{size[0]} (W x H)"
    return None


def image_header_size(path: Path) -> tuple[int, int] | None:
    """``(height, width)`` of a PNG/JPEG from its header (None if unreadable)."""
    try:
        with Path(path).open("rb") as fh:
            head = fh.read(65536)
    except OSError:
        return None
    kind = _image_kind(head)
    return _header_size(kind, head) if kind else None


def depth_problem(path: Path, size: tuple[int, int] | None = None) -> str | None:
    """Why a depth map (16-bit PNG or ``.npy``) cannot be used, without reading its data, or None."""
    path = Path(path)
    if path.suffix != ".npy":
        return image_problem(path, size, "depth map")
    if not path.is_file():
        return "missing depth map"
    try:
        shape = np.load(path, mmap_mode="r").shape
    except (ValueError, OSError) as exc:
        return f"unreadable depth .npy ({exc})"
    if len(shape) != 2:
        return f"expected a 2-D depth map, got shape {tuple(shape)}"
    if size is not None and tuple(shape) != tuple(size):
        return f"wrong depth size {shape[1]}x{shape[0]}, expected {size[1]}x{size[0]} (W x H)"
    return None


def problems_error(where: object, problems: list[tuple[object, str]]) -> DataError:
    """One error listing every problem ``(file, what is wrong)`` found at setup (up to a limit)."""
    shown = problems[:MAX_REPORTED_PROBLEMS]
    lines = [f"  {f}: {why}" for f, why in shown]
    more = len(problems) - len(shown)
    if more:
        lines.append(f"  ... and {more} more")
    n = len(problems)
    return DataError(
        f"{where}: {n} problem{'s' if n != 1 else ''} found at setup "
        f"(data.on_error=skip drops the affected samples instead):\n" + "\n".join(lines)
    )


def split_message(exc: Exception) -> tuple[object, str]:
    """``"<file>: <what>"`` (a :class:`DataError`'s message) -> ``(file, what)`` for a setup report."""
    head, sep, tail = str(exc).partition(": ")
    return (head, tail) if sep else ("", str(exc))


def _decode(path: Path, flags: int, what: str) -> np.ndarray:
    """Read and decode an image file; a truncated PNG/JPEG is an error naming the file."""
    try:
        buf = np.fromfile(str(path), dtype=np.uint8)
    except OSError as exc:
        raise DataError(f"{path}: unreadable {what} ({exc.strerror or exc})") from None
    head = buf[:65536].tobytes()
    kind = _image_kind(head)
    if kind is not None and _header_size(kind, head) and not _is_complete(kind, buf[-64:].tobytes()):
        raise DataError(f"{path}: {_truncated(kind)}")
    img = cv2.imdecode(buf, flags) if buf.size else None
    if img is None:
        raise DataError(f"{path}: unreadable or corrupt {what} (OpenCV could not decode it)")
    return img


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
    img = _decode(path, cv2.IMREAD_COLOR, "image")
    if size is not None and img.shape[:2] != tuple(size):
        raise DataError(
            f"{path}: wrong image size {img.shape[1]}x{img.shape[0]}, expected {size[1]}x{size[0]} (W x H)"
        )
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB).astype(np.float32) / 255.0


def read_mask(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """Read an 8-bit mask (255 = valid) as bool ``(H, W)``."""
    path = Path(path)
    _check_file(path, "mask")
    m = _decode(path, cv2.IMREAD_GRAYSCALE, "mask image")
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
        raw = _decode(path, cv2.IMREAD_UNCHANGED, "depth PNG")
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


def write_depth_png(path: Path, depth_m: np.ndarray, compression: int | None = None) -> None:
    """Write a Z-depth map (metres, 0 or NaN = none) as 16-bit PNG millimetres (clipped to 65.535 m),
    the encoding :func:`read_depth` reads; ``compression``: OpenCV's PNG level (None: its default)."""
    mm = np.clip(np.round(np.nan_to_num(depth_m, nan=0.0) * 1000.0), 0, 65535).astype(np.uint16)
    params = [] if compression is None else [cv2.IMWRITE_PNG_COMPRESSION, int(compression)]
    if not cv2.imwrite(str(path), mm, params):
        raise DataError(f"{path}: could not write depth PNG")


@dataclass(frozen=True)
class VelocityTable:
    """A sequence's ``velocities.csv``: one row per frame."""

    frame: np.ndarray  # (N,) int64
    time: np.ndarray  # (N,) float64 seconds
    v: np.ndarray  # (N,) float64 m/s
    omega: np.ndarray  # (N,) float64 rad/s
    bad_rows: tuple[int, ...] = ()  # frames whose row was missing or invalid (skip mode)
    bad_reasons: tuple[str, ...] = ()  # why, for each of bad_rows (line and field)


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
        bad: dict[int, str] = {}
        for line_no, row in enumerate(reader, start=2):
            try:
                frame = int(row["frame"])
                values = tuple(float(row[c]) for c in ("time", "v", "omega"))
            except (TypeError, ValueError) as exc:
                if not skip_bad:
                    raise DataError(f"{path}, line {line_no}: unparsable row {row!r} ({exc})") from exc
                try:
                    bad[int(row["frame"])] = f"line {line_no}: unparsable velocity row ({exc})"
                except (TypeError, ValueError):
                    pass  # no frame number: the frame is reported as missing its row below
                continue
            if frame in rows:
                raise DataError(f"{path}, line {line_no}: duplicate row for frame {frame}")
            if not all(math.isfinite(x) for x in values):
                if not skip_bad:
                    raise DataError(
                        f"{path}, line {line_no}: non-finite value in row for frame {frame}: {values}"
                    )
                fields = [c for c, x in zip(("time", "v", "omega"), values) if not math.isfinite(x)]
                bad[frame] = f"line {line_no}: non-finite velocity field(s) {fields} of frame {frame}"
                continue
            rows[frame] = values  # type: ignore[assignment]
    for f in frames:
        if f not in rows and f not in bad:
            if not skip_bad:
                raise DataError(f"{path}: missing velocity row for frame {f}")
            bad[f] = f"missing velocity row for frame {f}"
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
        bad_reasons=tuple(bad[f] for f in sorted(bad)),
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


def skip_summary(entries: list[str]) -> dict[str, int]:
    """Counts of skipped samples by reason (``"<file>: <reason>"`` entries; numbers stripped)."""
    import re

    counts: dict[str, int] = {}
    for entry in entries:
        reason = entry.rsplit(": ", 1)[-1] if ": " in entry else entry
        reason = reason.split(", ")[0]
        reason = re.sub(r"\((?=[^)]*[\s/\d])[^)]*\)|\[.*?\]|line \d+|\d+(x\d+)?", "", reason)
        reason = re.sub(r"\s+", " ", reason).strip(" ,:")
        counts[reason] = counts.get(reason, 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: -kv[1]))


def report_skipped(entries: list[str], where: object = "data") -> None:
    """One warning summarising every sample ``on_error=skip`` dropped at setup, by reason."""
    if not entries:
        return
    summary = ", ".join(f"{n} x {reason}" for reason, n in skip_summary(entries).items())
    shown = "\n".join(f"  {e}" for e in entries[:MAX_REPORTED_PROBLEMS])
    more = len(entries) - MAX_REPORTED_PROBLEMS
    tail = f"\n  ... and {more} more (all in results.json, 'data_skipped')" if more > 0 else ""
    log.warning(
        "%s: data.on_error=skip dropped %d sample(s) at setup (%s):\n%s%s",
        where,
        len(entries),
        summary,
        shown,
        tail,
    )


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
