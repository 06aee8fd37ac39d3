"""Shared code of the single-camera datasets (KITTI raw and odometry, Cityscapes, folders, mixed).

Every single-camera training sample is a target frame and its neighbours (frames -1 and +1 of the
dataset's frame step), in the batch contract of :meth:`depth360.module.Depth360Module.real_losses`
with ``n_lenses = 1``::

    target          (1, 3, h, w)     float in [0, 1]
    sources         (2, 1, 3, h, w)  frames -1 and +1
    mask            (1, 1, h, w)     bool (all True for pinhole images, or the crop's valid area)
    source_offsets  (2,)             int64 (-1, +1)
    flipped         ()               bool (horizontal-flip augmentation: every image mirrored)
    skipped         ()               int64 bad samples replaced before this one (on_error=skip)
    intrinsics      (1, 4)           optional: normalised (fx, fy, cx, cy) of the unflipped input

A stored frame becomes the network input through an :class:`ImageFit`: a window of the stored image
(the whole image, the front lens of a GS image, Cityscapes without the car's bonnet) is either
resized to the input size (``squash``, monodepth2's KITTI resize) or first cut to the input's aspect
ratio around its centre (``cover``: the "centre cropping" of the paper's mixed set), so the fit also
maps the intrinsics.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Hashable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import BatchSampler, DataLoader, Dataset, Sampler, SequentialSampler

from depth360.cameras import Lens, normalised_to_pixel_K
from depth360.contracts import EvalSet, EvalSetsMixin
from depth360.data.distributed import eval_sampler
from depth360.data.io import (
    DataError,
    image_header_size,
    image_problem,
    load_or_skip,
    problems_error,
    read_image,
    report_skipped,
)
from depth360.data.resumable import ResumableTrainData, sample_key
from depth360.data.transforms import resize_image, resize_mask

#: ``(top, left, height, width)`` of a window of a stored image, in pixels.
Window = tuple[int, int, int, int]
#: Normalised intrinsics ``(fx, fy, cx, cy)`` (depth360.cameras.lenses).
Intrinsics = tuple[float, float, float, float]

FIT_MODES = ("squash", "cover")


# ----------------------------------------------------------------------------------- fitting
@dataclass(frozen=True)
class ImageFit:
    """How a stored ``(H, W)`` frame becomes an ``out_size = (h, w)`` network input.

    Attributes:
        stored_size: ``(H, W)`` of the stored image.
        window: the part of it that is resized to ``out_size``.
        out_size: ``(h, w)``.
    """

    stored_size: tuple[int, int]
    window: Window
    out_size: tuple[int, int]

    @classmethod
    def make(
        cls,
        stored_size: tuple[int, int],
        out_size: tuple[int, int],
        mode: str = "squash",
        base: Window | None = None,
    ) -> ImageFit:
        """The fit of ``mode`` (``squash`` or ``cover``) inside ``base`` (default: the whole image)."""
        if mode not in FIT_MODES:
            raise ValueError(f"fit: expected one of {FIT_MODES}, got {mode!r}")
        H, W = stored_size
        top, left, bh, bw = base if base is not None else (0, 0, H, W)
        if bh < 1 or bw < 1 or top < 0 or left < 0 or top + bh > H or left + bw > W:
            raise ValueError(f"window {base} does not fit in a {W}x{H} image")
        if mode == "cover":
            h, w = out_size
            # The largest centred window with the input's aspect ratio.
            if bw * h >= bh * w:
                ch, cw = bh, max(1, round(bh * w / h))
            else:
                ch, cw = max(1, round(bw * h / w)), bw
            top, left, bh, bw = top + (bh - ch) // 2, left + (bw - cw) // 2, ch, cw
        return cls(
            (int(H), int(W)), (int(top), int(left), int(bh), int(bw)), (int(out_size[0]), int(out_size[1]))
        )

    def _cut(self, array: np.ndarray) -> np.ndarray:
        if array.shape[:2] != self.stored_size:
            raise ValueError(f"image: expected stored size {self.stored_size}, got {array.shape[:2]}")
        t, l, h, w = self.window
        return array[t : t + h, l : l + w]

    def image(self, image: np.ndarray) -> np.ndarray:
        """``(H, W, 3)`` float image -> ``(h, w, 3)``."""
        return resize_image(np.ascontiguousarray(self._cut(image)), self.out_size)

    def mask(self, mask: np.ndarray) -> np.ndarray:
        """``(H, W)`` bool -> ``(h, w)`` bool (a pixel is valid only if all of its area was)."""
        return resize_mask(np.ascontiguousarray(self._cut(mask)), self.out_size)

    def intrinsics(self, K: Intrinsics) -> Intrinsics:
        """Normalised intrinsics of the stored image -> those of the network input."""
        fx, fy, cx, cy = K
        H, W = self.stored_size
        # Resizing keeps normalised coordinates; only the window changes them:
        # u_in = (W (u + 1) - 2 left) / w - 1, likewise v.
        t, l, h, w = self.window
        a_u, a_v = W / w, H / h
        b_u, b_v = (W - 2 * l) / w - 1, (H - 2 * t) / h - 1
        return (a_u * fx, a_v * fy, a_u * cx + b_u, a_v * cy + b_v)


def pinhole_camera_json(K: Intrinsics, out_size: tuple[int, int]) -> dict:
    """A camera.json-like dict (docs/data_layout.md §4) of a pinhole input image, one lens."""
    h, w = out_size
    lens = Lens.pinhole_from_K(normalised_to_pixel_K(*K, h, w), h, w)
    return {"image": {"lens_width": w, "lens_height": h}, "lenses": {"front": {"lens": lens.to_dict()}}}


# ----------------------------------------------------------------------------------- samples
@dataclass(frozen=True, eq=False)  # holds an array: identity, not value, comparison
class SequenceSample:
    """A target frame and its source frames, as stored on disk.

    Attributes:
        target: the target frame's file.
        sources: the source frames' files, in ``offsets`` order.
        offsets: steps of the sources relative to the target (``(-1, 1)``).
        size: expected stored ``(H, W)`` (None: any size; the fit follows the file).
        intrinsics: normalised intrinsics of the stored image, if known.
        mask: stored-size bool mask of valid pixels (None: all valid).
        window: the part of the stored image this dataset uses (None: all of it).
        where: where the sample was listed, for errors (``"<split file>, line 12"``).
    """

    target: Path
    sources: tuple[Path, ...]
    offsets: tuple[int, ...] = (-1, 1)
    size: tuple[int, int] | None = None
    intrinsics: Intrinsics | None = None
    mask: np.ndarray | None = None
    window: Window | None = None
    where: str = ""


def read_sized(path: Path, size: tuple[int, int] | None, where: str = "") -> np.ndarray:
    """:func:`read_image` whose errors also say where the frame was listed."""
    try:
        return read_image(path, size)
    except DataError as exc:
        raise DataError(f"{exc} (listed in {where})" if where else str(exc)) from None


class SingleCameraSequenceDataset(Dataset):
    """Training samples of a single camera in the batch contract above.

    Args:
        samples: the samples (see :class:`SequenceSample`).
        lens_size: ``(h, w)`` network input size.
        fit: ``squash`` or ``cover`` (:class:`ImageFit`).
        flip_prob: probability of mirroring every image of a sample.
        on_error: ``raise`` or ``skip`` (a bad sample is replaced by the next, counted in ``skipped``).
        with_intrinsics: add ``intrinsics`` (every sample must know them).
        name: dataset name for messages.
    """

    def __init__(
        self,
        samples: Sequence[SequenceSample],
        lens_size: Sequence[int],
        *,
        fit: str = "squash",
        flip_prob: float = 0.0,
        on_error: str = "raise",
        with_intrinsics: bool = False,
        name: str = "",
    ) -> None:
        if fit not in FIT_MODES:
            raise ValueError(f"fit: expected one of {FIT_MODES}, got {fit!r}")
        if on_error not in ("raise", "skip"):
            raise ValueError(f"on_error: expected 'raise' or 'skip', got {on_error!r}")
        if not samples:
            raise DataError(f"{name or 'dataset'}: no training samples")
        offsets = {s.offsets for s in samples}
        if len(offsets) != 1:
            raise ValueError(f"samples: every sample needs the same source offsets, got {sorted(offsets)}")
        if with_intrinsics:
            missing = [s.where or str(s.target) for s in samples if s.intrinsics is None]
            if missing:
                raise DataError(f"{name}: intrinsics unknown for {len(missing)} samples, e.g. {missing[0]}")
        self.lens_size = (int(lens_size[0]), int(lens_size[1]))
        self.fit, self.flip_prob, self.skip = fit, float(flip_prob), on_error == "skip"
        self.with_intrinsics, self.name = with_intrinsics, name
        self.skipped: list[str] = []
        self.samples = self._verify(list(samples))
        if not self.samples:
            raise DataError(f"{name or 'dataset'}: no training samples left after dropping bad ones")

    def _verify(self, samples: list[SequenceSample]) -> list[SequenceSample]:
        """Check every frame the samples read (existence, signature, truncation, size) at setup.

        Without decoding (:func:`depth360.data.io.image_problem`); each file once. Every problem is
        reported in one error, or with ``on_error=skip`` the samples reading a bad file are dropped
        and listed in ``skipped``.
        """
        verdicts: dict[tuple[Path, tuple[int, int] | None], str | None] = {}

        def problem(path: Path, size: tuple[int, int] | None) -> str | None:
            key = (path, size)
            if key not in verdicts:
                verdicts[key] = image_problem(path, size)
            return verdicts[key]

        kept, problems = [], []
        for sample in samples:
            bad = None
            target_problem = problem(sample.target, sample.size)
            if target_problem is not None:
                bad = (sample.target, target_problem)
            else:
                size = sample.size or image_header_size(sample.target)
                for src in sample.sources:
                    why = problem(src, size)
                    if why is not None:
                        bad = (src, why)
                        break
            if bad is None:
                kept.append(sample)
                continue
            where = f" (listed in {sample.where})" if sample.where else ""
            problems.append((bad[0], f"{bad[1]}{where}"))
            if self.skip:
                self.skipped.append(f"{bad[0]}: {bad[1]}{where}")
        if problems and not self.skip:
            raise problems_error(self.name or "dataset", problems)
        return kept

    def __len__(self) -> int:
        return len(self.samples)

    def fit_for(self, sample: SequenceSample, stored_size: tuple[int, int]) -> ImageFit:
        return ImageFit.make(stored_size, self.lens_size, self.fit, sample.window)

    def _load(self, sample: SequenceSample, gen: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        target = read_sized(sample.target, sample.size, sample.where)
        fit = self.fit_for(sample, target.shape[:2])
        # Sources must match the target's stored size: one fit (and one camera) per sample.
        sources = [read_sized(p, target.shape[:2], sample.where) for p in sample.sources]
        images = [fit.image(x) for x in [target, *sources]]
        if sample.mask is not None:
            if sample.mask.shape != target.shape[:2]:
                raise DataError(
                    f"{sample.target}: mask of size {sample.mask.shape[::-1]} does not match the image "
                    f"{target.shape[1::-1]} (W x H) (listed in {sample.where})"
                )
            mask = fit.mask(sample.mask)
        else:
            mask = np.ones(self.lens_size, dtype=bool)
        flip = self.flip_prob > 0 and bool(torch.rand((), generator=gen) < self.flip_prob)
        if flip:
            images = [x[:, ::-1] for x in images]
            mask = mask[:, ::-1]
        stack = [torch.from_numpy(np.ascontiguousarray(x)).permute(2, 0, 1) for x in images]
        item = {
            "target": stack[0].unsqueeze(0),
            "sources": torch.stack(stack[1:]).unsqueeze(1),
            "mask": torch.from_numpy(np.ascontiguousarray(mask)).view(1, 1, *self.lens_size),
            "source_offsets": torch.tensor(sample.offsets, dtype=torch.long),
            "flipped": torch.tensor(flip),
        }
        if self.with_intrinsics:
            item["intrinsics"] = torch.tensor([fit.intrinsics(sample.intrinsics)], dtype=torch.float32)
        return item

    def __getitem__(self, key: int | tuple[int, int]) -> dict[str, torch.Tensor]:
        i, gen = sample_key(key)  # (i, seed): the flip from a seeded generator (resumable training)
        return load_or_skip(
            lambda j: self._load(self.samples[j], gen), i, len(self.samples), self.skip, self.name
        )


# ----------------------------------------------------------------------------------- batching
class GroupedBatchSampler(BatchSampler):
    """Batches whose items share a group (e.g. the GT depth size, which varies across KITTI days).

    Items keep the order of ``sampler``; a batch is emitted when its group has ``batch_size`` items,
    the rest at the end. A ``BatchSampler`` subclass taking ``sampler`` first, so Lightning can swap
    in a distributed sampler.
    """

    def __init__(
        self, sampler: Sampler[int], batch_size: int, drop_last: bool, group_ids: Sequence[Hashable]
    ) -> None:
        super().__init__(sampler, batch_size, drop_last)
        self.group_ids = list(group_ids)

    def __iter__(self) -> Iterator[list[int]]:
        buckets: dict[Hashable, list[int]] = defaultdict(list)
        for idx in self.sampler:
            bucket = buckets[self.group_ids[idx]]
            bucket.append(idx)
            if len(bucket) == self.batch_size:
                yield list(bucket)
                bucket.clear()
        if not self.drop_last:
            for bucket in buckets.values():
                if bucket:
                    yield list(bucket)

    def __len__(self) -> int:
        counts: dict[Hashable, int] = defaultdict(int)
        for idx in self.sampler:
            counts[self.group_ids[idx]] += 1
        if self.drop_last:
            return sum(c // self.batch_size for c in counts.values())
        return sum(math.ceil(c / self.batch_size) for c in counts.values())


class EvalSubset(Dataset):
    """Evenly spaced items of an evaluation set (keeps ``group_ids``)."""

    def __init__(self, dataset: Dataset, count: int) -> None:
        step = len(dataset) / count
        self.dataset, self.indices = dataset, [int(i * step) for i in range(count)]

    def __len__(self) -> int:
        return len(self.indices)

    def __getitem__(self, i: int):
        return self.dataset[self.indices[i]]

    def group_ids(self) -> list[Hashable]:
        ids = self.dataset.group_ids()  # type: ignore[attr-defined]
        return [ids[i] for i in self.indices]


# ----------------------------------------------------------------------------------- datamodule
class SingleCameraDataModule(EvalSetsMixin, ResumableTrainData, L.LightningDataModule):
    """The Lightning interface shared by the single-camera data modules.

    Subclasses build their datasets in :meth:`build_train`, :meth:`build_val` and :meth:`build_test`;
    this class checks nothing itself and serves the loaders in the interface of
    :class:`depth360.data.Depth360DataModule`: training batches ``{"real": ...}``, validation and
    test loaders with their :class:`~depth360.contracts.EvalSet` s (``eval_sets(stage)``).

    Args:
        lens_size: ``(h, w)`` network input.
        batch_size: training samples per step.
        eval_batch_size: validation/test batch size.
        flip_prob: horizontal-flip augmentation probability.
        on_error: ``raise`` or ``skip`` bad samples.
        num_workers: DataLoader workers.
        max_val_samples: evaluate at most this many (evenly spaced) validation items (None: all).
    """

    def __init__(
        self,
        lens_size: Sequence[int] = (192, 640),
        batch_size: int = 12,
        eval_batch_size: int = 8,
        flip_prob: float = 0.5,
        on_error: str = "raise",
        num_workers: int = 2,
        max_val_samples: int | None = None,
    ) -> None:
        super().__init__()
        if len(lens_size) != 2 or min(lens_size) < 1:
            raise ValueError(f"lens_size: expected (h, w), got {list(lens_size)}")
        if batch_size < 1 or eval_batch_size < 1:
            raise ValueError(
                f"batch_size, eval_batch_size: expected >= 1, got {batch_size}, {eval_batch_size}"
            )
        if on_error not in ("raise", "skip"):
            raise ValueError(f"on_error: expected 'raise' or 'skip', got {on_error!r}")
        self.lens_size = (int(lens_size[0]), int(lens_size[1]))
        self.batch_size, self.eval_batch_size = int(batch_size), int(eval_batch_size)
        self.flip_prob, self.on_error, self.num_workers = float(flip_prob), on_error, int(num_workers)
        self.max_val_samples = max_val_samples
        self.train_set: Dataset | None = None
        self.val_sets: list[EvalSet] = []
        self.test_sets: list[EvalSet] = []

    # ------------------------------------------------------------------ to implement
    def build_train(self) -> Dataset:
        raise NotImplementedError

    def build_val(self) -> list[EvalSet]:
        return []

    def build_test(self) -> list[EvalSet]:
        return []

    # ------------------------------------------------------------------ Lightning
    def setup(self, stage: str | None = None) -> None:
        if stage in (None, "fit"):
            self.train_set = self.build_train()
        if stage in (None, "fit", "validate"):
            self.val_sets = self.build_val()
        if stage in (None, "test"):
            self.test_sets = self.build_test()
        report_skipped(self.skipped(), f"data (stage {getattr(stage, 'value', stage) or 'all'})")

    def skipped(self) -> list[str]:
        sets = [self.train_set] + [s.dataset for s in self.val_sets + self.test_sets]
        return [x for d in sets if d is not None for x in getattr(d, "skipped", [])]

    def train_dataloader(self) -> DataLoader:
        """One resumable loader of ``{"real": batch}`` (depth360.data.resumable)."""
        if self.train_set is None:
            raise RuntimeError("train_dataloader: call setup('fit') first")
        where = {"real": f"{type(self).__name__} training set"}
        return self.resumable_loader(
            {"real": self.train_set},
            {"real": self.batch_size},
            where,
            self.num_workers,
            batch_keys={"real": "data.batch_size"},
        )

    def _eval_loader(self, dataset: Dataset, limit: int | None = None) -> DataLoader:
        if limit is not None and len(dataset) > limit:
            dataset = EvalSubset(dataset, limit)
        common = {"num_workers": self.num_workers, "persistent_workers": self.num_workers > 0}
        if hasattr(dataset, "group_ids"):
            sampler = GroupedBatchSampler(
                SequentialSampler(dataset), self.eval_batch_size, False, dataset.group_ids()
            )
            return DataLoader(dataset, batch_sampler=sampler, **common)
        return DataLoader(
            dataset, batch_size=self.eval_batch_size, shuffle=False, sampler=eval_sampler(dataset), **common
        )

    def val_dataloader(self) -> list[DataLoader]:
        return [self._eval_loader(s.dataset, self.max_val_samples) for s in self.val_sets]

    def test_dataloader(self) -> list[DataLoader]:
        return [self._eval_loader(s.dataset) for s in self.test_sets]
