"""Cityscapes video sequences (``leftImg8bit_sequence``) for self-supervised training.

Layout (Cityscapes' own, docs/datasets.md)::

    <root>/leftImg8bit_sequence/<split>/<city>/<city>_<seq>_<frame>_leftImg8bit.png   (2048x1024)
    <root>/camera/<split>/<city>/<city>_<seq>_<frame>_camera.json                      (intrinsics)

Frames with the same ``<city>_<seq>`` are one 30-frame snippet; a target needs the frames
``frame_step`` before and after it. As SfMLearner's Cityscapes loader, the bottom ``bottom_crop`` of
the image (the ego car's bonnet and the logo) is cut off and frames are sampled every other frame
(``frame_step = 2``: Cityscapes' 17 Hz is close to KITTI's 10 Hz then). The remaining window is fitted
to the input size (``cover``: centre-cropped to its aspect ratio; ``squash``: resized).
The camera file of a snippet (any of its frames) gives its intrinsics.
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from torch.utils.data import Dataset

from depth360.cameras import pixels_to_normalised_K
from depth360.data.calib import read_cityscapes_camera
from depth360.data.io import DataError
from depth360.data.single_camera import SequenceSample, SingleCameraDataModule, SingleCameraSequenceDataset

FRAME_RE = re.compile(r"^(?P<city>.+)_(?P<seq>\d{6})_(?P<frame>\d{6})_leftImg8bit\.png$")
CAMERA_RE = re.compile(r"^(?P<city>.+)_(?P<seq>\d{6})_(?P<frame>\d{6})_camera\.json$")


def cityscapes_samples(
    root: str | Path,
    split: str = "train",
    *,
    frame_step: int = 2,
    bottom_crop: float = 0.25,
    image_size: Sequence[int] = (1024, 2048),
    intrinsics: bool = True,
) -> list[SequenceSample]:
    """Training samples (target, frames -step and +step) of a Cityscapes split.

    Args:
        root: the folder holding ``leftImg8bit_sequence`` (and ``camera``).
        split: ``train``, ``val``, ``test`` (or ``train_extra``...).
        frame_step: frames between target and sources.
        bottom_crop: fraction of the image height cut off at the bottom.
        image_size: expected stored ``(H, W)``.
        intrinsics: read each snippet's camera file (required then).
    """
    root = Path(root)
    if frame_step < 1:
        raise ValueError(f"frame_step: expected >= 1, got {frame_step}")
    if not 0 <= bottom_crop < 1:
        raise ValueError(f"bottom_crop: expected a fraction in [0, 1), got {bottom_crop}")
    frames_dir = root / "leftImg8bit_sequence" / split
    if not frames_dir.is_dir():
        raise DataError(
            f"{frames_dir}: missing; expected Cityscapes' <root>/leftImg8bit_sequence/<split>/<city>/"
            "<city>_<seq>_<frame>_leftImg8bit.png (and <root>/camera/<split>/<city>/*_camera.json)"
        )
    H, W = int(image_size[0]), int(image_size[1])
    window = (0, 0, H - round(bottom_crop * H), W)
    samples = []
    cities = sorted(p for p in frames_dir.iterdir() if p.is_dir())
    if not cities:
        raise DataError(f"{frames_dir}: no city folders")
    for city_dir in cities:
        snippets: dict[str, dict[int, Path]] = defaultdict(dict)
        for path in city_dir.iterdir():
            m = FRAME_RE.match(path.name)
            if m:
                snippets[f"{m['city']}_{m['seq']}"][int(m["frame"])] = path
        cameras = _snippet_cameras(root / "camera" / split / city_dir.name) if intrinsics else {}
        for snippet, frames in sorted(snippets.items()):
            K = None
            if intrinsics:
                if snippet not in cameras:
                    raise DataError(
                        f"{root / 'camera' / split / city_dir.name}: no camera file "
                        f"{snippet}_<frame>_camera.json for the frames {snippet}_*_leftImg8bit.png"
                    )
                fx, fy, u0, v0 = read_cityscapes_camera(cameras[snippet])
                K = pixels_to_normalised_K([[fx, 0, u0], [0, fy, v0], [0, 0, 1]], H, W)
            for f in sorted(frames):
                if f - frame_step in frames and f + frame_step in frames:
                    samples.append(
                        SequenceSample(
                            target=frames[f],
                            sources=(frames[f - frame_step], frames[f + frame_step]),
                            size=(H, W),
                            intrinsics=K,
                            window=window,
                            where=f"Cityscapes snippet {city_dir / snippet}",
                        )
                    )
    if not samples:
        raise DataError(f"{frames_dir}: no frame has both neighbours {frame_step} frames away")
    return samples


def _snippet_cameras(camera_dir: Path) -> dict[str, Path]:
    """``<city>_<seq>`` -> one camera file of that snippet."""
    if not camera_dir.is_dir():
        raise DataError(
            f"{camera_dir}: missing camera folder (Cityscapes' camera/<split>/<city>/*_camera.json)"
        )
    out: dict[str, Path] = {}
    for path in sorted(camera_dir.iterdir()):
        m = CAMERA_RE.match(path.name)
        if m:
            out.setdefault(f"{m['city']}_{m['seq']}", path)
    return out


class CityscapesDataModule(SingleCameraDataModule):
    """Cityscapes sequences, training only (no depth GT: no validation or test sets).

    Args:
        root: Cityscapes root.
        split: which ``leftImg8bit_sequence`` split trains.
        frame_step, bottom_crop, image_size: see :func:`cityscapes_samples`.
        fit: ``cover`` or ``squash``.
        intrinsics: read the camera files and add the ``intrinsics`` batch item.
        **common: see :class:`SingleCameraDataModule`.
    """

    def __init__(
        self,
        root: str,
        split: str = "train",
        frame_step: int = 2,
        bottom_crop: float = 0.25,
        image_size: Sequence[int] = (1024, 2048),
        fit: str = "cover",
        intrinsics: bool = True,
        **common,
    ) -> None:
        super().__init__(**common)
        self.root, self.split, self.frame_step, self.bottom_crop = root, split, frame_step, bottom_crop
        self.image_size, self.fit, self.intrinsics = tuple(image_size), fit, intrinsics

    def build_train(self) -> Dataset:
        samples = cityscapes_samples(
            self.root,
            self.split,
            frame_step=self.frame_step,
            bottom_crop=self.bottom_crop,
            image_size=self.image_size,
            intrinsics=self.intrinsics,
        )
        return SingleCameraSequenceDataset(
            samples,
            self.lens_size,
            fit=self.fit,
            flip_prob=self.flip_prob,
            on_error=self.on_error,
            with_intrinsics=self.intrinsics,
            name=f"Cityscapes {self.root}",
        )
