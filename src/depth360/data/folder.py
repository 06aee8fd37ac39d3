"""A folder of videos and/or image sequences of one camera each (the bike set, your own videos).

No intrinsics are needed: these sets train the learned camera. Layout (docs/datasets.md)::

    <root>/<name>/<frames>.png|jpg     an image sequence, frames in natural name order
    <root>/<name>.mp4|avi|mov|mkv|...  a video: decoded once (OpenCV) into <cache_dir>
    <root>/splits/train.txt            optional: the sequence names to train on (default: all)

Every sequence keeps one frame size (its first frame's). Videos are decoded into
``<cache_dir>/<name>-<hash>/<6 digits>.jpg``, downscaled so that a frame still covers the input size,
with a marker naming the source file's size and time stamp, so a changed video is decoded again.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from pathlib import Path

import cv2
from torch.utils.data import Dataset

from depth360.data.io import FRAME_SUFFIXES, VIDEO_SUFFIXES, DataError, natural_key
from depth360.data.single_camera import SequenceSample, SingleCameraDataModule, SingleCameraSequenceDataset

MARKER = "frames.json"


def list_sequences(root: Path) -> dict[str, Path]:
    """``name -> image folder or video file`` of a folder dataset root."""
    if not root.is_dir():
        raise DataError(
            f"{root}: folder dataset root does not exist; expected <root>/<name>/<frames>.png|jpg "
            f"or <root>/<name>{'|'.join(VIDEO_SUFFIXES)} (docs/datasets.md)"
        )
    out: dict[str, Path] = {}
    for path in sorted(root.iterdir()):
        if path.name.startswith(".") or path.name == "splits":
            continue
        if path.is_dir() and any(p.suffix.lower() in FRAME_SUFFIXES for p in path.iterdir()):
            out[path.name] = path
        elif path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES:
            if path.stem in out:
                raise DataError(f"{path}: a video and a folder are both named {path.stem!r}")
            out[path.stem] = path
    return out


def extract_video(video: Path, cache_dir: Path, cover_size: Sequence[int] | None = None) -> Path:
    """Decode ``video`` into JPEG frames under ``cache_dir`` once; returns the frame folder.

    Args:
        video: the video file.
        cache_dir: parent of the frame folders.
        cover_size: ``(h, w)``: frames larger than needed to cover it are downscaled (aspect kept).
    """
    stat = video.stat()
    source = {"path": str(video.resolve()), "bytes": stat.st_size, "mtime_ns": stat.st_mtime_ns}
    key = json.dumps({**source, "cover_size": list(cover_size) if cover_size else None}, sort_keys=True)
    out = Path(cache_dir) / f"{video.stem}-{hashlib.sha1(key.encode()).hexdigest()[:10]}"
    marker = out / MARKER
    if marker.is_file():
        return out
    out.mkdir(parents=True, exist_ok=True)
    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise DataError(f"{video}: OpenCV cannot open the video")
    count = 0
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            if cover_size is not None:
                h, w = frame.shape[:2]
                scale = max(cover_size[0] / h, cover_size[1] / w)
                if scale < 1:
                    size = (max(cover_size[1], round(w * scale)), max(cover_size[0], round(h * scale)))
                    frame = cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
            if not cv2.imwrite(str(out / f"{count:06d}.jpg"), frame, [cv2.IMWRITE_JPEG_QUALITY, 95]):
                raise DataError(f"{out}: could not write frame {count}")
            count += 1
    finally:
        cap.release()
    if count == 0:
        raise DataError(f"{video}: no frames could be decoded")
    marker.write_text(json.dumps({**source, "frames": count}))  # written last: marks a complete folder
    return out


def folder_samples(
    root: str | Path,
    *,
    split: str = "train",
    cache_dir: str | Path | None = None,
    frame_step: int = 1,
    cover_size: Sequence[int] | None = None,
) -> list[SequenceSample]:
    """Training samples (frames -step, 0, +step) of every sequence of a folder dataset."""
    root = Path(root)
    if frame_step < 1:
        raise ValueError(f"frame_step: expected >= 1, got {frame_step}")
    sequences = list_sequences(root)
    split_path = root / "splits" / f"{split}.txt"
    if split_path.is_file():
        names = [ln.strip() for ln in split_path.read_text().splitlines() if ln.strip()]
        for line_no, name in enumerate(names, start=1):
            if name not in sequences:
                raise DataError(
                    f"{split_path}, line {line_no}: no sequence folder or video named {name!r} in {root}"
                )
    else:
        names = list(sequences)
    if not names:
        raise DataError(f"{root}: no image folders or videos")
    samples = []
    for name in names:
        src = sequences[name]
        if src.is_file():
            if cache_dir is None:
                raise ValueError(f"cache_dir: needed to decode the video {src}")
            src = extract_video(src, Path(cache_dir), cover_size)
        frames = sorted(
            (p for p in src.iterdir() if p.suffix.lower() in FRAME_SUFFIXES),
            key=lambda p: natural_key(p.name),
        )
        if len(frames) < 2 * frame_step + 1:
            raise DataError(f"{src}: {len(frames)} frames, a sample needs {2 * frame_step + 1}")
        first = cv2.imread(str(frames[0]), cv2.IMREAD_COLOR)
        if first is None:
            raise DataError(f"{frames[0]}: unreadable or corrupt image")
        size = (int(first.shape[0]), int(first.shape[1]))
        for i in range(frame_step, len(frames) - frame_step):
            samples.append(
                SequenceSample(
                    target=frames[i],
                    sources=(frames[i - frame_step], frames[i + frame_step]),
                    size=size,
                    where=f"sequence {sequences[name]} (frame sizes follow its first frame {frames[0].name})",
                )
            )
    return samples


class FolderDataModule(SingleCameraDataModule):
    """Videos / image folders of one camera each, training only (learned camera, no GT).

    Args:
        root: the folder (see the module docs).
        cache_dir: where videos are decoded.
        split: ``splits/<split>.txt`` selects sequences when present.
        frame_step: frames between target and sources.
        fit: ``cover`` (centre crop to the input's aspect ratio) or ``squash``.
        **common: see :class:`SingleCameraDataModule`.
    """

    def __init__(
        self,
        root: str,
        cache_dir: str | None = None,
        split: str = "train",
        frame_step: int = 1,
        fit: str = "cover",
        **common,
    ) -> None:
        super().__init__(**common)
        self.root, self.cache_dir, self.split = root, cache_dir, split
        self.frame_step, self.fit = frame_step, fit

    def _samples(self) -> list[SequenceSample]:
        return folder_samples(
            self.root,
            split=self.split,
            cache_dir=self.cache_dir,
            frame_step=self.frame_step,
            cover_size=self.lens_size,
        )

    def prepare_data(self) -> None:
        self._samples()  # decodes the videos (rank 0) so that setup only reads

    def build_train(self) -> Dataset:
        return SingleCameraSequenceDataset(
            self._samples(),
            self.lens_size,
            fit=self.fit,
            flip_prob=self.flip_prob,
            on_error=self.on_error,
            name=f"folder {self.root}",
        )
