"""Import raw RICOH THETA S dual-fisheye frames and a velocity log as a GS-style dataset.

    python -m depth360.data.import_theta input=<video | image folder> velocities=<csv> out=<dir>

Each 1280x720 live-stream frame holds two fisheye circles (docs/design.md §5): front centre (310, 321), back
centre (971, 321), radius 280 px. Each lens's ``2r x 2r`` square around its centre is transposed
and flipped (front: about the vertical axis, OpenCV flip code 1; back: about the horizontal axis,
code 0), resized to 128x128, and the two are written side by side (front | back, 256x128) as in the
GO Stanford dataset. ``mask.png`` marks the pixels inside both image circles.

The velocity log is a CSV with its own time stamps (``time, v, omega``: s, m/s, rad/s); v and omega
are linearly interpolated at the frame times (``time_offset`` moves the frame clock onto the log's).
Frames outside the log, or inside a gap longer than ``max_gap`` seconds, are reported and dropped;
each run of kept frames becomes a sequence (``<name>``, or ``<name>_<k>`` if the log has gaps).
Frame times come from the video (``CAP_PROP_POS_MSEC`` or its fps) or, for an image folder, from a
times file (one time a line) or ``fps``. Importing into an existing dataset adds the sequences and
appends them to ``splits/<split>.txt``. Layout: docs/data_layout.md §1; all values: conf/import_theta.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import re
import shutil
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from depth360 import CONF_DIR as PACKAGE_CONF_DIR
from depth360.data.io import (
    FRAME_SUFFIXES,
    VIDEO_SUFFIXES,
    DataError,
    natural_key,
    read_dataset_header,
    read_mask,
)
from depth360.data.transforms import resize_mask

log = logging.getLogger(__name__)

CONF_DIR = PACKAGE_CONF_DIR / "import_theta"
#: Seconds by which a frame time may fall outside the velocity log and still count as inside it.
TIME_TOLERANCE = 1e-6


# ----------------------------------------------------------------------------------- config
@dataclass
class LensCrop:
    """One fisheye circle of the raw frame and how it is turned upright."""

    center: list[int] = field(default_factory=lambda: [310, 321])  # (x, y) pixels of the raw frame
    transpose: bool = True
    flip: int | None = 1  # cv2.flip code: 1 about the vertical axis, 0 about the horizontal, -1 both


@dataclass
class ThetaImportConfig:
    input: str = "???"
    velocities: str = "???"
    out: str = "???"
    name: str | None = None  # sequence name (default: the input's file or folder name)
    split: str = "train"
    times: str | None = None  # image folders: file of frame times (s), one a line
    fps: float | None = None  # image folders: frame rate instead of a times file
    start_time: float = 0.0  # image folders with fps: time of the first frame (s)
    time_source: str = "auto"  # videos: msec (CAP_PROP_POS_MSEC), fps, or auto (msec if it moves)
    time_offset: float = 0.0  # added to frame times to put them on the velocity log's clock (s)
    velocity_columns: dict = field(default_factory=lambda: {"time": "time", "v": "v", "omega": "omega"})
    max_gap: float = 0.5  # a frame between log samples further apart than this is outside (s)
    min_frames: int = 2  # shorter runs of kept frames are dropped
    frame_size: list[int] = field(default_factory=lambda: [1280, 720])  # W, H of the raw frames
    radius: int = 280
    front: LensCrop = field(default_factory=LensCrop)
    back: LensCrop = field(default_factory=lambda: LensCrop([971, 321], True, 0))
    lens_size: int = 128
    mask_margin: float = 0.0  # shrink the image circles by this many raw pixels
    robot_mask: str | None = None  # optional 256x128 PNG (255 = valid) ANDed into the mask
    image_ext: str = ".png"
    rig: dict = field(default_factory=lambda: {"h_cam": 0.57, "l_cam": 0.12, "back_offset": [0.0, 0.0, 0.0]})
    overwrite: bool = False  # replace existing sequences of the same name
    progress: bool = True


# ----------------------------------------------------------------------------------- geometry
def orient(square: np.ndarray, lens: LensCrop, size: int) -> np.ndarray:
    """Transpose and flip a ``(2r, 2r, ...)`` lens square as configured, resize to ``size``.

    Bool masks are resized conservatively (a pixel stays valid only if all of its area was).
    """
    is_mask = square.dtype == bool
    a = square.astype(np.uint8) if is_mask else square  # OpenCV flips uint8, not bool
    if lens.transpose:
        a = np.swapaxes(a, 0, 1)
    if lens.flip is not None:
        a = cv2.flip(np.ascontiguousarray(a), int(lens.flip))
    a = np.ascontiguousarray(a)
    if is_mask:
        return resize_mask(a.astype(bool), (size, size))
    return cv2.resize(a, (size, size), interpolation=cv2.INTER_AREA)


def crop_lens(frame: np.ndarray, lens: LensCrop, radius: int, size: int) -> np.ndarray:
    """``(H, W, 3)`` raw frame -> ``(size, size, 3)`` upright lens image.

    The ``2r x 2r`` square whose pixel ``(r, r)`` is the circle centre, transposed, flipped, resized.
    """
    x, y = (int(c) for c in lens.center)
    if y - radius < 0 or x - radius < 0 or y + radius > frame.shape[0] or x + radius > frame.shape[1]:
        raise DataError(
            f"lens centre {list(lens.center)} with radius {radius}: the crop leaves the "
            f"{frame.shape[1]}x{frame.shape[0]} frame (front/back.center, radius)"
        )
    return orient(frame[y - radius : y + radius, x - radius : x + radius], lens, size)


def circle_mask(cfg: ThetaImportConfig) -> np.ndarray:
    """``(size, 2 size)`` bool: output pixels entirely inside both image circles."""
    n, r = 2 * cfg.radius, cfg.radius - cfg.mask_margin
    yy, xx = np.mgrid[0:n, 0:n]
    # Pixel (r, r) of the square is the circle centre, as in crop_lens.
    inside = (xx - cfg.radius) ** 2 + (yy - cfg.radius) ** 2 <= r * r
    return np.concatenate([orient(inside, lens, cfg.lens_size) for lens in (cfg.front, cfg.back)], axis=1)


def spherical_image(frame: np.ndarray, cfg: ThetaImportConfig) -> np.ndarray:
    """Raw BGR frame -> ``(size, 2 size, 3)`` front | back image."""
    return np.concatenate(
        [crop_lens(frame, lens, cfg.radius, cfg.lens_size) for lens in (cfg.front, cfg.back)], 1
    )


# ----------------------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class VelocityLog:
    time: np.ndarray  # (N,) s, strictly increasing
    v: np.ndarray
    omega: np.ndarray


def read_velocity_log(path: str | Path, columns: dict) -> VelocityLog:
    """The velocity CSV (its own time stamps); errors name the file, line and column."""
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: missing velocity log (CSV with columns time, v, omega)")
    names = {k: str(columns.get(k, k)) for k in ("time", "v", "omega")}
    rows = []
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        header = list(reader.fieldnames or [])
        missing = [c for c in names.values() if c not in header]
        if missing:
            raise DataError(
                f"{path}: missing column(s) {missing}; header is {header} (velocity_columns maps them)"
            )
        for line_no, row in enumerate(reader, start=2):
            try:
                values = [float(row[names[k]]) for k in ("time", "v", "omega")]
            except (TypeError, ValueError) as exc:
                raise DataError(f"{path}, line {line_no}: unparsable row {row!r} ({exc})") from exc
            if not all(math.isfinite(x) for x in values):
                raise DataError(f"{path}, line {line_no}: non-finite value {values}")
            if rows and values[0] <= rows[-1][0]:
                raise DataError(
                    f"{path}, line {line_no}: time {values[0]} does not increase (previous {rows[-1][0]})"
                )
            rows.append(values)
    if len(rows) < 2:
        raise DataError(f"{path}: needs at least 2 rows, got {len(rows)}")
    arr = np.array(rows, dtype=np.float64)
    return VelocityLog(arr[:, 0], arr[:, 1], arr[:, 2])


def frame_files(folder: Path) -> list[Path]:
    """The frame images of a folder in natural order (``FRAME_SUFFIXES``; may be empty)."""
    return sorted(
        (p for p in folder.iterdir() if p.suffix.lower() in FRAME_SUFFIXES), key=lambda p: natural_key(p.name)
    )


def iter_frames(cfg: ThetaImportConfig) -> tuple[int | None, Iterator[tuple[int, float, np.ndarray, str]]]:
    """``(count or None, iterator of (index, time on the frame clock, BGR frame, description))``."""
    src = Path(cfg.input)
    if src.is_dir():
        files = frame_files(src)
        if not files:
            raise DataError(f"{src}: no {'/'.join(FRAME_SUFFIXES)} frames")
        times = _folder_times(cfg, len(files))

        def images() -> Iterator[tuple[int, float, np.ndarray, str]]:
            for i, (path, t) in enumerate(zip(files, times)):
                frame = cv2.imread(str(path), cv2.IMREAD_COLOR)
                if frame is None:
                    raise DataError(f"{path}: unreadable or corrupt image")
                yield i, float(t), frame, str(path)

        return len(files), images()
    if src.is_file() and src.suffix.lower() in VIDEO_SUFFIXES:
        return _video_frames(cfg, src)
    raise DataError(f"{src}: input must be a video ({', '.join(VIDEO_SUFFIXES)}) or a folder of frames")


def _folder_times(cfg: ThetaImportConfig, count: int) -> np.ndarray:
    if (cfg.times is None) == (cfg.fps is None):
        raise DataError(f"{cfg.input}: an image folder needs exactly one of times=<file> or fps=<rate>")
    if cfg.fps is not None:
        if cfg.fps <= 0:
            raise DataError(f"fps: expected a positive frame rate, got {cfg.fps}")
        return cfg.start_time + np.arange(count) / float(cfg.fps)
    path = Path(cfg.times)
    if not path.is_file():
        raise DataError(f"{path}: missing times file (one frame time in seconds a line)")
    values = []
    for line_no, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            values.append(float(line.split(",")[-1]))
        except ValueError as exc:
            raise DataError(f"{path}, line {line_no}: unparsable time {line!r}") from exc
    if len(values) != count:
        raise DataError(f"{path}: {len(values)} times for {count} frames in {cfg.input}")
    return np.array(values)


def _video_frames(cfg: ThetaImportConfig, path: Path) -> tuple[int | None, Iterator]:
    if cfg.time_source not in ("auto", "msec", "fps"):
        raise DataError(f"time_source: expected auto, msec or fps, got {cfg.time_source!r}")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise DataError(f"{path}: OpenCV cannot open the video")
    count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) or None
    fps = float(cap.get(cv2.CAP_PROP_FPS))

    def frames() -> Iterator[tuple[int, float, np.ndarray, str]]:
        source = cfg.time_source
        try:
            i = 0
            while True:
                ok, frame = cap.read()
                if not ok:
                    return
                msec = float(cap.get(cv2.CAP_PROP_POS_MSEC))
                if source == "auto" and i == 1:
                    source = "msec" if msec > 0 else "fps"  # some backends never fill POS_MSEC
                if source == "fps":
                    if fps <= 0:
                        raise DataError(f"{path}: the video reports no frame rate; use time_source=msec")
                    t = i / fps
                else:  # msec, or auto at the first frame (0 s either way without time stamps)
                    t = msec / 1000.0
                yield i, t, frame, f"{path} frame {i}"
                i += 1
        finally:
            cap.release()

    return count, frames()


# ----------------------------------------------------------------------------------- import
@dataclass
class ImportReport:
    """What an import wrote and dropped."""

    sequences: dict[str, int] = field(default_factory=dict)  # name -> frames written
    frames_read: int = 0
    dropped_before: int = 0  # frames before the first velocity sample
    dropped_after: int = 0  # frames after the last velocity sample
    dropped_in_gaps: int = 0  # frames inside log gaps longer than max_gap
    dropped_short_runs: int = 0  # frames of runs shorter than min_frames

    def summary(self) -> str:
        seqs = ", ".join(f"{k} ({v} frames)" for k, v in self.sequences.items()) or "none"
        return (
            f"read {self.frames_read} frames; wrote {seqs}; dropped {self.dropped_before} before and "
            f"{self.dropped_after} after the velocity log, {self.dropped_in_gaps} in its gaps, "
            f"{self.dropped_short_runs} in runs shorter than the minimum"
        )


def _prepare_out(cfg: ThetaImportConfig, mask: np.ndarray) -> tuple[Path, bool]:
    """Create or check the dataset root; returns it and whether the root mask matches ``mask``."""
    out = Path(cfg.out)
    size = (cfg.lens_size, 2 * cfg.lens_size)
    if (out / "dataset.yaml").is_file():
        header = read_dataset_header(out, "depth360-gs")
        stored = (int(header.get("image_height", 0)), int(header.get("image_width", 0)))
        if stored != size:
            raise DataError(
                f"{out / 'dataset.yaml'}: image size {stored[::-1]} (W x H), the import writes {size[::-1]}"
            )
    else:
        if out.exists() and any(out.iterdir()):
            raise DataError(
                f"{out}: not empty and no dataset.yaml; expected an empty folder or a depth360-gs dataset"
            )
        out.mkdir(parents=True, exist_ok=True)
        header = {
            "format": "depth360-gs",
            "version": 1,
            "image_width": size[1],
            "image_height": size[0],
            "rig": {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in dict(cfg.rig).items()},
        }
        (out / "dataset.yaml").write_text(yaml.safe_dump(header, sort_keys=False))
    root_mask = out / "mask.png"
    if not root_mask.is_file():
        cv2.imwrite(str(root_mask), mask.astype(np.uint8) * 255)
        return out, True
    return out, bool((read_mask(root_mask, size) == mask).all())


def log_position(t: float, log_times: np.ndarray, max_gap: float) -> str:
    """Where frame time ``t`` falls: ``before`` / ``after`` the log, ``in_gaps`` (between two samples
    further apart than ``max_gap``) or ``inside``. Within a microsecond of the log's first or last
    sample is inside: video time stamps carry float rounding (1400.0000000000002 ms for frame 7 at 5 fps)."""
    if t < log_times[0] - TIME_TOLERANCE:
        return "before"
    if t > log_times[-1] + TIME_TOLERANCE:
        return "after"
    t = min(max(t, float(log_times[0])), float(log_times[-1]))
    j = int(np.searchsorted(log_times, t))
    if log_times[j] != t and log_times[j] - log_times[j - 1] > max_gap:
        return "in_gaps"
    return "inside"


def _previous_sequences(out: Path, name: str) -> list[Path]:
    """Sequences an earlier import of ``name`` wrote (``<name>`` or ``<name>_<k>``)."""
    pattern = re.compile(rf"{re.escape(name)}(_\d{{3}})?")
    return sorted(p for p in out.iterdir() if p.is_dir() and pattern.fullmatch(p.name))


def _runs(keep: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` index ranges of the True runs of ``keep``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def import_theta(cfg: ThetaImportConfig) -> ImportReport:
    """Run an import (see the module docs); returns what was written and dropped."""
    from tqdm import tqdm

    for key in ("input", "velocities", "out"):
        if getattr(cfg, key) in (None, "???"):
            raise DataError(f"{key}: required (input=<video | image folder> velocities=<csv> out=<dir>)")
    if cfg.image_ext not in (".png", ".jpg"):
        raise DataError(f"image_ext: expected .png or .jpg, got {cfg.image_ext!r}")
    velocities = read_velocity_log(cfg.velocities, dict(cfg.velocity_columns))
    mask = circle_mask(cfg)
    if cfg.robot_mask:
        mask &= read_mask(Path(cfg.robot_mask), mask.shape)
    name = cfg.name or Path(cfg.input).stem
    out, mask_matches = _prepare_out(cfg, mask)
    previous = _previous_sequences(out, name)
    if previous and not cfg.overwrite:  # checked before the (long) pass over the frames
        raise DataError(f"{previous[0]}: sequence exists already (overwrite=true replaces it)")
    staging = out / f".{name}.importing"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    report = ImportReport()
    W, H = (int(s) for s in cfg.frame_size)
    count, frames = iter_frames(cfg)
    times, keep = [], []
    try:
        for i, t, frame, what in tqdm(frames, total=count, desc=f"import {name}", disable=not cfg.progress):
            if frame.shape[:2] != (H, W):
                raise DataError(
                    f"{what}: frame size {frame.shape[1]}x{frame.shape[0]}, expected {W}x{H} (frame_size)"
                )
            t = t + cfg.time_offset
            if times and t <= times[-1]:
                raise DataError(
                    f"{what}: frame time {t:.6f} s does not increase (previous {times[-1]:.6f} s)"
                )
            times.append(t)
            where = log_position(t, velocities.time, cfg.max_gap)
            keep.append(where == "inside")
            if where == "inside":
                cv2.imwrite(str(staging / f"{i:08d}{cfg.image_ext}"), spherical_image(frame, cfg))
            else:
                setattr(report, f"dropped_{where}", getattr(report, f"dropped_{where}") + 1)
        report.frames_read = len(times)
        _write_sequences(
            cfg,
            out,
            staging,
            name,
            np.array(times),
            np.array(keep, bool),
            velocities,
            mask,
            mask_matches,
            report,
        )
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    log.info("import_theta: %s", report.summary())
    return report


def _write_sequences(
    cfg: ThetaImportConfig,
    out: Path,
    staging: Path,
    name: str,
    times: np.ndarray,
    keep: np.ndarray,
    velocities: VelocityLog,
    mask: np.ndarray,
    mask_matches: bool,
    report: ImportReport,
) -> None:
    runs = [(a, b) for a, b in _runs(keep) if b - a >= cfg.min_frames]
    report.dropped_short_runs = int(keep.sum()) - sum(b - a for a, b in runs)
    if not runs:
        raise DataError(
            f"{cfg.input}: no run of {cfg.min_frames}+ frames inside the velocity log {cfg.velocities}: "
            f"{report.summary()} (check time_offset and max_gap={cfg.max_gap} s)"
        )
    names = [name] if len(runs) == 1 else [f"{name}_{k:03d}" for k in range(len(runs))]
    replaced = [p.name for p in _previous_sequences(out, name)]
    for path in replaced:  # overwrite=true (checked before): the earlier import goes entirely
        shutil.rmtree(out / path)
    for seq_name, (a, b) in zip(names, runs):
        seq = out / seq_name
        (seq / "images").mkdir(parents=True)
        for k, i in enumerate(range(a, b)):
            (staging / f"{i:08d}{cfg.image_ext}").replace(seq / "images" / f"{k:06d}{cfg.image_ext}")
        t = times[a:b]
        v = np.interp(t, velocities.time, velocities.v)
        w = np.interp(t, velocities.time, velocities.omega)
        with (seq / "velocities.csv").open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["frame", "time", "v", "omega"])
            for k in range(b - a):
                writer.writerow([k, f"{t[k]:.6f}", f"{v[k]:.6f}", f"{w[k]:.6f}"])
        if not mask_matches:  # another camera setup than the root mask: this sequence carries its own
            cv2.imwrite(str(seq / "mask.png"), mask.astype(np.uint8) * 255)
        (seq / "import.json").write_text(
            json.dumps(
                {"input": str(cfg.input), "velocities": str(cfg.velocities), "raw_frames": [a, b]}, indent=1
            )
        )
        report.sequences[seq_name] = b - a
    _update_splits(out / "splits", cfg.split, names, replaced)


def _update_splits(folder: Path, split: str, names: list[str], replaced: list[str]) -> None:
    """Append ``names`` to ``<folder>/<split>.txt``; drop ``replaced`` sequences from every split."""
    folder.mkdir(exist_ok=True)
    target = folder / f"{split}.txt"
    for path in sorted({*folder.glob("*.txt"), target}):
        listed = [ln.strip() for ln in path.read_text().splitlines() if ln.strip()] if path.is_file() else []
        listed = [n for n in listed if n not in replaced]
        if path == target:
            listed += [n for n in names if n not in listed]
        path.write_text("".join(f"{n}\n" for n in listed))


# ----------------------------------------------------------------------------------- CLI
def _register() -> None:
    """The structured schema of ``conf/import_theta/theta_s.yaml`` (its defaults list names it)."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="import_theta_schema", node=ThetaImportConfig)


def main() -> None:
    import hydra
    from omegaconf import OmegaConf

    _register()

    # The yaml under the package's conf/import_theta holds the documented defaults.
    @hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="theta_s")
    def app(cfg) -> None:
        obj = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ThetaImportConfig), cfg))
        try:
            report = import_theta(obj)
        except DataError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(1)
        print(report.summary())

    app()


if __name__ == "__main__":
    main()
